"""Eq. 17 holds, and yet the impedance error grows for many trials: the measured case of
docs/eq17_long_trials.md, and the matched-PD design that converges.

    python examples/eq17_long_trial.py [TRIALS]

TT3000 in free space (the paper's target impedance and reference, eqs. 60–61),
K_p = diag(20000, 400, 200), K_v = diag(400, 40, 20), L = ½ diag(M(q̄)) M_m⁻¹. Prints eq. 17's
max p along the reference, the monotonic check's prediction, and sup|w| on joint 1 per trial;
then the same with PD gains matched to the target. A trial that diverges ends the run.
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace

import numpy as np

from ilic.analysis.design import design_constant_gain, matched_pd_gains
from ilic.analysis.eq17 import eq17_profile
from ilic.analysis.monotonic import monotonic_convergence
from ilic.errors import DivergenceError
from ilic.experiments import tt3000_paper
from ilic.laws.eq16 import LearningLaw
from ilic.laws.safeguard import Safeguard
from ilic.learning import learn
from ilic.sim.setup import FeedbackGains


def report(name: str, setup, law, trials: int) -> dict:
    profile = eq17_profile(setup, law)
    mono = monotonic_convergence(setup, law)
    raw = Safeguard(enabled=False)  # the law's own growth is what this shows
    history, failure = learn(setup, law, 1, progress=False, safeguard=raw), None
    while len(history) < trials and failure is None:
        try:
            history = learn(setup, law, 1, history=history, progress=False, safeguard=raw)
        except DivergenceError as error:
            failure = str(error)
    sup_w1 = history.error_norms("w")[:, 0]
    return {
        "case": name,
        "eq17_max_p": round(profile.max, 4),
        "predicted_worst_factor": round(mono.worst_factor, 4),
        "predicted_growth_band_hz": mono.bad_band_hz(),
        "sup_w_joint1_first_last": [float(f"{sup_w1[0]:.4g}"), float(f"{sup_w1[-1]:.4g}")],
        "sup_w_joint1_largest": float(f"{sup_w1.max():.4g}"),
        "trial_of_largest": int(np.argmax(sup_w1)),
        "failure": failure,
    }


def main(trials: int) -> None:
    experiment = tt3000_paper()
    free = replace(experiment.setup, environment=None)
    stiff = replace(
        free,
        gains=FeedbackGains(np.diag([20000.0, 400.0, 200.0]), np.diag([400.0, 40.0, 20.0])),
    )
    mass = stiff.robot.mass_matrix(stiff.joint_samples.position[1800])
    law = LearningLaw(0.5 * np.diag(np.diag(mass)) @ np.linalg.inv(stiff.impedance.inertia))
    stiff_case = report("stiff PD, L = ½ diag(M) M_m⁻¹", stiff, law, trials)
    print(json.dumps(stiff_case, ensure_ascii=False))
    matched = replace(free, gains=matched_pd_gains(free))
    gain, _ = design_constant_gain(matched, diagonal=False)
    matched_case = report("PD matched to the target", matched, LearningLaw(gain), trials)
    print(json.dumps(matched_case, ensure_ascii=False))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30)

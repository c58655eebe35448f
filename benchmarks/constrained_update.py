"""The constrained norm-optimal update (docs/limits.md) against the unconstrained one, measured
in the same run, best of three rounds, on the realistic Panda table task (1501 samples, 7
joints): the unconstrained update (the nominal loop linearised along the trial, the Riccati
recursion, compiled) and the constrained one with a torque-rate limit that binds (the same
linearisation, the trial predicted on the nominal model, the sparse quadratic program, the
prediction of its solution). Also the quadratic program alone. Prints one JSON line.

    python benchmarks/constrained_update.py
"""

from __future__ import annotations

import json
import platform

from _timing import best_of

from ilic.experiments import panda_table
from ilic.experiments.scenarios import with_scenario
from ilic.io.logs import TrialLog
from ilic.laws.constraints import keep_limits
from ilic.laws.norm_optimal import NormOptimalLaw
from ilic.learner import Learner
from ilic.limits import Limits
from ilic.sim.trial import run_trial

ROUNDS = 3
LIMITS = Limits("urdf", 0.8, 1000.0, 60.0)


def main() -> None:
    experiment = with_scenario(panda_table(), "realistic")
    setup = experiment.setup
    law = NormOptimalLaw.for_setup(setup)
    learner = Learner.for_setup(setup, law, experiment.measurement, None, None, LIMITS)
    m0, _ = learner.first_feedforward()
    measured = learner.measure(TrialLog.from_record(run_trial(setup, m0)))
    resolved = LIMITS.resolve(setup.robot)
    loop = learner.nominal
    proposed = law.update(measured)

    def constrained():
        return keep_limits(loop, resolved, proposed, measured.m, measured.surface, measured, law)

    kept = constrained()
    unconstrained_s = best_of(ROUNDS, lambda: law.update(measured))
    constrained_s = best_of(ROUNDS, constrained)
    print(json.dumps({
        "robot": "panda", "samples": setup.settings.samples, "joints": setup.robot.nv,
        "unconstrained_s": round(unconstrained_s, 4), "constrained_s": round(constrained_s, 4),
        "ratio": round(constrained_s / unconstrained_s, 2), "planned": kept.solved,
        "rounds": kept.rounds, "active": list(kept.active), "machine": platform.machine(),
    }))


if __name__ == "__main__":
    main()

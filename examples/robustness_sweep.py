"""Theorem 2 in simulation on the TT3000 experiment: sweep b_q0, b_d and b_n, print the
final impedance-error level after learning and plot it (docs/figures/robustness_sweep.png);
then compare FFT-filtered and central-difference derivatives from quantised encoders.

    python examples/robustness_sweep.py [trials]
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from ilic.experiments import tt3000_paper
from ilic.experiments.robustness import final_level, plot_sweeps, sweep_bound
from ilic.learning import learn
from ilic.sensing import EncoderQuantizer, ForceSensorNoise, Sensing

SWEEPS = {
    "initial_state": [0.0, 1e-4, 1e-3, 1e-2],
    "dynamics": [0.0, 0.3, 3.0, 30.0],
    "noise": [0.0, 0.1, 1.0, 10.0],
}


def main(trials: int = 15) -> None:
    experiment = tt3000_paper()
    axes = experiment.setup.robot.joint_names
    sweeps = {}
    for bound, values in SWEEPS.items():
        sweeps[bound] = sweep_bound(experiment, bound, values, trials)
        print(f"\n{bound}: final sup|w| over the last 3 of {trials} trials (true, seen)")
        for point in sweeps[bound]:
            true = " ".join(f"{v:9.3g}" for v in point.final_sup_w)
            seen = " ".join(f"{v:9.3g}" for v in point.final_sup_w_measured)
            print(f"  {point.value:8.3g}  true {true}   seen {seen}")
    out = Path("docs/figures")
    out.mkdir(parents=True, exist_ok=True)
    print(f"\nwrote {plot_sweeps(sweeps, axes, out / 'robustness_sweep.png')}")

    encoders = EncoderQuantizer.from_counts([None, 600 * 4 * 50, 800 * 4 * 50],
                                            [0.01044e-3, None, None])  # fmt: skip
    noise = ForceSensorNoise([0.5, 0.0, 0.0], [0.0, 0.0, 0.0])
    print("\nquantised encoders, force noise 0.5 N: final sup|ŵ| per joint")
    for method in ("fft", "central"):
        sensing = Sensing(encoders, noise, derivative_cutoff_hz=5.0, differentiation=method,
                          velocity_cutoff_hz=30.0)  # fmt: skip
        history = learn(replace(experiment.setup, sensing=sensing), experiment.law, trials,
                        progress=False)  # fmt: skip
        true, seen = final_level(history)
        print(f"  {method:8s} true {np.array2string(true, precision=3)}  "
              f"seen {np.array2string(seen, precision=3)}")  # fmt: skip


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 15)

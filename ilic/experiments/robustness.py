"""Section 4 shown by simulation: the final impedance error rises with each bound of
Theorem 2 (b_q0, b_d, b_n; eq. 47) and falls back to the noise-free level as the bounds
shrink (Remark 6); and quantised encoders need the off-line FFT filter (Remark 3)."""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ilic.errors import InputError
from ilic.experiments.tt3000 import Experiment
from ilic.learning import learn
from ilic.perturbations import Perturbations
from ilic.sensing import Sensing

BOUNDS = ("initial_state", "dynamics", "noise")
UNITS = {"initial_state": "rad | m, rad/s | m/s", "dynamics": "N | N m", "noise": "units of w"}


@dataclass(frozen=True)
class SweepPoint:
    """Final level of one learning run: sup|w| per axis, averaged over the last trials."""

    bound: str
    value: float
    final_sup_w: np.ndarray  # true impedance error (m,)
    final_sup_w_measured: np.ndarray  # what the learning law saw (m,)
    first_sup_w: np.ndarray  # trial 0 (m,)


def final_level(history, last: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(sup|w|, sup|ŵ|) per axis averaged over the last ``last`` trials."""
    return (
        history.error_norms("w")[-last:].mean(axis=0),
        history.error_norms("w_measured")[-last:].mean(axis=0),
    )


def sweep_bound(
    experiment: Experiment,
    bound: str,
    values,
    trials: int = 15,
    seed: int = 0,
    sensing: Sensing | None = None,
) -> list[SweepPoint]:
    """Learn ``trials`` trials for each value of one bound of Theorem 2 (the others 0)."""
    if bound not in BOUNDS:
        raise InputError(f"bound must be one of {', '.join(BOUNDS)}, got {bound!r}")
    points = []
    for value in values:
        setup = replace(
            experiment.setup,
            perturbations=Perturbations(**{bound: float(value)}, seed=seed),
            sensing=sensing,
        )
        history = learn(setup, experiment.law, trials, progress=False)
        final, measured = final_level(history)
        points.append(SweepPoint(bound, float(value), final, measured, history.error_norms("w")[0]))
    return points


def plot_sweeps(sweeps: dict[str, list[SweepPoint]], axes: list[str], path: str | os.PathLike):
    """Final sup|w| against each bound, one panel per bound (log-log, zero shown at left)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, panels = plt.subplots(1, len(sweeps), figsize=(4.3 * len(sweeps), 3.6))
    for panel, (bound, points) in zip(np.atleast_1d(panels), sweeps.items(), strict=True):
        values = np.array([p.value for p in points])
        finals = np.array([p.final_sup_w_measured for p in points])
        positive = values > 0
        smallest = values[positive].min() if positive.any() else 1.0
        shown = np.where(positive, values, smallest / 10)
        for j, name in enumerate(axes):
            panel.loglog(shown, finals[:, j], marker="o", label=name)
        panel.set_xlabel(f"bound {bound} [{UNITS[bound]}] (leftmost: 0)")
        panel.set_ylabel("final sup |ŵ| (last 3 trials)")
        panel.set_title(f"b_{ {'initial_state': 'q0', 'dynamics': 'd', 'noise': 'n'}[bound] }")
        panel.grid(alpha=0.3, which="both")
        panel.legend(fontsize=8)
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path

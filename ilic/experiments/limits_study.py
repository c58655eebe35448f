"""Learning within what a real arm tolerates (docs/limits.md): the runs behind its tables.

- :func:`table_runs`: the Panda table task on the ``realistic`` plant, 25 trials, with the
  limits of a Franka-like rig (:data:`PANDA_LIMITS`: effort at 80 % of the URDF's, a
  1000 N m/s torque-rate limit, a 60 N force limit) and without any, side by side; every
  trial's commanded u, its rate and the contact force read from the records;
  :func:`mujoco_run`: the same with the limits on the MuJoCo plant (an engine ilic did not
  write: its contact by geometry, its joint friction).
- :func:`high_rate_runs`: the realistic TT3000 at a learning rate too high (γ = 1.8 on the
  plant-inversion law) with :data:`TT3000_LIMITS`, in the ``check`` mode (the predicted trial
  stops the run before it crosses) and in the ``keep`` mode (the plan keeps the prediction
  within, and what the plant then did).

``python -m ilic.experiments.limits_study`` prints the tables the report writes into
docs/limits.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import cache
from typing import Any

import numpy as np

from ilic.experiments.figures import number
from ilic.limits import Limits

TRIALS = 25
#: A Franka-like rig's limits on the Panda table task.
PANDA_LIMITS = Limits("urdf", 0.8, 1000.0, 60.0)
#: The TT3000's: its URDF's effort at 80 %, 3000 N m/s, and 1.5 F_e's peak (set per run).
TT3000_RATE = 3000.0
TT3000_FORCE_SHARE = 1.5
HIGH_RATE = 1.8
#: The keep mode's run at γ = 1.8 is this long: its crossing comes in the first trials.
HIGH_RATE_TRIALS = 6


@dataclass(frozen=True)
class LimitRun:
    """One run's figures per trial: the largest |u|, |u̇| and |F| as shares of their limits
    (over joints and samples, from the records), RMS ŵ per axis, the peak |F| [N], the target's
    peak F_e [N]; the axes; why it stopped (None: it ran every trial); wall time [s]."""

    label: str
    effort_share: np.ndarray  # (K,)
    rate_share: np.ndarray  # (K,)
    force_share: np.ndarray  # (K,)
    rms_w: np.ndarray  # (K, m)
    peak_force: np.ndarray  # (K,)
    target_peak_force: float
    axes: tuple[str, ...]
    stopped: str | None
    seconds: float

    @property
    def reduction(self) -> np.ndarray:
        """RMS ŵ of trial 0 over the last trial's, per axis."""
        return self.rms_w[0] / self.rms_w[-1]


def _records_run(label: str, experiment: Any, limits: Limits, history: Any, stopped: str | None,
                 seconds: float) -> LimitRun:  # fmt: skip
    """The figures of a history against ``limits`` (module docstring)."""
    setup = experiment.setup
    resolved = limits.resolve(setup.robot)
    rate = setup.settings.sampling_rate
    ideal = experiment.ideal()
    effort, rates, forces, peaks = [], [], [], []
    for record in history.trials:
        u = np.asarray(record.u)
        effort.append(float((np.abs(u) / resolved.effort).max()))
        rates.append(float((np.abs(np.diff(u, axis=0)) * rate / resolved.torque_rate).max()))
        force = setup.task.force_magnitude(record.force)
        peaks.append(float(force.max()))
        forces.append(float(force.max() / resolved.contact_force))
    rms = np.array([review["rms_w"] for review in history.metadata["learning"]])
    return LimitRun(
        label, np.array(effort), np.array(rates), np.array(forces), rms[: len(peaks)],
        np.array(peaks), float(setup.task.force_magnitude(ideal.force).max()),
        tuple(setup.task.axis_names), stopped, seconds,
    )  # fmt: skip


def learn_within(experiment: Any, limits: Limits | None, check_against: Limits, label: str,
                 trials: int = TRIALS, **options: Any) -> LimitRun:  # fmt: skip
    """Learn ``trials`` trials keeping ``limits`` (None: none), measured against
    ``check_against``; a run the predicted-trial check stops keeps its finished trials."""
    import time

    from ilic.errors import LimitError

    start = time.perf_counter()
    stopped = None
    try:
        history = experiment.learn(trials, progress=False, limits=limits, **options)
    except LimitError as error:
        history, stopped = error.history, str(error)
    return _records_run(label, experiment, check_against, history, stopped,
                        time.perf_counter() - start)  # fmt: skip


@cache
def table_runs(trials: int = TRIALS) -> tuple[LimitRun, LimitRun]:
    """The Panda table task on the realistic plant with :data:`PANDA_LIMITS` and without."""
    from ilic.experiments.cartesian import panda_table
    from ilic.experiments.scenarios import with_scenario

    experiment = with_scenario(panda_table(), "realistic")
    kept = learn_within(experiment, PANDA_LIMITS, PANDA_LIMITS, "with limits", trials)
    free = learn_within(experiment, None, PANDA_LIMITS, "without", trials)
    return kept, free


@cache
def mujoco_run(trials: int = TRIALS) -> LimitRun:
    """The Panda table task with :data:`PANDA_LIMITS` on the MuJoCo plant with the realistic
    differences (F_e against the surface its probe measured)."""
    from ilic.experiments.cartesian import panda_table
    from ilic.experiments.scenarios import with_engine, with_scenario

    experiment = with_engine(with_scenario(panda_table(), "realistic"), "mujoco")
    return learn_within(experiment, PANDA_LIMITS, PANDA_LIMITS, "with limits, on MuJoCo", trials)


def tt3000_high_rate(mode: str = "check") -> tuple[Any, Limits]:
    """The realistic TT3000 at γ = :data:`HIGH_RATE` and its limits (``mode``)."""
    from ilic.experiments.surfaces import realistic_experiment

    experiment = realistic_experiment("tt3000", "ilic", None, {"law.gamma": HIGH_RATE})
    peak = float(experiment.setup.task.force_magnitude(experiment.ideal().force).max())
    limits = Limits("urdf", 0.8, TT3000_RATE, TT3000_FORCE_SHARE * peak, mode=mode)
    return experiment, limits


@cache
def high_rate_runs(trials: int = HIGH_RATE_TRIALS) -> tuple[LimitRun, LimitRun]:
    """γ = 1.8 on the realistic TT3000, in the check mode and in the keep mode (without the
    safeguard, which would lower the rate itself)."""
    from ilic.laws.safeguard import Safeguard

    runs = []
    for mode in ("check", "keep"):
        experiment, limits = tt3000_high_rate(mode)
        runs.append(learn_within(experiment, limits, replace(limits, mode="keep"),
                                 f"γ = {HIGH_RATE}, {mode}", trials,
                                 safeguard=Safeguard(enabled=False)))  # fmt: skip
    return runs[0], runs[1]


def limits_table(runs: Sequence[LimitRun]) -> str:
    """docs/limits.md's table of the Panda runs."""
    lines = [
        "| Panda, realistic plant, 25 trials | largest \\|u\\| / limit | largest \\|u̇\\| / "
        "1000 N m/s | largest \\|F\\| / 60 N | trials crossing a limit | RMS ŵ reduction "
        "(x, y, z) | peak \\|F\\| last trial vs F_e |",
        "|---|---|---|---|---|---|---|",
    ]
    for run in runs:
        crossing = int(np.sum((run.effort_share > 1) | (run.rate_share > 1)
                              | (run.force_share > 1)))  # fmt: skip
        reduction = ", ".join(f"{number(r)}×" for r in run.reduction)
        error = run.peak_force[-1] / run.target_peak_force - 1
        lines.append(
            f"| {run.label} | {run.effort_share.max():.2f} | {run.rate_share.max():.2f} | "
            f"{run.force_share.max():.2f} (trial {int(run.force_share.argmax())}) | "
            f"{crossing} of {len(run.rate_share)} | {reduction} | {100 * error:+.1f} % |"
        )
    return "\n".join(lines)


def high_rate_table(runs: tuple[LimitRun, LimitRun]) -> str:
    """docs/limits.md's table of the γ = 1.8 runs."""
    lines = [
        "| realistic TT3000, γ = 1.8 | trials run | largest \\|u̇\\| / 3000 N m/s | largest "
        "\\|F\\| / limit | stopped |",
        "|---|---|---|---|---|",
    ]
    for run in runs:
        stop = "—" if run.stopped is None else run.stopped.split(";")[0].replace("|", "\\|")
        lines.append(
            f"| {run.label} | {len(run.rate_share)} | {run.rate_share.max():.2f} (trial "
            f"{int(run.rate_share.argmax())}) | {run.force_share.max():.2f} | {stop} |"
        )
    return "\n".join(lines)


def main() -> None:
    print(limits_table((*table_runs(), mujoco_run())))
    print()
    print(high_rate_table(high_rate_runs()))


if __name__ == "__main__":
    main()

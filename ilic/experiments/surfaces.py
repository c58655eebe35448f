"""Learning on surfaces the learner does not know: the README's tables of it
(docs/surface_identification.md, docs/safeguard.md, docs/mujoco_plant.md).

    python -m ilic.experiments.surfaces [--safeguard] [--end-fits]

Each bundled task (the TT3000 of Section 5, the Panda table) learns for :data:`TRIALS` trials
with its experiment file's law, through the learner that reads only the logs, on

- the MuJoCo plant (docs/mujoco_plant.md) with the ``realistic`` differences and a surface
  friction μ of 0, 0.15 and 0.3 (MuJoCo's, on a plane touched by a sphere at the contact frame),
- ilic's own ``realistic`` plant (the TT3000's Hunt–Crossley plane without friction, the
  Panda's table with μ = 0.2),

and every run is measured against the ideal response X_e, F_e (eqs. 21–22) on the surface the
plant realises: RMS ŵ per axis trial 0 → last, sup|X_e − X_k| on the contact axis, the last
trial's peak force against F_e's, the largest growth of RMS ŵ after trial 5 (over the trial
before, and over the best trial before), and the stiffness the learner identified in the last
10 trials against the surface's (on MuJoCo the probe's measurement). The runs go on the cores
this process may use, each in its own process.

``--safeguard``: the realistic TT3000 at a learning rate too high (γ = 1.8), without and with
the safeguard. ``--end-fits``: the rig's FFT end fits compared (docs/fft_derivatives.md).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from functools import cache
from typing import Any

import numpy as np

TRIALS = 40
#: (experiment file, engine, surface friction μ; None: the scenario's own).
RUNS = tuple(
    (name, engine, friction)
    for name in ("tt3000", "panda_table")
    for engine, friction in (("mujoco", 0.0), ("mujoco", 0.15), ("mujoco", 0.3), ("ilic", None))
)
#: The learning rate that is too high, and the trials of that case.
HIGH_RATE = 1.8
HIGH_RATE_TRIALS = 25
#: After this trial no trial's RMS ŵ should exceed 1.5× the best before it.
SETTLED = 5


@dataclass(frozen=True)
class SurfaceRun:
    """The figures of one learning run (module docstring); per trial k and task axis."""

    name: str
    engine: str
    friction: float
    axes: tuple[str, ...]
    units: tuple[str, ...]
    contact_axis: int
    rms: np.ndarray  # (K, m) RMS ŵ
    sup: np.ndarray  # (K, m) sup |ŵ|
    motion: np.ndarray  # (K,) sup|X_e − X_k| on the contact axis
    peak: np.ndarray  # (K,) peak |F_k| on the contact axis
    ideal_peak: float  # F_e's peak on the contact axis
    identified: np.ndarray  # (K,) k̂ the learner used
    sources: tuple[str, ...]  # where each k̂ came from
    surface_stiffness: float  # the surface's (on MuJoCo: the probe's)
    actions: tuple[dict[str, Any], ...] = field(default=())

    @property
    def plant(self) -> str:
        if self.engine == "mujoco":
            return f"MuJoCo, μ = {self.friction:g}"
        return "ilic" + (f", μ = {self.friction:g}" if self.friction else ", no friction")

    def growth(self, settled: int = SETTLED) -> tuple[float, float]:
        """(largest RMS ŵ_k / RMS ŵ_(k−1), largest RMS ŵ_k / min_(i<k) RMS ŵ_i), over k > settled
        and every axis."""
        rms = self.rms
        if len(rms) <= settled + 1:
            return float("nan"), float("nan")
        best = np.minimum.accumulate(rms, axis=0)
        step = (rms[settled + 1 :] / rms[settled:-1]).max()
        over_best = (rms[settled + 1 :] / best[settled:-1]).max()
        return float(step), float(over_best)

    def identified_deviation(self, last: int = 10) -> float:
        """The largest |k̂ / k − 1| over the last trials."""
        return float(np.abs(self.identified[-last:] / self.surface_stiffness - 1).max())

    def force_error(self) -> float:
        """The last trial's peak force against F_e's, relative."""
        return float(self.peak[-1] / self.ideal_peak - 1)


def realistic_experiment(
    name: str, engine: str, friction: float | None, values: dict[str, Any]
) -> Any:
    """The bundled experiment ``name`` on the realistic plant on ``engine``, with surface
    friction ``friction`` (None: the file's) and ``values`` replacing keys of its file."""
    from ilic.experiments.experiment_file import (
        build_experiment,
        bundled_experiment,
        read_experiment_file,
    )

    changes = {"plant.scenario": "realistic", "plant.engine": engine, **values}
    if friction is not None:
        changes["plant.surface_friction"] = friction
    spec = read_experiment_file(bundled_experiment(name)).with_values(changes)
    return build_experiment(spec)


def learn_on(
    name: str,
    engine: str,
    friction: float | None,
    trials: int = TRIALS,
    values: dict[str, Any] | None = None,
    safeguard: bool | None = None,
) -> SurfaceRun:
    """One run (module docstring): the bundled experiment ``name`` on the realistic plant on
    ``engine`` with surface friction ``friction``, ``values`` replacing keys of its file."""
    from ilic.laws.safeguard import Safeguard

    experiment = realistic_experiment(name, engine, friction, values or {})
    options = {} if safeguard is None else {"safeguard": Safeguard(enabled=safeguard)}
    history = experiment.learn(trials, progress=False, **options)
    setup = experiment.setup
    ideal = experiment.ideal()
    environment = setup.realised_environment
    axis = int(np.argmax(np.abs(environment.normal)))
    trials_ = history.trials
    reviews = history.metadata["learning"]
    return SurfaceRun(
        name, engine, float(setup.environment.friction), tuple(setup.task.axis_names),
        tuple(setup.task.units), axis,
        np.array([np.sqrt(np.mean(r.w_measured**2, axis=0)) for r in trials_]),
        np.array([np.abs(r.w_measured).max(axis=0) for r in trials_]),
        np.array([np.abs(ideal.position[:, axis] - r.x[:, axis]).max() for r in trials_]),
        np.array([np.abs(r.force[:, axis]).max() for r in trials_]),
        float(np.abs(ideal.force[:, axis]).max()),
        np.array([review["surface"]["stiffness"] for review in reviews]),
        tuple(review["surface"]["source"] for review in reviews),
        float(environment.stiffness),
        tuple(review["safeguard"] for review in reviews if review["safeguard"]),
    )  # fmt: skip


def _run(arguments: tuple) -> SurfaceRun:
    return learn_on(*arguments)


def run_all(jobs: Sequence[tuple], workers: int | None = None) -> list[SurfaceRun]:
    """The runs of ``jobs`` (arguments of :func:`learn_on`), each in a process of its own, as
    many at a time as this process has cores."""
    from multiprocessing import get_context

    from ilic.sim.batch import available_cores

    workers = workers or min(available_cores(), len(jobs))
    if workers == 1:
        return [_run(job) for job in jobs]
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        return list(pool.map(_run, jobs))


@cache
@cache
def surface_runs() -> tuple[SurfaceRun, ...]:
    """Every run of :data:`RUNS`."""
    return tuple(run_all([(name, engine, friction, TRIALS) for name, engine, friction in RUNS]))


# -- tables ---------------------------------------------------------------------------------


def _number(value: float, digits: int = 3) -> str:
    from ilic.experiments.figures import number

    return number(value, digits)


def surfaces_table(runs: Sequence[SurfaceRun] | None = None) -> str:
    """The README's table of unknown surfaces (module docstring)."""
    from ilic.experiments.figures import times

    runs = surface_runs() if runs is None else runs
    lines = [
        "| task | plant | RMS ŵ, trial 0 → last (every axis) | sup\\|X_e − X_k\\| on the "
        "contact axis | peak force, last trial, against F_e | largest growth of RMS ŵ after "
        "trial 5: over the trial before / over the best before | k̂, last 10 trials, against "
        "the surface's | safeguard |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for run in runs:
        reductions = ", ".join(f"{a} {times(run.rms[0, j] / run.rms[-1, j])}"
                               for j, a in enumerate(run.axes))  # fmt: skip
        unit = run.units[run.contact_axis]
        step, over_best = run.growth()
        k = run.identified[-10:]
        actions = "none" if not run.actions else f"{len(run.actions)} actions"
        lines.append(
            f"| {run.name} | {run.plant} | {reductions} | {_number(run.motion[0])} → "
            f"{_number(run.motion[-1])} {unit} ({times(run.motion[0] / run.motion[-1])}) | "
            f"{_number(run.peak[-1])} N against {_number(run.ideal_peak)} N "
            f"({100 * run.force_error():+.2f} %) | {_number(step, 2)} / {_number(over_best, 2)} | "
            f"{_number(k.min(), 4)}–{_number(k.max(), 4)} N/m against "
            f"{_number(run.surface_stiffness, 4)} (within "
            f"{_number(100 * run.identified_deviation(), 2)} %) | {actions} |"
        )
    return "\n".join(lines) + "\n"


@cache
@cache
def high_rate_runs() -> tuple[SurfaceRun, SurfaceRun]:
    """The realistic TT3000 at γ = :data:`HIGH_RATE`, without and with the safeguard."""
    jobs = [("tt3000", "ilic", None, HIGH_RATE_TRIALS, {"law.gamma": HIGH_RATE}, enabled)
            for enabled in (False, True)]  # fmt: skip
    off, on = run_all(jobs)
    return off, on


def safeguard_table() -> str:
    """The README's table of the safeguard on a learning rate too high."""
    off, on = high_rate_runs()
    picks = [0, 2, 4, 8, HIGH_RATE_TRIALS - 1]
    lines = ["| safeguard | " + " | ".join(f"RMS ŵ joint 1, trial {k}" for k in picks)
             + " | peak force, last trial | what it did |",
             "|---" * (len(picks) + 3) + "|"]  # fmt: skip
    for run, label in ((off, "off"), (on, "on")):
        did = "; ".join(f"after trial {a['trial']}: {a['action']} ({a['reason']})"
                        for a in run.actions) or "—"  # fmt: skip
        lines.append(f"| {label} | " + " | ".join(f"{_number(run.rms[k, 0])} N" for k in picks)
                     + f" | {_number(run.peak[-1])} N | {did} |")  # fmt: skip
    lines += ["", f"F_e peaks at {_number(on.ideal_peak)} N."]
    return "\n".join(lines) + "\n"


def end_fit_table() -> str:
    """docs/fft_derivatives.md's comparison of the rig's end fits on joints 2–3."""
    cases = (("quartics, 1.5 periods (the default)", 1.5, 4), ("quartics, 3 periods", 3.0, 4),
             ("quadratics, 1.5 periods", 1.5, 2), ("cubics, 3 periods", 3.0, 3))  # fmt: skip
    jobs = [("tt3000", "ilic", None, TRIALS, {"learner.end_window": [1.5, w, w],
             "learner.end_degree": [4, d, d], **_rig_learner()}, False)
            for _, w, d in cases]  # fmt: skip
    runs = run_all(jobs)
    lines = ["| joints 2–3's end fits | largest RMS ŵ after trial 5 over the best before (joints "
             "1 / 2 / 3) | RMS ŵ trial 0 / trial 24 | sup ŵ trial 0 / trial 24 | sup\\|X_e − X\\| "
             "joint 1, trial 0 / 39 |", "|---|---|---|---|---|"]  # fmt: skip
    for (label, _, _), run in zip(cases, runs, strict=True):
        best = np.minimum.accumulate(run.rms, axis=0)
        growth = (run.rms[SETTLED + 1 :] / best[SETTLED:-1]).max(axis=0)
        cells = [" / ".join(_number(g, 3) for g in growth),
                 " / ".join(f"{run.rms[0, j] / run.rms[24, j]:.0f}" for j in range(3)),
                 " / ".join(f"{run.sup[0, j] / run.sup[24, j]:.0f}" for j in range(3)),
                 f"{run.motion[0] / run.motion[-1]:.0f}"]  # fmt: skip
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _rig_learner() -> dict[str, Any]:
    """The rig's measurement as [learner] keys (the realistic scenario's, end fits aside)."""
    from ilic.experiments.robustness import RIG_CONTACT_THRESHOLD, RIG_DERIVATIVE_CUTOFF_HZ

    return {"learner.derivative_cutoff": list(RIG_DERIVATIVE_CUTOFF_HZ),
            "learner.contact_threshold": RIG_CONTACT_THRESHOLD,
            "learner.filter_force": True}  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ilic.experiments.surfaces",
                                     description=__doc__.splitlines()[0])  # fmt: skip
    parser.add_argument("--safeguard", action="store_true", help="the learning rate too high")
    parser.add_argument("--end-fits", action="store_true", help="the rig's FFT end fits")
    args = parser.parse_args(argv)
    if args.end_fits:
        print(end_fit_table())
    if args.safeguard:
        print(safeguard_table())
    if not (args.end_fits or args.safeguard):
        print(surfaces_table())
    return 0


if __name__ == "__main__":
    sys.exit(main())

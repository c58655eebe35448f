"""Learning laws side by side: the same experiment, the same plant, one table and one figure.

:func:`compare` runs each chosen law (:data:`LAWS`) for the same number of trials on the same
experiment, optionally on a named plant (:mod:`ilic.experiments.scenarios`), each learner
reading only its trials' logs with the experiment's measurement, and reports per law
(:class:`LawResult`): the trials to a 10× and to a 100× reduction of the RMS of ŵ per axis,
the final RMS ŵ, the final sup|X_e − X_k| and sup|X_d − X_k|, on the contact axis the final
sup|F_e − F_k| and peak force, the largest trial-to-trial growth of RMS ŵ, and the time of one
update against one trial. :meth:`Comparison.plot` draws RMS ŵ per trial for every law and
the last trial's contact force against F_e.

The laws, all built on the experiment's nominal model (never the plant) and told the
plant's control delay (the lead, :func:`ilic.laws.base.apply_lead`):

- ``pd``: the PD loop alone, m_k = 0 (:class:`ilic.laws.pd_only.PDOnlyLaw`);
- ``tracking``: Arimoto P/D-type trajectory-tracking ILC on X_d − X̂_k with Γ_p = K_p,
  Γ_d = K_v (:class:`ilic.laws.tracking.TrackingLaw`), the conventional scheme of Remark 1;
- ``eq16``: eq. 16 with the model-based L(q) = γ M̂ J⁺ M_m⁻¹, γ = ½, no surface model;
- ``eq16_constant``: eq. 16 with the experiment's own constant L (an experiment whose law has
  one, e.g. ``tt3000_eq16``);
- ``plant_inversion``: the experiment's plant-inversion law, or one with γ = ½
  (:class:`ilic.laws.plant_inversion.PlantInversionLaw`);
- ``norm_optimal``: norm-optimal ILC on the impedance error
  (:class:`ilic.laws.norm_optimal.NormOptimalLaw`, Q = I, R = ρ diag(Ĝ_∞ᵀĜ_∞), S = 0).

``python -m ilic.experiments.compare [DOCS]`` writes docs/compare.md,
docs/figures/compare_tt3000.png (the TT3000 of Section 5 on its ``realistic`` plant) and
docs/figures/compare_panda.png (the Panda table on its ``realistic`` plant);
:func:`readme_table` returns that table as markdown for a report script.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ilic.errors import IlicError, InputError
from ilic.experiments.experiment import Experiment
from ilic.experiments.summary import contact_axis
from ilic.io.history import History
from ilic.laws.base import UpdateLaw
from ilic.laws.eq16 import LearningLaw, ModelBasedGain
from ilic.laws.measurement import MeasuredTrial
from ilic.laws.norm_optimal import REGULARIZATION, NormOptimalLaw
from ilic.laws.pd_only import PDOnlyLaw
from ilic.laws.plant_inversion import PlantInversionLaw
from ilic.laws.q_filter import QFilter
from ilic.laws.safeguard import Safeguard
from ilic.laws.tracking import TrackingLaw
from ilic.learning import check_run, learn, new_history
from ilic.sim.record import TrialRecord
from ilic.sim.setup import Setup
from ilic.sim.trial import run_trial

#: The laws :func:`compare` knows, in the order tables list them.
LAWS = ("pd", "tracking", "eq16", "eq16_constant", "plant_inversion", "norm_optimal")
#: The laws of the TT3000 comparison (docs/compare.md, :func:`readme_table`).
TT3000_LAWS = ("pd", "tracking", "eq16", "plant_inversion", "norm_optimal")
TRIALS = 25
PANDA_TRIALS = 12
PANDA_Q_CUTOFF_HZ = 5.0  # [Hz] the Q-filter of the Panda table's second table
EQ16_GAMMA = 0.5  # γ of the model-based L(q)
INVERSION_RATE = 0.5  # γ of a plant-inversion law built here
#: Reductions of RMS ŵ the table counts trials to.
REDUCTIONS = (10.0, 100.0)

LABELS = {
    "pd": "PD alone (m_k = 0)",
    "tracking": "tracking ILC (P/D on X_d − X̂)",
    "eq16": "eq. 16, model-based L(q)",
    "eq16_constant": "eq. 16, constant L",
    "plant_inversion": "plant inversion",
    "norm_optimal": "norm-optimal ILC",
}


def known_delay(setup: Setup) -> int:
    """The control delay [samples] the learner is told: the plant's (measured once on a rig)."""
    return 0 if setup.plant is None else int(setup.plant.actuators.delay)


def build_law(name: str, experiment: Experiment, q_filter: QFilter | None = None) -> UpdateLaw:
    """The law ``name`` (:data:`LAWS`) for an experiment, on its nominal model, led by the
    plant's delay; ``q_filter`` (None: none) low-passes the update of every law that learns
    (the experiment's own law keeps its own Q-filter unless one is given). An unknown name,
    or a law that needs what the experiment does not give, raises InputError naming it."""
    from dataclasses import replace

    if name not in LAWS:
        raise InputError(f"unknown learning law {name!r}; laws: {', '.join(LAWS)}")
    setup, own = experiment.setup, experiment.law
    delay = known_delay(setup)
    if name == "pd":
        return PDOnlyLaw()
    if name == "tracking":
        return TrackingLaw.for_setup(setup, q_filter=q_filter, delay_samples=delay)
    if name == "eq16":
        gain = ModelBasedGain(setup.task, setup.impedance, None, EQ16_GAMMA)
        return LearningLaw(gain, q_filter, delay)
    if name == "eq16_constant":
        if not isinstance(own, LearningLaw) or callable(own.gain):
            raise InputError(
                f"law 'eq16_constant' needs a constant learning gain L, which experiment "
                f"{experiment.name!r} does not give (its law is {type(own).__name__}"
                f"{' with L(q)' if isinstance(own, LearningLaw) else ''}); use 'eq16' (the "
                "model-based L(q) on the nominal model) or an experiment whose law is "
                "kind = 'constant'"
            )
        return LearningLaw(own.gain, q_filter or own.q_filter, delay)
    if name == "plant_inversion":
        if isinstance(own, PlantInversionLaw):
            return replace(own, delay_samples=delay, q_filter=q_filter or own.q_filter)
        return PlantInversionLaw.for_setup(
            setup, INVERSION_RATE, q_filter=q_filter, delay_samples=delay
        )
    return NormOptimalLaw.for_setup(setup, REGULARIZATION, q_filter=q_filter, delay_samples=delay)


class TimedLaw:
    """A law whose updates are timed (wall clock, :func:`time.perf_counter`)."""

    def __init__(self, law: UpdateLaw) -> None:
        self.law = law
        self.seconds: list[float] = []

    def update(self, trial: MeasuredTrial) -> np.ndarray:
        start = time.perf_counter()
        following = self.law.update(trial)
        self.seconds.append(time.perf_counter() - start)
        return following

    def describe(self) -> dict[str, Any]:
        return self.law.describe()

    def mismatch(self, setup: Setup) -> str | None:
        check = getattr(self.law, "mismatch", None)
        return None if check is None else check(setup)


@dataclass(frozen=True)
class LawResult:
    """One law's run (module docstring): per trial k and task axis, RMS ŵ_k (what the learner
    computes), sup|X_e − X_k| and sup|X_d − X_k| of the true motion; on the contact axis the
    peak |F_k| and sup|F_e − F_k|; the last trial's contact force; update and trial times."""

    name: str
    label: str
    rms_w: np.ndarray  # (K, m)
    sup_ideal_error: np.ndarray  # (K, m)
    sup_reference_error: np.ndarray  # (K, m)
    peak_force: np.ndarray  # (K,)
    sup_force_error: np.ndarray  # (K,)
    last_force: np.ndarray  # (N,) contact axis, true force of the last trial
    update_seconds: list[float]
    trial_seconds: list[float]
    failure: str | None = None
    last_change_time: float | None = None  # [s] where |m_K − m_(K−1)| is largest
    contact_onset: float | None = None  # [s] the last trial's first contact sample

    @property
    def trials(self) -> int:
        return int(self.rms_w.shape[0])

    def trials_to(self, reduction: float) -> list[int | None]:
        """Per axis, the first trial k with RMS ŵ_k <= RMS ŵ_0 / ``reduction`` (None: none)."""
        out: list[int | None] = []
        for j in range(self.rms_w.shape[1]):
            reached = np.flatnonzero(self.rms_w[:, j] <= self.rms_w[0, j] / reduction)
            out.append(int(reached[0]) if reached.size else None)
        return out

    def largest_growth(self) -> tuple[float, int | None, int | None]:
        """(max over k and axes of RMS ŵ_{k+1} / RMS ŵ_k, the trial k + 1 and the axis);
        below 1: RMS ŵ fell on every trial and axis."""
        if self.trials < 2:
            return math.nan, None, None
        with np.errstate(divide="ignore", invalid="ignore"):
            ratios = self.rms_w[1:] / self.rms_w[:-1]
        ratios = np.where(np.isfinite(ratios), ratios, 0.0)
        k, j = np.unravel_index(int(np.argmax(ratios)), ratios.shape)
        return float(ratios[k, j]), int(k) + 1, int(j)

    @property
    def update_time(self) -> float:
        """Median seconds of one update (NaN: no update ran)."""
        return float(np.median(self.update_seconds)) if self.update_seconds else math.nan

    @property
    def trial_time(self) -> float:
        """Median seconds of one trial."""
        return float(np.median(self.trial_seconds)) if self.trial_seconds else math.nan

    def to_dict(self, axes: Sequence[str]) -> dict[str, Any]:
        growth, growth_trial, growth_axis = self.largest_growth()
        return strict(
            {
                "law": self.name,
                "label": self.label,
                "trials": self.trials,
                "trials_to_10x": dict(zip(axes, self.trials_to(10.0), strict=True)),
                "trials_to_100x": dict(zip(axes, self.trials_to(100.0), strict=True)),
                "rms_w_first": dict(zip(axes, self.rms_w[0].tolist(), strict=True)),
                "rms_w_final": dict(zip(axes, self.rms_w[-1].tolist(), strict=True)),
                "rms_w_reduction": dict(
                    zip(axes, (self.rms_w[0] / self.rms_w[-1]).tolist(), strict=True)
                ),
                "sup_ideal_error_final": dict(
                    zip(axes, self.sup_ideal_error[-1].tolist(), strict=True)
                ),
                "sup_reference_error_final": dict(
                    zip(axes, self.sup_reference_error[-1].tolist(), strict=True)
                ),
                "sup_force_error_final": float(self.sup_force_error[-1]),
                "peak_force_final": float(self.peak_force[-1]),
                "largest_growth": growth,
                "largest_growth_trial": growth_trial,
                "largest_growth_axis": None if growth_axis is None else axes[growth_axis],
                "update_seconds": self.update_time,
                "trial_seconds": self.trial_time,
                "update_over_trial": self.update_time / self.trial_time,
                "rms_w": self.rms_w.tolist(),
                "failure": self.failure,
            }
        )


@dataclass(frozen=True)
class Comparison:
    """Every law's :class:`LawResult` on one experiment and plant, with the ideal response's
    contact force F_e (eqs. 21–22)."""

    experiment: str
    scenario: str | None
    axes: list[str]
    units: list[str]
    contact_axis: int
    time: np.ndarray  # (N,) [s]
    ideal_force: np.ndarray  # (N,) F_e on the contact axis
    results: list[LawResult] = field(default_factory=list)
    q_cutoff_hz: float | None = None  # the Q-filter on every law's update

    @property
    def ideal_peak_force(self) -> float:
        return float(np.abs(self.ideal_force).max())

    def result(self, name: str) -> LawResult:
        for result in self.results:
            if result.name == name:
                return result
        raise InputError(f"law {name!r} is not in this comparison; laws: {self.law_names}")

    @property
    def law_names(self) -> str:
        return ", ".join(r.name for r in self.results)

    def to_dict(self) -> dict[str, Any]:
        """The table as JSON (strict: null for every non-finite number)."""
        return strict(
            {
                "experiment": self.experiment,
                "scenario": self.scenario,
                "axes": self.axes,
                "units": self.units,
                "contact_axis": self.axes[self.contact_axis],
                "ideal_peak_force": self.ideal_peak_force,
                "laws": [r.to_dict(self.axes) for r in self.results],
            }
        )

    # -- the table ------------------------------------------------------------------------
    def rows(self) -> list[list[str]]:
        """The table's cells, one row per law (see :meth:`markdown`)."""
        out = []
        for r in self.results:
            growth, growth_trial, growth_axis = r.largest_growth()
            grew = "—" if growth_trial is None else (
                f"{growth:.3g}× ({self.axes[growth_axis]}, trial {growth_trial})"
            )  # fmt: skip
            out.append([
                r.label,
                " / ".join(_trials(k) for k in r.trials_to(10.0)),
                " / ".join(_trials(k) for k in r.trials_to(100.0)),
                " / ".join(f"{v:.3g}" for v in r.rms_w[-1]),
                " / ".join(f"{v:.2g}" for v in r.sup_ideal_error[-1]),
                f"{r.sup_reference_error[-1, self.contact_axis]:.2g}",
                f"{r.sup_force_error[-1]:.3g}",
                f"{r.peak_force[-1]:.4g} ({r.peak_force[-1] / self.ideal_peak_force:.2f} F_e)",
                grew,
                f"{1e3 * r.update_time:.3g} ms ({r.update_time / r.trial_time:.2f})",
            ] + ([f"failed: {r.failure}"] if r.failure else []))  # fmt: skip
        return out

    def headers(self) -> list[str]:
        axes = "/".join(self.axes)
        force_units = "/".join("N" if u == "m" else "N m" for u in self.units)
        position_units = "/".join(self.units)
        contact = self.axes[self.contact_axis]
        contact_unit = self.units[self.contact_axis]
        return [
            "law",
            f"trials to 10× ({axes})",
            f"trials to 100× ({axes})",
            f"final RMS ŵ [{force_units}]",
            f"final sup\\|X_e − X_k\\| [{position_units}]",
            f"final sup\\|X_d − X_k\\| {contact} [{contact_unit}]",
            "final sup\\|F_e − F_k\\| [N]",
            f"final peak force [N] (F_e {self.ideal_peak_force:.4g} N)",
            "largest growth of RMS ŵ",
            "update (÷ trial)",
        ]

    def markdown(self, timing: bool = True) -> str:
        """The table in markdown (a failed law's row ends with why); without ``timing``, the
        update's time (which depends on the machine) is left out."""
        every = self.headers()
        headers = every if timing else every[:-1]
        lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
        for row in self.rows():
            cells = row[: len(headers)]
            if len(row) > len(every):  # a failed law: why, after its name
                cells[0] += f" ({row[-1]})"
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)

    def text(self) -> str:
        """The table for a terminal: one block per law."""
        lines = [f"{self.experiment} ({self.scenario or 'its own plant'}): "
                 f"{self.results[0].trials if self.results else 0} trials per law"]  # fmt: skip
        headers = [h.replace("\\|", "|") for h in self.headers()]
        width = max(len(h) for h in headers)
        for row in self.rows():
            lines.append("")
            for header, cell in zip(headers, row, strict=False):
                lines.append(f"{header:<{width}}  {cell}")
            if len(row) > len(headers):
                lines.append(f"{'':<{width}}  {row[-1]}")
        return "\n".join(lines)

    # -- the figure -----------------------------------------------------------------------
    def plot(self, path: str | Path) -> Path:
        """RMS ŵ per trial and axis for every law (log scale), and the last trial's contact
        force of every law against F_e."""
        from ilic.viz.plots import pyplot, save_figure

        panels_count = len(self.axes) + 1
        columns = min(panels_count, 2 if panels_count <= 4 else 3)
        rows_count = math.ceil(panels_count / columns)
        figure, grid = pyplot().subplots(
            rows_count, columns, figsize=(5.2 * columns, 3.6 * rows_count), squeeze=False
        )
        panels = grid.ravel()
        from matplotlib.ticker import MaxNLocator

        force_units = ["N" if u == "m" else "N m" for u in self.units]
        for j, axis in enumerate(self.axes):
            panel = panels[j]
            for r in self.results:
                panel.semilogy(np.arange(r.trials), r.rms_w[:, j], marker="o", markersize=3,
                               label=r.label)  # fmt: skip
            panel.set_title(f"RMS ŵ_k, {axis}")
            panel.set_xlabel("trial k")
            panel.xaxis.set_major_locator(MaxNLocator(integer=True))
            panel.set_ylabel(f"RMS ŵ [{force_units[j]}]")
            panel.grid(alpha=0.3, which="both")
        panels[0].legend(fontsize=7)
        force_panel = panels[len(self.axes)]
        for r in self.results:
            force_panel.plot(self.time, r.last_force, linewidth=1.2,
                             label=f"{r.label}, trial {r.trials - 1}")  # fmt: skip
        force_panel.plot(self.time, self.ideal_force, color="black", linestyle="--",
                         linewidth=1.2, zorder=10, label="F_e (ideal response)")  # fmt: skip
        force_panel.set_title(f"contact force on {self.axes[self.contact_axis]}, last trial")
        force_panel.set_xlabel("t [s]")
        force_panel.set_ylabel(f"F [{force_units[self.contact_axis]}]")
        force_panel.grid(alpha=0.3)
        force_panel.legend(fontsize=7)
        for panel in panels[panels_count:]:
            panel.axis("off")
        return save_figure(figure, path)


def _trials(k: int | None) -> str:
    return "—" if k is None else str(k)


def strict(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None (strict JSON)."""
    if isinstance(value, dict):
        return {key: strict(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [strict(item) for item in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def run_law(
    experiment: Experiment, name: str, law: UpdateLaw, trials: int, *, progress: bool = False
) -> LawResult:
    """Learn ``trials`` trials with one law (its updates and trials timed) and measure it."""
    setup = experiment.setup
    timed = TimedLaw(law)
    trial_seconds: list[float] = []

    def runner(s: Setup, m: np.ndarray, k: int) -> TrialRecord:
        start = time.perf_counter()
        record = run_trial(s, m, trial=k)
        trial_seconds.append(time.perf_counter() - start)
        return record

    history = new_history(setup, law)
    failure = None
    try:
        learn(setup, timed, trials, history=history, progress=progress,  # type: ignore[arg-type]
              trial_runner=runner, measurement=experiment.measurement,
              identification=experiment.identification,
              safeguard=experiment.safeguard or Safeguard(enabled=False))  # fmt: skip
    except IlicError as error:  # a law that diverges still has its finished trials
        failure = str(error)
    if not len(history):
        raise InputError(f"law {name!r} finished no trial: {failure}")
    return measure_history(experiment, name, history, timed.seconds, trial_seconds, failure)


def measure_history(
    experiment: Experiment,
    name: str,
    history: History,
    update_seconds: list[float],
    trial_seconds: list[float],
    failure: str | None = None,
) -> LawResult:
    """A :class:`LawResult` from a learning history and its timings."""
    ideal = experiment.ideal()
    axis = contact_axis(experiment.setup)
    reference = experiment.setup.task_samples.position
    rms = history.error_norms("w_measured", "rms")
    ideal_error = np.array([np.abs(ideal.position - r.x).max(axis=0) for r in history.trials])
    reference_error = np.array([np.abs(reference - r.x).max(axis=0) for r in history.trials])
    forces = history.stacked("force")[:, :, axis]
    peak = np.abs(forces).max(axis=1)
    force_error = np.abs(forces - ideal.force[:, axis]).max(axis=1)
    time = experiment.setup.settings.time
    change_time = None
    if len(history) > 1:
        change = np.abs(history.trials[-1].m - history.trials[-2].m).max(axis=1)
        change_time = float(time[int(np.argmax(change))]) if change.max() > 0 else None
    touching = np.flatnonzero(history.trials[-1].contact)
    onset = float(time[touching[0]]) if touching.size else None
    return LawResult(
        name, LABELS[name], rms, ideal_error, reference_error, peak, force_error,
        forces[-1].copy(), list(update_seconds), list(trial_seconds), failure, change_time,
        onset,
    )  # fmt: skip


def compare(
    experiment: Experiment,
    laws: Sequence[str] = TT3000_LAWS,
    trials: int = TRIALS,
    *,
    scenario: str | None = None,
    engine: str | None = None,
    q_cutoff_hz: float | None = None,
    progress: bool = False,
    on_law: Callable[[LawResult], None] | None = None,
) -> Comparison:
    """Run each of ``laws`` (:data:`LAWS`) for ``trials`` trials on ``experiment``, on the
    plant ``scenario`` (``"ideal"``, ``"realistic"``; None: the experiment's own) integrated
    by ``engine`` (``"ilic"``, ``"mujoco"``; None: the experiment's own), and measure them
    (module docstring). ``q_cutoff_hz`` [Hz] puts the same zero-phase Q-filter
    (:class:`ilic.laws.q_filter.QFilter`, order 4) on every law's update (None: none). Every
    law is built before any trial runs, so a bad name or a law the experiment cannot give
    fails at once. ``on_law`` is called after each law."""
    if not isinstance(experiment, Experiment):
        raise InputError(f"experiment must be an ilic Experiment (e.g. load_source('tt3000')), "
                         f"got {type(experiment).__name__} {experiment!r}")  # fmt: skip
    if not isinstance(trials, int) or isinstance(trials, bool) or trials < 1:
        raise InputError(f"trials must be an integer >= 1, got {trials!r}")
    if isinstance(laws, str) or not isinstance(laws, Sequence):
        raise InputError(f"laws must be a list of law names ({', '.join(LAWS)}), got {laws!r}")
    names = list(laws)
    if not names:
        raise InputError(f"give at least one law; laws: {', '.join(LAWS)}")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise InputError(f"each law once, got {', '.join(repeated)} more than once")
    if scenario is not None:
        from ilic.experiments.scenarios import with_scenario

        experiment = with_scenario(experiment, scenario)
    if engine is not None:
        from ilic.experiments.scenarios import with_engine

        experiment = with_engine(experiment, engine)
    q_filter = None if q_cutoff_hz is None else QFilter(q_cutoff_hz)
    if q_filter is not None:
        settings = experiment.setup.settings
        q_filter.check_grid(experiment.setup.robot.nv, settings.samples, settings.sampling_rate,
                            "q_cutoff_hz", show_grid=False)  # fmt: skip
    built = [(name, build_law(name, experiment, q_filter)) for name in names]
    setup = experiment.setup
    check_run(setup, built[0][1], trials)  # the memory budget, before any law runs
    axis = contact_axis(setup)
    comparison = Comparison(
        experiment.name, scenario, list(setup.task.axis_names), list(setup.task.units), axis,
        setup.settings.time, experiment.ideal().force[:, axis].copy(), q_cutoff_hz=q_cutoff_hz,
    )  # fmt: skip
    for name, law in built:
        result = run_law(experiment, name, law, trials, progress=progress)
        comparison.results.append(result)
        if on_law is not None:
            on_law(result)
    return comparison


def tt3000_comparison(trials: int = TRIALS, scenario: str = "realistic") -> Comparison:
    """The five laws of :data:`TT3000_LAWS` on the TT3000 of Section 5 (its plant-inversion
    setup: PD gains chosen for the arm) on the ``scenario`` plant."""
    from ilic.experiments.tt3000 import tt3000_paper

    return compare(tt3000_paper(), TT3000_LAWS, trials, scenario=scenario)


def readme_table(figure: str | Path, *, trials: int = TRIALS, scenario: str = "realistic") -> str:
    """The TT3000 comparison's table as markdown (:func:`tt3000_comparison`), its figure
    written to ``figure`` (PNG); the arguments are checked before the comparison runs."""
    if not isinstance(figure, str | os.PathLike) or Path(figure).suffix.lower() != ".png":
        raise InputError(f"figure must be the path of a .png file, got {figure!r}")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise InputError(f"trials must be an integer >= 1, got {trials!r}")
    if not isinstance(scenario, str):
        raise InputError(f"scenario must be a plant scenario's name, got {scenario!r}")
    from ilic.io.files import check_writable_place

    check_writable_place(figure)
    comparison = tt3000_comparison(trials, scenario)
    comparison.plot(figure)
    return comparison.markdown()


def remark1(comparison: Comparison) -> str:
    """What the comparison shows of Remark 1, in words and figures: tracking ILC's last peak
    force against F_e and its approach to X_d on the contact axis; the impedance laws' peak
    force against F_e."""
    lines = []
    fe = comparison.ideal_peak_force
    j = comparison.contact_axis
    axis, unit = comparison.axes[j], comparison.units[j]
    names = [r.name for r in comparison.results]
    if "tracking" in names:
        tracking = comparison.result("tracking")
        first, last = tracking.sup_reference_error[0, j], tracking.sup_reference_error[-1, j]
        excess = tracking.peak_force[-1] / fe - 1
        lines.append(
            f"Tracking ILC drives X_k toward X_d: sup|X_d − X_k| on {axis} falls from "
            f"{first:.3g} {unit} (trial 0) to {last:.3g} {unit} (trial {tracking.trials - 1}), "
            f"and its last trial presses with a peak force of {tracking.peak_force[-1]:.4g} N, "
            f"{100 * excess:+.0f} % against F_e's {fe:.4g} N."
        )
    for name in ("eq16", "eq16_constant", "plant_inversion", "norm_optimal"):
        if name in names:
            r = comparison.result(name)
            lines.append(
                f"{r.label}: peak force {r.peak_force[-1]:.4g} N "
                f"({100 * (r.peak_force[-1] / fe - 1):+.1f} % of F_e), sup|F_e − F_k| "
                f"{r.sup_force_error[-1]:.3g} N, sup|X_e − X_k| on {axis} "
                f"{r.sup_ideal_error[-1, j]:.2g} {unit}."
            )
    return "\n".join(f"- {line}" for line in lines)


def panda_comparison(
    trials: int = PANDA_TRIALS, scenario: str = "realistic", q_cutoff_hz: float | None = None
) -> Comparison:
    """The five laws of :data:`TT3000_LAWS` on the Panda table task
    (:func:`ilic.experiments.panda_table`) on the ``scenario`` plant."""
    from ilic.experiments.cartesian import panda_table

    return compare(panda_table(), TT3000_LAWS, trials, scenario=scenario, q_cutoff_hz=q_cutoff_hz)


@dataclass(frozen=True)
class NormOptimalChecks:
    """Runs the page cites beside the tables: the norm-optimal law on the ideal TT3000 (RMS ŵ
    per trial); what it identifies of the realistic Panda table from trial 0's log (k from
    the force's own direction and from the contact positions' spread, μ̂); and its RMS ŵ on z
    per trial on that plant with the friction in its linearisation and without (μ̂ = 0)."""

    tt3000_ideal: np.ndarray  # (K, 3)
    panda_k_force_direction: float  # [N/m]
    panda_k_surface: float  # [N/m]
    panda_friction: float  # μ̂
    panda_with_friction: np.ndarray  # (K,)
    panda_without_friction: np.ndarray  # (K,)


def norm_optimal_checks(trials: int = 8, panda_trials: int = 5) -> NormOptimalChecks:
    """The runs of :class:`NormOptimalChecks` (about ten seconds)."""
    from dataclasses import replace

    from ilic.experiments.cartesian import panda_table
    from ilic.experiments.scenarios import with_scenario
    from ilic.experiments.tt3000 import tt3000_paper
    from ilic.io.logs import TrialLog
    from ilic.laws.norm_optimal import estimate_contact_friction
    from ilic.learner import Learner

    tt3000 = tt3000_paper().setup
    history = learn(tt3000, NormOptimalLaw.for_setup(tt3000), trials, progress=False)
    panda = with_scenario(panda_table(), "realistic")
    setup, delay = panda.setup, known_delay(panda.setup)
    law = NormOptimalLaw.for_setup(setup, delay_samples=delay)
    learner = Learner.for_setup(setup, law, panda.measurement)
    trial = learner.measure(TrialLog.from_record(run_trial(setup)))
    tilted = _along_the_force(trial.x, trial.force, trial.contact)
    surface = trial.surface.matrix()  # the learner's identification
    friction = estimate_contact_friction(trial.xd, trial.force, trial.contact, surface)[0]
    runs = []
    for chosen in (law, replace(law, sliding_speed=1e9)):  # no sample slides: μ̂ = 0
        run = learn(setup, chosen, panda_trials, progress=False, measurement=panda.measurement)
        runs.append(run.error_norms("w_measured", "rms")[:, 2])
    return NormOptimalChecks(
        history.error_norms("w_measured", "rms"), tilted,
        float(np.linalg.eigvalsh(surface)[-1]), friction, *runs,
    )  # fmt: skip


def _along_the_force(x: np.ndarray, force: np.ndarray, contact: np.ndarray) -> float:
    """k [N/m] of the naive estimate: the slope of n·F on n·X along the force's principal
    direction n over the contact samples, which friction tilts (the estimate the learner's
    identification replaced, docs/surface_identification.md)."""
    rows = np.asarray(contact, dtype=bool)
    normal = np.linalg.svd(force[rows], full_matrices=False)[2][0]
    along_force, along_x = force[rows] @ normal, x[rows] @ normal
    design = np.column_stack([np.ones(len(along_x)), -along_x])
    return abs(float(np.linalg.lstsq(design, along_force, rcond=None)[0][1]))


def _span(values: list[float]) -> str:
    low, high = f"{min(values):.2g}", f"{max(values):.2g}"
    return low if low == high else f"{low}–{high}"


def _sequence(values: np.ndarray) -> str:
    return " → ".join(f"{v:.3g}" for v in values)


def _reductions(result: LawResult, axes: list[str]) -> str:
    ratios = result.rms_w[0] / result.rms_w[-1]
    return ", ".join(f"{a} {r:.3g}×" for a, r in zip(axes, ratios, strict=True))


def markdown_page(
    tt3000: Comparison,
    panda: Comparison | None,
    command: str,
    checks: NormOptimalChecks | None = None,
    panda_filtered: Comparison | None = None,
) -> str:
    """docs/compare.md from the TT3000 comparison and (optionally) the Panda table's and the
    norm-optimal checks."""
    trials = tt3000.results[0].trials
    norm_optimal = tt3000.result("norm_optimal") if "norm_optimal" in tt3000.law_names else None
    eq16 = tt3000.result("eq16") if "eq16" in tt3000.law_names else None
    axes = tt3000.axes
    lines = [
        "# Learning laws side by side",
        "",
        f"Written by `{command}` (`ilic/experiments/compare.py`); do not edit",
        "by hand. The tables come from",
        f"`ilic compare tt3000 --scenario realistic --trials {trials}` and",
        "`ilic compare panda_table --scenario realistic --trials "
        f"{panda.results[0].trials if panda else PANDA_TRIALS}` (with `--q-cutoff "
        f"{PANDA_Q_CUTOFF_HZ:g}` for the second Panda table); in Python",
        "`ilic.experiments.compare(experiment, laws, trials, scenario=...)`, and",
        "`ilic.experiments.compare.readme_table(figure_path)` returns the TT3000 table.",
        "",
        "Every law is built on the experiment's nominal model (never the plant), leads by the",
        "plant's one-sample control delay and reads only its trials' logs. RMS ŵ is what the",
        "learner computes from the log; X_e, F_e are the ideal response of eqs. 21–22, X_d the",
        'reference. Per-axis cells list the task axes in order; "—" is never reached; a',
        "largest growth below 1× means RMS ŵ fell on every trial and axis; the update's time is",
        "the median of its updates, in brackets against the median trial (the compiled loop",
        "with the plant's sensing).",
        "",
        "## The TT3000 of Section 5",
        "",
        "`ilic.experiments.tt3000_paper()` (PD gains chosen for the arm, joint 1 stiff against",
        "gravity, the plane along joint 1) on its `realistic` plant (docs/plant.md: inertial",
        "errors, friction, saturation, one sample of delay, the rig's encoders and 0.5 N force",
        "noise, a Hunt–Crossley plane); the learner's FFT derivatives at 40, 2, 2 Hz, contact",
        f"where |F̂| > 2 N. {trials} trials per law.",
        "",
        tt3000.markdown(),
        "",
        "![RMS of ŵ per trial for every law, and the last trial's contact force against",
        "F_e](figures/compare_tt3000.png)",
        "",
        "### Remark 1",
        "",
        "The paper's argument for learning an impedance (Remark 1, Section 2): conventional",
        "learning control tracks X_d, and in contact that means pressing into the surface until",
        "X_k = X_d, whatever force it takes; eq. 16 learns the relation of force and motion and",
        "settles on X_e, F_e.",
        "",
        remark1(tt3000),
        "",
        "### Reading it",
        "",
        "- **PD alone** is trial 0 repeated: its RMS ŵ stays where it starts (the last trial",
        "  differs from the first only by the sensors' noise).",
        "- **Tracking ILC** (Γ_p = K_p, Γ_d = K_v on X_d − X̂) removes the tracking error and",
        "  with it any compliance: it converges to a motion, not to the target impedance, so its",
        "  RMS ŵ stays high.",
    ]
    if eq16 is not None:
        lines += [
            "- **Eq. 16 with the model-based L(q) = ½ M̂ M_m⁻¹** satisfies eq. 17 with p = ½ but",
            "  learns slowly on this arm: the PD loop is much stiffer than the target",
            "  (joint 1: K_p = 16000 N/m against K_m = 800 N/m), so at low frequency one trial",
            "  removes only about γ (M/M_m)(K_m/K_p) of the error (docs/eq17_long_trials.md);",
            f"  in {trials} trials RMS ŵ fell {_reductions(eq16, axes)}. The TT3000's own eq. 16",
            "  experiment (`tt3000_eq16`) matches the PD gains to the target and Q-filters joint 1",
            "  instead.",
        ]
    if norm_optimal is not None:
        tens = norm_optimal.trials_to(10.0)
        hundreds = norm_optimal.trials_to(100.0)
        lines += [
            "- **Norm-optimal ILC** minimises ‖ŵ_(k+1)‖²_Q + ‖m_(k+1) − m_k‖²_R over the trial on",
            "  the nominal loop linearised along the last trial (`ilic.laws.norm_optimal`,",
            "  `ilic.laws.lifted_loop`: Pinocchio's RNEA derivatives per sample, the PD loop's u",
            "  held over the sample as the controller holds it, a Riccati recursion; compiled),",
            f"  Q = I, R = ρ ĜᵀĜ with ρ = {REGULARIZATION:g}. It reaches 10× in "
            + ", ".join(f"{a} {_trials(k)}" for a, k in zip(axes, tens, strict=True))
            + " trials and 100× in "
            + ", ".join(f"{a} {_trials(k)}" for a, k in zip(axes, hundreds, strict=True))
            + ";",
            f"  in {trials} trials {_reductions(norm_optimal, axes)}.",
        ]
        floor = [r.rms_w[-3:, 0].mean() for r in tt3000.results
                 if r.name in ("plant_inversion", "norm_optimal")]  # fmt: skip
        reached = [k for r in tt3000.results if r.name in ("plant_inversion", "norm_optimal")
                   for k in r.trials_to(100.0)[:1] if k is not None]  # fmt: skip
        if floor and not reached:
            lines += [
                f"- On {axes[0]} neither model-based impedance law reaches 100×: both level off",
                f"  at {_span(floor)} N RMS (mean of their last three trials),",
                "  the level the force sensor's noise and the encoders' counts leave in ŵ after",
                "  the learner's filter; past it RMS ŵ moves with the noise, which is what their",
                "  largest growth measures (late trials at that level).",
            ]
        lines += [
            "- Anchors to measure against: norm-optimal ILC on real arms reaches about 7× RMS",
            "  reduction in under 20 trials (Hofer et al. 2019), model-learning ILC converges in",
            "  5–10 trials on real robots (Meindl et al. 2024).",
        ]
    if norm_optimal is not None and checks is not None:
        ideal = checks.tt3000_ideal
        falls = bool(np.all(ideal[1:] < ideal[:-1]))
        lines += [
            "- On the ideal TT3000 (the model itself, exact sensing) the norm-optimal law's RMS ŵ",
            f"  {'falls on every trial and axis' if falls else 'does not fall on every trial'}"
            f" (tests/test_laws_norm_optimal.py); from trial 0 to trial {len(ideal) - 1}",
            "  "
            + ", ".join(f"{a} {r:.3g}×" for a, r in zip(axes, ideal[0] / ideal[-1], strict=True))
            + ". On joint 1 the contact onset moves trial by trial and the linearisation",
            "  keeps the last trial's contact samples, so it converges one onset step at a time.",
        ]
    if panda is not None:
        pn = panda.result("norm_optimal") if "norm_optimal" in panda.law_names else None
        lines += [
            "",
            "## The Panda table",
            "",
            "`ilic.experiments.panda_table()` (hand position on a table, 7 joints, 1501 samples at",
            "500 Hz) on its `realistic` plant (link errors, a 1 kg payload, the joint friction of",
            "Gaz et al., saturation, one sample of delay, a Hunt–Crossley table with Coulomb",
            "friction μ = 0.2, 19-bit encoders, 0.3 N force noise, FFT derivatives at 20 Hz).",
            f"{panda.results[0].trials} trials per law.",
            "",
            panda.markdown(),
            "",
            "![RMS of ŵ per trial for every law on the Panda table, and the last trial's contact",
            "force against F_e](figures/compare_panda.png)",
            "",
            remark1(panda),
        ]
        if pn is not None:
            lines += [
                "",
                "On a redundant arm the norm-optimal law's default R also weighs the null space",
                "(`null_space_weight` ν = 1): a change of m that moves only the joints the task",
                "does not see costs as much as the impedance error it would cancel; without it the",
                "minimiser plans large null-space motions whose small, delayed effect on w the",
                "linearisation does not hold. Its linearisation needs the table, which it",
                "identifies from each log: the normal from the contact positions' spread, since",
                "the table's friction tilts the force off the normal, and the friction itself,",
                "which makes every change of the normal force drag the tangential force along",
                "(δF_t = −μ̂ u δF_n).",
            ]
        if pn is not None:
            lowest = int(np.argmin(pn.rms_w[:, panda.contact_axis]))
            z = panda.axes[panda.contact_axis]
            last = pn.trials - 1
            if lowest < last:
                lines += [
                    "",
                    f"Unfiltered, the norm-optimal law's RMS ŵ on {z} falls to "
                    f"{pn.rms_w[lowest, panda.contact_axis]:.3g} N at trial {lowest}",
                    f"and then grows to {pn.rms_w[last, panda.contact_axis]:.3g} N at trial "
                    f"{last}: its largest change of m in the last trial is at",
                    f"t = {pn.last_change_time:.3f} s, "
                    f"{1e3 * (pn.last_change_time - pn.contact_onset):.0f} ms after the contact "
                    f"onset (t = {pn.contact_onset:.3f} s), where the",
                    "Hunt–Crossley impact and an onset that moves from trial to trial are farthest",
                    "from a linearisation along the last trial, and a near-inverse (ρ = 10⁻⁵)",
                    "updates the most. The same laws with one Q-filter at "
                    f"{PANDA_Q_CUTOFF_HZ:g} Hz on every update",
                    "(`ilic compare panda_table --scenario realistic --q-cutoff "
                    f"{PANDA_Q_CUTOFF_HZ:g}`):",
                ]
            if panda_filtered is not None:
                lines += ["", panda_filtered.markdown()]
        if pn is not None and checks is not None:
            lines += [
                "",
                "From trial 0's log: k = "
                f"{checks.panda_k_force_direction:.3g} N/m on the force's own direction (the",
                "sliding reads as penetration on a tilted normal), k = "
                f"{checks.panda_k_surface:.4g} N/m on the normal",
                f"of the contact positions, μ̂ = {checks.panda_friction:.3g} (the plant: 10⁴ N/m,",
                "μ = 0.2). RMS ŵ on z per trial with the friction in the linearisation:",
                f"{_sequence(checks.panda_with_friction)} N; without it (μ̂ = 0):",
                f"{_sequence(checks.panda_without_friction)} N.",
            ]
    lines += [
        "",
        "## The update's time",
        "",
        "`python benchmarks/norm_optimal.py` times one norm-optimal update (the linearisation",
        "along the trial and the Riccati recursion, both in `ilic/sim/_rollout.cpp`) against",
        "one trial of the realistic plant, in alternation, best of seven. The `update (÷ trial)`",
        "column above is the same ratio within the comparison runs.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Write docs/compare.md and docs/figures/compare_tt3000.png, compare_panda.png
    (argument: the docs folder)."""
    args = sys.argv[1:] if argv is None else argv
    docs = Path(args[0]) if args else Path("docs")
    tt3000 = tt3000_comparison()
    panda = panda_comparison()
    panda_filtered = panda_comparison(q_cutoff_hz=PANDA_Q_CUTOFF_HZ)
    (docs / "figures").mkdir(parents=True, exist_ok=True)
    tt3000.plot(docs / "figures" / "compare_tt3000.png")
    panda.plot(docs / "figures" / "compare_panda.png")
    checks = norm_optimal_checks()
    command = "python -m ilic.experiments.compare"
    text = markdown_page(tt3000, panda, command, checks, panda_filtered)
    (docs / "compare.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

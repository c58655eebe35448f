"""The tables of measured figures in the README and the site's pages, written by this script
from fresh runs.

    python -m ilic.experiments.report [--root .] [--check] [--only NAMES] [--figures DIR]

Each table sits in the README or a page of ``docs/`` between ``<!-- report:NAME -->`` and
``<!-- /report:NAME -->``; this module computes every one of them (:data:`SECTIONS`) and
writes them there, or with ``--check`` says which differ (exit 1). ``--figures`` also writes
the README's figures of the realistic TT3000 run. tests/test_readme.py runs the sections
afresh and checks that the documents show what they give (:func:`differences`: the same
text, every number within a factor of two), so a claim cannot drift from the code.

The sections (25 trials each, seeded: every run gives the same figures):

- ``tt3000``: Section 5 on the ``realistic`` TT3000 plant (docs/plant.md: mass errors,
  friction, saturation, one sample of delay, the rig's encoders and force sensor), for the
  default law (plant inversion) and the constant-L law of eq. 16;
- ``tt3000_ideal``: the same on the ``ideal`` plant (the model, exact sensing): the
  noise-free limit;
- ``cartesian``: the Panda table task on its ``realistic`` plant (a 1 kg payload unknown to
  the model, joint friction, table friction μ = 0.2, 19-bit encoders, 0.3 N force noise),
  and the Panda and UR5 table tasks on the ideal plant;
- ``rig_sensing``: the TT3000 with the rig's sensors on the ideal plant, derivatives by the
  FFT filter against central differences (Remark 3).
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import cache
from pathlib import Path

import numpy as np

from ilic.experiments.experiment import Experiment
from ilic.experiments.figures import number, span
from ilic.io.history import History

TRIALS = 25

# -- runs ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Run:
    """A learning run and the figures the tables take from it."""

    experiment: Experiment
    history: History
    ideal_position: np.ndarray  # X_e (N, m)
    ideal_force: np.ndarray  # F_e (N, m)

    @property
    def contact_axis(self) -> int:
        normal = getattr(self.experiment.setup.environment, "normal", None)
        return 0 if normal is None else int(np.argmax(np.abs(normal)))

    def norms(self, quantity: str, kind: str) -> np.ndarray:
        """(K, m) per trial and axis."""
        if quantity == "ideal_error":
            signal = np.stack([self.ideal_position - r.x for r in self.history.trials])
            return np.abs(signal).max(axis=1) if kind == "sup" else np.sqrt((signal**2).mean(1))
        return self.history.error_norms(quantity, kind)

    def peak_force(self, k: int) -> float:
        return float(np.abs(self.history[k].force[:, self.contact_axis]).max())

    @property
    def ideal_peak_force(self) -> float:
        return float(np.abs(self.ideal_force[:, self.contact_axis]).max())


def learn_run(experiment: Experiment, trials: int = TRIALS) -> Run:
    """Learn ``trials`` trials of an experiment, as ``ilic run`` does (its measurement)."""
    from ilic.learning import learn

    ideal = experiment.ideal()
    history = learn(
        experiment.setup, experiment.law, trials, progress=False,
        measurement=experiment.measurement,
    )  # fmt: skip
    return Run(experiment, history, ideal.position, ideal.force)


@cache
def tt3000_run(law: str, scenario: str) -> Run:
    from ilic.experiments.experiment_file import bundled_experiment, load_experiment
    from ilic.experiments.scenarios import with_scenario

    name = "tt3000" if law == "plant_inversion" else "tt3000_eq16"
    return learn_run(with_scenario(load_experiment(bundled_experiment(name)), scenario))


@cache
def table_run(name: str, scenario: str | None) -> Run:
    from ilic.experiments.experiment_file import bundled_experiment, load_experiment
    from ilic.experiments.scenarios import with_scenario

    experiment = load_experiment(bundled_experiment(name))
    if scenario is not None:
        experiment = with_scenario(experiment, scenario)
    return learn_run(experiment)


@cache
def rig_run(differentiation: str) -> Run:
    from ilic.experiments import tt3000_paper
    from ilic.experiments.robustness import rig_measurement, rig_sensing

    experiment = tt3000_paper()
    experiment = replace(
        experiment,
        setup=replace(experiment.setup, sensing=rig_sensing()),
        measurement=rig_measurement(differentiation),
    )
    return learn_run(experiment)


# -- formatting ------------------------------------------------------------------------------


def force_unit(unit: str) -> str:
    return "N" if unit == "m" else "N m"


def header(axes: Sequence[str], contact: int) -> list[str]:
    cells = [f"{a} (contact axis)" if j == contact else a for j, a in enumerate(axes)]
    return ["| | " + " | ".join(cells) + " |", "|---" * (len(axes) + 1) + "|"]


def row(label: str, cells: Sequence[str]) -> str:
    return f"| {label} | " + " | ".join(cells) + " |"


def learning_table(run: Run) -> list[str]:
    """The per-axis rows of one run: what the learner sees, the true state, the motion, the
    force; the first and the last trial."""
    setup, history = run.experiment.setup, run.history
    axes, units = list(setup.task.axis_names), list(setup.task.units)
    last = len(history) - 1
    seen_rms, seen_sup = run.norms("w_measured", "rms"), run.norms("w_measured", "sup")
    true_rms = run.norms("w", "rms")
    motion = run.norms("ideal_error", "sup")
    growth = (seen_rms[2:] / seen_rms[1:-1]).max(axis=0) if len(history) > 2 else None
    where = [
        float(history.time[int(np.argmax(np.abs(history[0].w_measured[:, j])))])
        for j in range(len(axes))
    ]
    fu = [force_unit(u) for u in units]
    lines = header(axes, run.contact_axis)
    lines.append(row(f"RMS ŵ, trial 0 → {last} (what the learner computes from the log)", [
        span(seen_rms[0, j], seen_rms[-1, j], fu[j]) for j in range(len(axes))
    ]))  # fmt: skip
    lines.append(row(f"sup\\|ŵ\\|, trial 0 → {last} (t of trial 0's sup)", [
        f"{span(seen_sup[0, j], seen_sup[-1, j], fu[j])}, t = {where[j]:.2f} s"
        for j in range(len(axes))
    ]))  # fmt: skip
    lines.append(row(f"RMS w of the true state, trial 0 → {last}", [
        span(true_rms[0, j], true_rms[-1, j], fu[j]) for j in range(len(axes))
    ]))  # fmt: skip
    lines.append(row(f"sup\\|X_e − X_k\\|, trial 0 → {last}", [
        span(motion[0, j], motion[-1, j], units[j]) for j in range(len(axes))
    ]))  # fmt: skip
    if growth is not None:
        lines.append(row("largest trial-to-trial ratio of RMS ŵ after trial 1", [
            number(g, 2) for g in growth
        ]))  # fmt: skip
    peak, ideal = run.peak_force(last), run.ideal_peak_force
    error = 100 * abs(peak - ideal) / ideal if ideal > 0 else float("nan")
    lines += ["", (
        f"Peak contact force on {axes[run.contact_axis]}: {number(run.peak_force(0))} N in "
        f"trial 0, {number(peak)} N in trial {last}; F_e peaks at {number(ideal)} N "
        f"({number(error, 2)} % off)."
    )]  # fmt: skip
    saturated = history[-1].saturated.sum(axis=0)
    if np.any(saturated):
        names = setup.robot.joint_names
        counts = ", ".join(f"{names[j]} {int(c)}" for j, c in enumerate(saturated) if c)
        lines[-1] += f" Samples where u saturated in trial {last}: {counts}."
    return lines


# -- sections -----------------------------------------------------------------------------


def tt3000_section() -> str:
    """Section 5 on the realistic TT3000, both laws."""
    out = []
    for law, title in (("plant_inversion", "Default law: eq. 16 with L inverting the nominal "
                        "loop (plant inversion, γ = ½)"),
                       ("eq16", "Constant L of eq. 16, Q-filtered on joint 1")):  # fmt: skip
        out += [f"**{title}**", ""] + learning_table(tt3000_run(law, "realistic")) + [""]
    return "\n".join(out).rstrip() + "\n"


def tt3000_ideal_section() -> str:
    """Section 5 on the ideal TT3000 (the model, exact sensing), both laws."""
    out = []
    for law, title in (("plant_inversion", "Plant inversion"), ("eq16", "Constant L")):
        out += [f"**{title}**", ""] + learning_table(tt3000_run(law, "ideal")) + [""]
    return "\n".join(out).rstrip() + "\n"


def cartesian_section() -> str:
    """The Panda table on its realistic plant, and the Panda and UR5 on the ideal one."""
    out = ["**Panda, realistic plant** (1 kg payload, friction, table μ = 0.2, sensors)", ""]
    out += learning_table(table_run("panda_table", "realistic")) + [""]
    out += ["**Panda, ideal plant**", ""] + learning_table(table_run("panda_table", None))
    out += ["", "**UR5 (full pose of `tool0`), ideal plant**", ""]
    out += learning_table(table_run("ur5_table", None))
    return "\n".join(out) + "\n"


def rig_sensing_section() -> str:
    """The rig's sensors on the ideal TT3000: FFT derivatives against central differences."""
    out = []
    for method, title in (("fft", "FFT filter (40 Hz on joint 1, 2 Hz on joints 2–3, the "
                           "force through the same filter)"),
                          ("central", "central differences")):  # fmt: skip
        out += [f"**{title}**", ""] + learning_table(rig_run(method)) + [""]
    return "\n".join(out).rstrip() + "\n"


@cache
def tt3000_comparison():
    from ilic.experiments.compare import tt3000_comparison as comparison

    return comparison(TRIALS, "realistic")


def compare_section() -> str:
    """The five laws side by side on the realistic TT3000 (:mod:`ilic.experiments.compare`),
    and what the comparison shows of Remark 1."""
    from ilic.experiments.compare import remark1

    comparison = tt3000_comparison()
    return comparison.markdown(timing=False) + "\n\n" + remark1(comparison) + "\n"


def surfaces_section() -> str:
    """Learning on surfaces the learner does not know: MuJoCo's and ilic's plants, surface
    friction μ = 0, 0.15, 0.3 (:mod:`ilic.experiments.surfaces`)."""
    from ilic.experiments.surfaces import surfaces_table

    return surfaces_table()


def safeguard_section() -> str:
    """The safeguard on a learning rate too high (:mod:`ilic.experiments.surfaces`)."""
    from ilic.experiments.surfaces import safeguard_table

    return safeguard_table()


def limits_section() -> str:
    """The Panda table task within a Franka-like rig's limits, and without
    (:mod:`ilic.experiments.limits_study`, docs/limits.md)."""
    from ilic.experiments.limits_study import limits_table, mujoco_run, table_runs

    return limits_table((*table_runs(), mujoco_run())) + "\n"


def limits_high_rate_section() -> str:
    """A learning rate too high under limits (docs/limits.md)."""
    from ilic.experiments.limits_study import high_rate_runs, high_rate_table

    return high_rate_table(high_rate_runs()) + "\n"


def headline_section() -> str:
    """The README's headline: what learning reaches on plants that are not the model, the
    learner reading only the logs (the runs of the other sections, not run again)."""
    from ilic.experiments.limits_study import table_runs
    from ilic.experiments.surfaces import surface_runs

    lines = [
        "| arm and plant (25 trials unless said) | RMS ŵ, trial 0 → last | sup\\|X_e − X_k\\| "
        "on the contact axis | peak force, last trial |",
        "|---|---|---|---|",
    ]

    def cells(rms: np.ndarray, axes: Sequence[str], motion: np.ndarray, unit: str,
              peak: float, ideal: float) -> str:  # fmt: skip
        reduction = ", ".join(f"{a} {number(r)}×" for a, r in zip(axes, rms[0] / rms[-1],
                                                                 strict=True))  # fmt: skip
        return (f"{reduction} | {number(motion[0])} → {number(motion[-1])} {unit} "
                f"({number(motion[0] / motion[-1])}×) | {number(peak)} N against F_e "
                f"{number(ideal)} N ({100 * (peak / ideal - 1):+.1f} %) |")  # fmt: skip

    for label, run in (("TT3000 (Section 5), ilic's realistic plant", tt3000_run(
            "plant_inversion", "realistic")), ("Panda table, ilic's realistic plant",
                                               table_run("panda_table", "realistic"))):  # fmt: skip
        axis = run.contact_axis
        motion = run.norms("ideal_error", "sup")[:, axis]
        unit = run.experiment.setup.task.units[axis]
        lines.append(f"| {label} | " + cells(
            run.norms("w_measured", "rms"), run.experiment.setup.task.axis_names, motion, unit,
            run.peak_force(-1), run.ideal_peak_force))  # fmt: skip
    for run in surface_runs():
        if run.engine == "mujoco" and run.friction == 0.3:
            name = "TT3000" if run.name == "tt3000" else "Panda table"
            unit = run.units[run.contact_axis]
            lines.append(f"| {name} on MuJoCo, surface friction μ = 0.3, {len(run.rms)} trials | "
                         + cells(run.rms, run.axes, run.motion, unit, float(run.peak[-1]),
                                 run.ideal_peak))  # fmt: skip
    kept = table_runs()[0]
    reduction = ", ".join(f"{a} {number(r)}×" for a, r in zip(kept.axes, kept.reduction,
                                                             strict=True))  # fmt: skip
    crossed = int(np.sum((kept.effort_share > 1) | (kept.rate_share > 1)
                         | (kept.force_share > 1)))  # fmt: skip
    lines.append(
        f"| Panda table, realistic, within a Franka's limits (80 % effort, 1000 N m/s, 60 N) | "
        f"{reduction} | {crossed} of {len(kept.rate_share)} trials cross a limit | "
        f"{number(kept.peak_force[-1])} N against F_e {number(kept.target_peak_force)} N "
        f"({100 * (kept.peak_force[-1] / kept.target_peak_force - 1):+.1f} %) |"
    )
    return "\n".join(lines) + "\n"


def end_fits_section() -> str:
    """The rig's FFT end fits compared (docs/fft_derivatives.md)."""
    from ilic.experiments.surfaces import end_fit_table

    return end_fit_table()


#: Every table this script writes: marker name → what computes it. A marker may sit in the
#: README or in any page of docs/ (:data:`DOCUMENTS`).
SECTIONS: dict[str, Callable[[], str]] = {
    "tt3000": tt3000_section,
    "tt3000_ideal": tt3000_ideal_section,
    "cartesian": cartesian_section,
    "rig_sensing": rig_sensing_section,
    "compare": compare_section,
    "surfaces": surfaces_section,
    "safeguard": safeguard_section,
    "end_fits": end_fits_section,
    "limits": limits_section,
    "headline": headline_section,
    "limits_high_rate": limits_high_rate_section,
}


def render(names: Sequence[str] | None = None) -> dict[str, str]:
    """The sections ``names`` (default all), freshly computed."""
    return {name: SECTIONS[name]() for name in (names or SECTIONS)}


# -- the README ---------------------------------------------------------------------------

MARKER = re.compile(r"(<!-- report:(\w+) -->\n)(.*?)(<!-- /report:\2 -->)", re.S)


def sections_of(text: str) -> dict[str, str]:
    """A document's sections by name."""
    return {m.group(2): m.group(3) for m in MARKER.finditer(text)}


def documents(root: str | Path) -> list[Path]:
    """The documents that hold tables of this script: the README and the pages of the site in
    docs/ (its sources, not its build or its generated pages)."""
    root = Path(root)
    generated = ("_build", "auto_examples", "reference")
    pages = [path for path in sorted((root / "docs").rglob("*.md"))
             if not set(path.relative_to(root / "docs").parts) & set(generated)]  # fmt: skip
    return [root / "README.md", *pages]


def shown_sections(root: str | Path) -> dict[str, tuple[Path, str]]:
    """Every section shown in the documents under ``root``: name → (document, text)."""
    shown: dict[str, tuple[Path, str]] = {}
    for path in documents(root):
        if path.is_file():
            for name, body in sections_of(path.read_text()).items():
                shown[name] = (path, body)
    return shown


def with_sections(text: str, tables: dict[str, str]) -> str:
    """``text`` with the given sections replaced; a section the README lacks is an error."""
    missing = set(tables) - set(sections_of(text))
    if missing:
        raise KeyError(f"the README has no section {', '.join(sorted(missing))}")

    def put(match: re.Match) -> str:
        name = match.group(2)
        body = tables.get(name, match.group(3))
        return f"{match.group(1)}{body}{match.group(4)}"

    return MARKER.sub(put, text)


NUMBER = re.compile(r"\d+(?:\.\d+)?(?:·10[⁻⁰¹²³⁴⁵⁶⁷⁸⁹]+)?")
SUPERSCRIPTS = str.maketrans("⁻⁰¹²³⁴⁵⁶⁷⁸⁹", "-0123456789")


def _value(token: str) -> tuple[float, float]:
    """(value, one unit of its last digit) of a number as :func:`number` writes it."""
    mantissa, _, exponent = token.partition("·10")
    scale = 10.0 ** int(exponent.translate(SUPERSCRIPTS)) if exponent else 1.0
    decimals = len(mantissa.partition(".")[2])
    return float(mantissa) * scale, 10.0**-decimals * scale


def differences(shown: str, fresh: str, factor: float = 2.0) -> list[str]:
    """Where a section shown in the README differs from a fresh one: the text around the
    numbers must be the same, and each number within ``factor`` of the fresh one (either
    way) or one unit of its last digit (a rounding that tipped the other way).

    The tolerance is the README's promise, a factor of two, not the rounding: the figures at
    the noise floor of 25 trials of learning from noisy sensors (the last trial's sup |ŵ|,
    per cent offsets of the peak force) move by tens of per cent between installs whose
    FFT and linear-algebra builds round differently, while a change in what the code does
    moves them by orders of magnitude."""
    text_shown, text_fresh = NUMBER.sub("#", shown), NUMBER.sub("#", fresh)
    if text_shown != text_fresh:
        for a, b in zip(text_shown.splitlines(), text_fresh.splitlines(), strict=False):
            if a != b:
                return [f"text differs: {a!r} against {b!r}"]
        return ["text differs in its number of lines"]
    problems = []
    for a, b in zip(NUMBER.findall(shown), NUMBER.findall(fresh), strict=True):
        (x, unit), (y, _) = _value(a), _value(b)
        if abs(x - y) <= unit * (1 + 1e-9):
            continue
        if x <= 0.0 or y <= 0.0 or max(x / y, y / x) > factor:
            problems.append(f"{a} in the README, {b} now")
    return problems


def write_figures(directory: str | Path) -> list[Path]:
    """The README's figures: the realistic TT3000 run (the analogues of Figs. 5–11) and the
    realistic Panda table's contact force against F_e."""
    from ilic.viz.plots import paper_figures, plot_signal_over_trials

    directory = Path(directory)
    paths = []
    for run in (tt3000_run("plant_inversion", "realistic"), table_run("panda_table", "realistic")):
        run.history.reference.update(x_ideal=run.ideal_position, force_ideal=run.ideal_force)
    tt3000 = tt3000_run("plant_inversion", "realistic")
    paths += paper_figures(tt3000.history, directory, contact_axis=tt3000.contact_axis)
    paths.append(tt3000_comparison().plot(directory / "compare_tt3000.png"))
    panda = table_run("panda_table", "realistic")
    axis = panda.contact_axis
    paths.append(plot_signal_over_trials(
        panda.history, "force", axis, directory / "panda_contact_force.png",
        ideal=panda.ideal_force[:, axis],
        title="Panda, realistic plant: contact force on z (the table's normal)",
        ylabel="F_z [N]",
    ))  # fmt: skip
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ilic.experiments.report",
                                     description=__doc__.splitlines()[0])  # fmt: skip
    parser.add_argument("--root", default=".", help="the repository: README.md and docs/")
    parser.add_argument("--check", action="store_true", help="only say which tables differ")
    parser.add_argument("--only", help="comma-separated sections (default: all)")
    parser.add_argument("--figures", help="also write the realistic TT3000's figures here")
    args = parser.parse_args(argv)
    names = args.only.split(",") if args.only else list(SECTIONS)
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        print(f"unknown section {', '.join(unknown)}; sections: {', '.join(SECTIONS)}",
              file=sys.stderr)  # fmt: skip
        return 2
    shown = shown_sections(args.root)
    missing = [n for n in names if n not in shown]
    if missing:
        print(f"no document under {args.root} has the section {', '.join(missing)}",
              file=sys.stderr)  # fmt: skip
        return 2
    tables = render(names)
    if args.check:
        bad = {n: differences(shown[n][1], t) for n, t in tables.items()}
        for name, problems in bad.items():
            for problem in problems:
                print(f"{name} ({shown[name][0]}): {problem}")
        return 1 if any(bad.values()) else 0
    from ilic.io.files import write_text_atomically

    for path in {shown[n][0] for n in names}:
        mine = {n: t for n, t in tables.items() if shown[n][0] == path}
        write_text_atomically(path, with_sections(path.read_text(), mine))
    if args.figures:
        write_figures(args.figures)
    print(f"wrote {', '.join(names)} in {', '.join(sorted({str(shown[n][0]) for n in names}))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

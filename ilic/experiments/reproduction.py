"""Run an experiment end to end: learning, ideal response, figures, trials.html,
summary.json — :func:`run_experiment` for any experiment (``ilic run``),
:func:`run_reproduction` for Section 5 on the TT3000 (``ilic reproduce``)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ilic.analysis.eq17 import eq17_gain, eq17_profile
from ilic.experiments.experiment import Experiment
from ilic.experiments.summary import contact_axis, experiment_summary, learning_summary
from ilic.experiments.tt3000 import paper_gains_setup
from ilic.io import strict_json
from ilic.io.files import make_folder, write_text_atomically
from ilic.io.history import History, Precision
from ilic.learning import check_run, learn, new_history
from ilic.viz.plots import paper_figures

Summariser = Callable[[Experiment, Any, Any], dict[str, Any]]

#: What :func:`run_experiment` writes in its folder besides the figures: the history
#: directory (docs/histories.md), the offline viewer, the summary.
OUTPUTS = ("history", "trials.html", "summary.json")


def experiment_outputs(
    experiment: Experiment, out: str | os.PathLike
) -> tuple[dict[str, Path], dict[str, Path]]:
    """The files (trials.html, summary.json, the figures) and folders (the history) that
    :func:`run_experiment` writes in ``out``, by a name for messages (``--out's history``),
    for :func:`ilic.cli.common.check_outputs`."""
    out = Path(out)
    axes = experiment.setup.task.axis_names
    names = [*OUTPUTS, "contact_force.png", "convergence.png"]
    names += [f"{kind}_{axis}.png" for axis in axes for kind in ("impedance_error",
              "reference_error")]  # fmt: skip
    files = {f"--out's {name}": out / name for name in names if name != "history"}
    return files, {"--out's history": out / "history"}


def run_experiment(
    experiment: Experiment,
    out: Path,
    *,
    trials: int | None = None,
    progress: bool = True,
    summarise: Summariser = experiment_summary,
    figures: bool = True,
    viewer: bool = True,
    on_trial: Callable[[History], None] | None = None,
    precision: Precision = "double",
) -> dict[str, Any]:
    """Learn for ``trials`` trials (default ``experiment.trials``) and write in ``out``:
    the history directory ``history`` (every trial, the reference, the ideal response X_e,
    F_e of eqs. 21–22 and, for an experiment from a file, the file's content), the figures,
    trials.html (every trial in the browser, :mod:`ilic.viz`) and summary.json. The learner
    reads each trial's log as ``experiment.measurement`` says; ``on_trial`` and
    ``precision`` (exact float64 by default; docs/histories.md) as in :func:`ilic.learn`.
    Every file is written atomically."""
    out = Path(out)
    setup, law = experiment.setup, experiment.law
    count = experiment.trials if trials is None else trials
    check_run(setup, law, count)
    make_folder(out)
    ideal = experiment.ideal()
    history_file = out / "history"
    history = new_history(setup, law, ideal)
    history.metadata["experiment"] = {"name": experiment.name, "spec": experiment.spec}
    history = learn(
        setup, law, count, path=history_file, history=history, progress=progress,
        measurement=experiment.measurement, on_trial=on_trial, precision=precision,
    )  # fmt: skip
    paths = paper_figures(history, out, contact_axis=contact_axis(setup)) if figures else []
    summary = summarise(experiment, history, ideal)
    summary.update(out=str(out), history=str(history_file), figures=[str(p) for p in paths])
    if viewer:
        from ilic.viz import export_html

        summary["viewer"] = str(export_html(history, out / "trials.html"))
    write_text_atomically(out / "summary.json", strict_json.dumps(summary, indent=2))
    return summary


def run_reproduction(
    experiment: Experiment,
    trials: int,
    out: Path,
    *,
    progress: bool = True,
    on_trial: Callable[[History], None] | None = None,
    precision: Precision = "double",
) -> dict[str, Any]:
    """:func:`run_experiment` with the TT3000 summary (:func:`summarise`)."""
    return run_experiment(
        experiment, out, trials=trials, progress=progress, summarise=summarise,
        on_trial=on_trial, precision=precision,
    )  # fmt: skip


def summarise(experiment: Experiment, history, ideal) -> dict[str, Any]:
    """:func:`learning_summary` on joint 1 (the contact axis), with eq. 17 for the designed
    gains and for the paper's gains of eq. 63."""
    paper_setup, paper_law = paper_gains_setup(experiment)
    paper = eq17_profile(paper_setup, paper_law)
    designed = eq17_profile(experiment.setup, eq17_gain(experiment.law))
    return {
        **learning_summary(experiment, history, ideal, contact_axis=0),
        "eq17_designed": {"max_p": designed.max, "at_time": float(designed.time[designed.worst])},
        "paper_gains": {
            "max_p": paper.max,
            "at_time": float(paper.time[paper.worst]),
            "verdict": (
                f"eq. 17 norm max p = {paper.max:.4g} (needs < 1): the paper's "
                "L = diag(2, 2, 60) is in controller units and fails on the SI model"
                if not paper.holds
                else f"eq. 17 holds, max p = {paper.max:.4g}"
            ),
        },
    }

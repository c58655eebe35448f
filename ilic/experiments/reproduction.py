"""Run an experiment end to end: learning, ideal response, figures, summary.json."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ilic.experiments.tt3000 import Experiment, paper_gains_setup
from ilic.gains import eq17_profile
from ilic.learning import learn, new_history
from ilic.plots import paper_figures


def run_reproduction(
    experiment: Experiment, trials: int, out: Path, *, progress: bool = True
) -> dict[str, Any]:
    """Learn for ``trials`` trials, save history.npz, the figures, trials.html (every trial in
    the browser, :mod:`ilic.visualization`) and summary.json in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    setup, law = experiment.setup, experiment.law
    ideal = experiment.ideal()
    history_file = out / "history.npz"
    history = new_history(setup, law, ideal)
    history = learn(setup, law, trials, path=history_file, history=history, progress=progress)
    figures = paper_figures(history, out)
    from ilic.visualization import export_html  # meshcat: imported only when needed

    viewer = export_html(history, out / "trials.html")
    summary = summarise(experiment, history, ideal)
    summary.update(out=str(out), history=str(history_file), figures=[str(p) for p in figures],
                   viewer=str(viewer))  # fmt: skip
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def summarise(experiment: Experiment, history, ideal) -> dict[str, Any]:
    """Per trial and axis: sup|w|, sup|X_d − X_k|, sup|X_e − X_k|, peak contact force."""
    sup_w = history.error_norms("w", "sup")
    sup_ref = history.error_norms("reference_error", "sup")
    sup_ideal = history.error_norms("ideal_error", "sup")
    forces = history.stacked("force")
    rows = [
        {
            "trial": k,
            "sup_w": sup_w[k].tolist(),
            "sup_reference_error": sup_ref[k].tolist(),
            "sup_ideal_error": sup_ideal[k].tolist(),
            "peak_force": float(np.abs(forces[k]).max()),
            "sup_force_error": float(np.abs(forces[k] - ideal.force).max()),
        }
        for k in range(len(history))
    ]
    paper_setup, paper_law = paper_gains_setup(experiment)
    paper = eq17_profile(paper_setup, paper_law)
    designed = eq17_profile(experiment.setup, experiment.law)
    return {
        "experiment": experiment.name,
        "notes": experiment.notes,
        "axes": history.metadata["axes"],
        "units": history.metadata["units"],
        "trials": rows,
        "w_reduction": (sup_w[0] / sup_w[-1]).tolist(),
        "ideal_error_reduction": (sup_ideal[0] / sup_ideal[-1]).tolist(),
        "max_growth_after_first": (sup_w[2:] / sup_w[1:-1]).max(axis=0).tolist()
        if len(history) > 2
        else None,
        "ideal_peak_force": float(np.abs(ideal.force).max()),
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
        "failure": history.failure,
    }

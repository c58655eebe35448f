"""The per-trial summary every experiment reports (summary.json, ``--json``), and the
diagnostics it adds for any arm (contact axis, null-space deviation, eq. 17)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ilic.errors import InputError
from ilic.experiments.experiment import Experiment
from ilic.io.history import History
from ilic.sim.ideal_response import IdealResponse
from ilic.sim.setup import Setup


def learning_summary(
    experiment: Experiment, history: History, ideal: IdealResponse, contact_axis: int
) -> dict[str, Any]:
    """Per trial and axis: sup and RMS of the true w and of the learner's ŵ, sup|X_d − X_k|,
    sup|X_e − X_k|; on the contact axis the peak force and sup|F_e − F_k|; and the reductions
    from the first trial to the last (``w_reduction``: sup of the true w)."""
    sup_w = history.error_norms("w", "sup")
    rms_w = history.error_norms("w", "rms")
    sup_seen = history.error_norms("w_measured", "sup")
    rms_seen = history.error_norms("w_measured", "rms")
    sup_ref = history.error_norms("reference_error", "sup")
    sup_ideal = history.error_norms("ideal_error", "sup")
    forces = history.stacked("force")[:, :, contact_axis]
    ideal_force = ideal.force[:, contact_axis]
    rows = [
        {
            "trial": k,
            "sup_w": sup_w[k].tolist(),
            "rms_w": rms_w[k].tolist(),
            "sup_w_measured": sup_seen[k].tolist(),
            "rms_w_measured": rms_seen[k].tolist(),
            "sup_reference_error": sup_ref[k].tolist(),
            "sup_ideal_error": sup_ideal[k].tolist(),
            "peak_force": float(np.abs(forces[k]).max()),
            "sup_force_error": float(np.abs(forces[k] - ideal_force).max()),
        }
        for k in range(len(history))
    ]
    growth = (sup_w[2:] / sup_w[1:-1]).max(axis=0).tolist() if len(history) > 2 else None
    return {
        "experiment": experiment.name,
        "notes": experiment.notes,
        "axes": history.metadata["axes"],
        "units": history.metadata["units"],
        "trials": rows,
        "w_reduction": (sup_w[0] / sup_w[-1]).tolist(),
        "rms_w_reduction": (rms_w[0] / rms_w[-1]).tolist(),
        "w_measured_reduction": (sup_seen[0] / sup_seen[-1]).tolist(),
        "rms_w_measured_reduction": (rms_seen[0] / rms_seen[-1]).tolist(),
        "ideal_error_reduction": (sup_ideal[0] / sup_ideal[-1]).tolist(),
        "max_growth_after_first": growth,
        "ideal_peak_force": float(np.abs(ideal_force).max()),
        "failure": history.failure,
    }


def contact_axis(setup: Setup) -> int:
    """The task axis a surface pushes along: the largest component of a
    CompliantSurface's normal (axis 0 without a surface)."""
    normal = getattr(setup.environment, "normal", None)
    return 0 if normal is None else int(np.argmax(np.abs(normal)))


def null_space_deviation(setup: Setup, history: History) -> np.ndarray:
    """Per trial, max over t of |(I − J⁺J)(q_d)(q_k − q_d)| [rad]: the part of the joint
    error the task cannot see (zero for a square J)."""
    q_ref = setup.joint_samples.position
    eye = np.eye(setup.robot.nv)
    projector = np.empty((len(q_ref), *eye.shape))
    for i, qd in enumerate(q_ref):
        jac = setup.task.jacobian(qd)
        projector[i] = eye - np.linalg.pinv(jac) @ jac
    return np.array([
        float(np.linalg.norm(np.einsum("inm,im->in", projector, r.q - q_ref), axis=1).max())
        for r in history.trials
    ])  # fmt: skip


def experiment_summary(
    experiment: Experiment, history: History, ideal: IdealResponse
) -> dict[str, Any]:
    """:func:`learning_summary` on the surface's axis, the reduction of the measured ŵ, the
    null-space deviation per trial (a redundant arm) and eq. 17 for the law's L."""
    from ilic.analysis.eq17 import eq17_gain, eq17_profile

    setup = experiment.setup
    axis = contact_axis(setup)
    summary = learning_summary(experiment, history, ideal, axis)
    summary["contact_axis"] = history.metadata["axes"][axis]
    redundant = setup.task.dim < setup.robot.nv
    null = null_space_deviation(setup, history) if redundant else np.zeros(len(history))
    for k, row in enumerate(summary["trials"]):
        row["null_space_deviation"] = float(null[k])
        row["contact_samples"] = int(history[k].contact.sum())
    try:
        gain = eq17_gain(experiment.law)
    except InputError:  # a law with no L of eq. 16 (norm-optimal, tracking, the PD loop)
        summary["eq17"] = None
        return summary
    profile = eq17_profile(setup, gain)
    summary["eq17"] = {
        "task_space_max": float(profile.task_norm.max()),
        "joint_space_max": float(profile.norm.max()),
        "redundant": profile.redundant,
        "at_time": float(profile.time[profile.worst]),
    }
    return summary

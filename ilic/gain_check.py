"""Checking and designing learning gains before a run: eq. 17 and monotonic convergence
together, with the text formats of the ``ilic check-gains`` / ``design-gains`` commands.

Matrix text: ``50,40,40`` is a diagonal, ``1,2;3,4`` a full matrix (rows separated by
``;``), a single number ``s`` is s·I. Environment text: ``none`` or
``plane:AXIS:OFFSET:STIFFNESS[:DAMPING[:MASS]]`` — a compliant plane whose normal is the
task axis AXIS (``-AXIS`` for the opposite direction), e.g. ``plane:joint1:-0.02:3000``.
Trajectory files: an ilic History (``.npz``: its reference q_d) or CSV with a header
``time,<joint names...>`` [s, rad or m].
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ilic.convergence import MonotonicityReport, monotonic_convergence
from ilic.environment import CompliantSurface, Environment, FreeSpace
from ilic.errors import InputError, TrajectoryError
from ilic.gains import (
    ContractionProfile,
    design_constant_gain,
    eq17_profile,
    matched_pd_gains,
    model_based_gain,
    robustness,
    with_gains,
)
from ilic.learning import LearningLaw, QFilter
from ilic.records import History, TrialRecord
from ilic.reference import SampledTrajectory
from ilic.setup import Setup
from ilic.task_space import TaskSpace


def parse_matrix(text: str, size: int, name: str) -> np.ndarray:
    """A matrix from text (see the module docstring), checked to be size × size."""
    rows = [row for row in text.replace(" ", "").split(";") if row]
    try:
        values = [[float(v) for v in row.split(",")] for row in rows]
    except ValueError as e:
        raise InputError(f"{name}: cannot read {text!r} as numbers ({e})") from None
    if not values:
        raise InputError(f"{name}: empty matrix")
    if any(not np.isfinite(v) for row in values for v in row):
        raise InputError(f"{name}: values must be finite, got {text!r}")
    if len(values) == 1:
        row = values[0]
        if len(row) == 1:
            return row[0] * np.eye(size)
        if len(row) != size:
            raise InputError(f"{name}: expected {size} diagonal values, got {len(row)} in {text!r}")
        return np.diag(row)
    if len(values) != size or any(len(row) != size for row in values):
        shape = f"{len(values)}x{'/'.join(str(len(r)) for r in values)}"
        raise InputError(f"{name}: expected a {size}x{size} matrix, got {shape} in {text!r}")
    return np.array(values)


def format_matrix(matrix: np.ndarray, digits: int = 6) -> str:
    """Text that :func:`parse_matrix` reads back: a diagonal when the matrix is diagonal."""
    matrix = np.asarray(matrix)
    if matrix.shape[0] == matrix.shape[1] and np.allclose(matrix, np.diag(np.diag(matrix))):
        return ",".join(f"{v:.{digits}g}" for v in np.diag(matrix))
    return ";".join(",".join(f"{v:.{digits}g}" for v in row) for row in matrix)


def parse_environment(text: str, task: TaskSpace) -> Environment:
    """``none`` or a ``plane:...`` spec (see the module docstring) over the task axes."""
    if text in ("none", "free", ""):
        return FreeSpace(task.dim)
    parts = text.split(":")
    if parts[0] != "plane" or not 4 <= len(parts) <= 6:
        raise InputError(
            f"environment must be 'none' or 'plane:AXIS:OFFSET:STIFFNESS[:DAMPING[:MASS]]', "
            f"got {text!r}"
        )
    axis = parts[1]
    sign = -1.0 if axis.startswith("-") else 1.0
    axis = axis.lstrip("+-")
    if axis not in task.axis_names:
        raise InputError(f"environment: unknown axis {axis!r}; axes: {', '.join(task.axis_names)}")
    normal = np.zeros(task.dim)
    normal[task.axis_names.index(axis)] = sign
    try:
        numbers = [float(v) for v in parts[2:]]
    except ValueError:
        raise InputError(f"environment: cannot read numbers in {text!r}") from None
    offset = sign * numbers[0]
    return CompliantSurface(normal, offset, *numbers[1:])


def load_trajectory(path: str | Path, joint_names: list[str]) -> SampledTrajectory:
    """A joint reference from a History (.npz) or a CSV file (header required)."""
    path = Path(path)
    if not path.is_file():
        raise TrajectoryError(f"trajectory file not found: {path}")
    if path.suffix == ".npz":
        history = History.load(path)
        q = history.reference.get("q_ref")
        if q is None or q.shape[1] != len(joint_names):
            raise TrajectoryError(f"{path}: its reference does not have {len(joint_names)} joints")
        return SampledTrajectory(history.time, q)
    with path.open(newline="") as stream:
        rows = list(csv.reader(stream))
    if not rows:
        raise TrajectoryError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    expected = ["time", *joint_names]
    if header != expected:
        raise TrajectoryError(
            f"{path}, line 1: header must be {','.join(expected)}, got {','.join(header)}"
        )
    data = []
    for number, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != len(expected):
            raise TrajectoryError(
                f"{path}, line {number}: expected {len(expected)} values, got {len(row)}"
            )
        try:
            values = [float(v) for v in row]
        except ValueError:
            raise TrajectoryError(f"{path}, line {number}: not a number in {row}") from None
        if not all(np.isfinite(values)):
            raise TrajectoryError(f"{path}, line {number}: non-finite value in {row}")
        data.append(values)
    if len(data) < 6:
        raise TrajectoryError(f"{path}: needs at least 6 samples, got {len(data)}")
    array = np.array(data)
    steps = np.diff(array[:, 0])
    if np.any(steps <= 0):
        bad = int(np.argmax(steps <= 0)) + 3
        raise TrajectoryError(f"{path}, line {bad}: time must increase")
    return SampledTrajectory(array[:, 0], array[:, 1:])


@dataclass(frozen=True)
class GainCheck:
    """Eq. 17 and the monotonic-convergence prediction for one setup and law."""

    eq17: ContractionProfile
    monotonic: MonotonicityReport | None  # None without PD gains to linearise with

    @property
    def holds(self) -> bool:
        return self.eq17.holds and (self.monotonic is None or self.monotonic.holds)

    def summary(self, setup: Setup) -> dict[str, Any]:
        """JSON-serialisable report."""
        p = self.eq17
        worst = p.worst
        out: dict[str, Any] = {
            "eq17": {
                "max_p": p.max,
                "holds": p.holds,
                "at_time": float(p.time[worst]),
                "at_q": p.q[worst].tolist(),
                "in_contact": bool(p.contact[worst]),
                "form": "task-space ‖I_m − (M_m + M_E) J R⁻¹ L‖" if p.redundant
                else "‖I_n − L (M_m + M_E) J R⁻¹‖",
                "n_by_n_max": float(p.norm.max()),
            },
            "holds": self.holds,
        }  # fmt: skip
        if p.redundant:
            out["eq17"]["note"] = (
                f"redundant arm (task {setup.task.dim} < {setup.robot.nv} joints): the n×n "
                "matrix of eq. 17 cannot have norm < 1; the task-space contraction governs w, "
                "and guarantees nothing for the null space, which the PD loop must hold"
            )
        mono = self.monotonic
        if mono is None:
            out["monotonic"] = None
        else:
            out["monotonic"] = {
                "worst_factor": mono.worst_factor,
                "holds": mono.holds,
                "at_time": mono.worst_time,
                "at_frequency_hz": mono.worst_frequency_hz,
                "growth_band_hz": mono.bad_band_hz(),
                "slowest_learned_factor": _slowest_learned(mono),
            }
        return out


def _slowest_learned(report: MonotonicityReport) -> float:
    """Largest factor below 0.999 (frequencies the law actually learns)."""
    learned = report.factor[report.factor < 0.999]
    return float(learned.max()) if learned.size else float("nan")


def check_gains(
    setup: Setup,
    law: LearningLaw,
    *,
    monotonic: bool = True,
    record: TrialRecord | None = None,
    order: float | str = 2,
) -> GainCheck:
    """Eq. 17 and, with ``monotonic``, the monotonic-convergence check, along the reference
    or along a recorded trial's states; ``order`` is eq. 17's induced norm."""
    profile = eq17_profile(setup, law, record, order=order)
    report = monotonic_convergence(setup, law, record) if monotonic else None
    return GainCheck(profile, report)


def write_profile(path: str | Path, profile: ContractionProfile) -> Path:
    """p(t) as CSV: time, p (eq. 17, n×n), p_w (task-space), contact."""
    path = Path(path)
    table = np.column_stack([profile.time, profile.norm, profile.task_norm, profile.contact])
    np.savetxt(path, table, delimiter=",", header="time,p,p_task,contact", comments="",
               fmt=["%.6f", "%.9g", "%.9g", "%d"])  # fmt: skip
    return path


def design_gains(setup: Setup, *, gamma: float = 0.5) -> dict[str, Any]:
    """Proposals (design a, b, c) with their eq. 17 norms and predicted monotonic factors."""
    n, m = setup.robot.nv, setup.task.dim
    proposals: dict[str, Any] = {}
    diagonal = m == n
    constant, p_constant = design_constant_gain(setup, diagonal=diagonal)
    law = LearningLaw(constant)
    mono = monotonic_convergence(setup, law)
    proposals["constant_L"] = {
        "L": format_matrix(constant), "max_p": p_constant,
        "monotonic_factor": mono.worst_factor, "monotonic": mono.holds,
        "growth_band_hz": mono.bad_band_hz(),
    }  # fmt: skip
    model_law = LearningLaw(model_based_gain(setup, gamma))
    proposals["model_based_L"] = {
        "gamma": gamma, "formula": "L(q) = γ R(q) J⁺(q) (M_m + M_E)⁻¹",
        "max_p": eq17_profile(setup, model_law).max,
        "robustness": robustness(setup, model_law),
        "monotonic_factor": monotonic_convergence(setup, model_law).worst_factor,
    }  # fmt: skip
    remedies: dict[str, Any] = {}
    if not mono.holds:
        matched = matched_pd_gains(setup)
        matched_setup = with_gains(setup, matched)
        matched_constant, matched_p = design_constant_gain(matched_setup, diagonal=False)
        matched_mono = monotonic_convergence(matched_setup, LearningLaw(matched_constant))
        remedies["matched_pd"] = {
            "Kp": format_matrix(matched.stiffness), "Kv": format_matrix(matched.damping),
            "L": format_matrix(matched_constant), "max_p": matched_p,
            "monotonic_factor": matched_mono.worst_factor, "monotonic": matched_mono.holds,
            "note": "PD loop with the target's dynamics; gravity sag in trial 0 is g·M_m/K_m",
        }  # fmt: skip
        band = mono.bad_band_hz()
        if band is not None and band[0] > 1.0 / setup.settings.duration:
            cutoff = 0.5 * band[0]
            filtered = LearningLaw(constant, QFilter(cutoff, order=8))
            filtered_mono = monotonic_convergence(setup, filtered)
            remedies["q_filter"] = {
                "cutoff_hz": cutoff, "order": 8,
                "monotonic_factor": filtered_mono.worst_factor, "monotonic": filtered_mono.holds,
                "note": "content of w above the cutoff is no longer learned",
            }  # fmt: skip
        for scale in (0.5, 0.2, 0.05):
            smaller = monotonic_convergence(setup, LearningLaw(scale * constant))
            remedies[f"L_times_{scale:g}"] = {
                "L": format_matrix(scale * constant),
                "monotonic_factor": smaller.worst_factor, "monotonic": smaller.holds,
                "slowest_learned_factor": _slowest_learned(smaller),
            }  # fmt: skip
    return {"proposals": proposals, "remedies": remedies, "monotonic": mono.holds}

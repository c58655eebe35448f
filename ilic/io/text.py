"""The text formats of the command line: matrices, environments and trajectory files.

Matrix text: ``50,40,40`` is a diagonal, ``1,2;3,4`` a full matrix (rows separated by
``;``), a single number ``s`` is s·I. Environment text: ``none`` or
``plane:AXIS:OFFSET:STIFFNESS[:DAMPING[:MASS]]`` — a compliant plane whose normal is the
task axis AXIS (``-AXIS`` for the opposite direction), e.g. ``plane:joint1:-0.02:3000``.
Trajectory files: an ilic History (``.npz``: its reference q_d) or CSV with a header
``time,<joint names...>`` [s, rad or m].
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ilic._validation import MAX_MAGNITUDE
from ilic.environments.base import Environment
from ilic.environments.compliant_surface import CompliantSurface
from ilic.environments.free_space import FreeSpace
from ilic.errors import InputError, TrajectoryError
from ilic.io.files import read_csv_rows
from ilic.io.history import History
from ilic.reference import SampledTrajectory
from ilic.tasks.base import TaskSpace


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
    huge = next((v for row in values for v in row if abs(v) > MAX_MAGNITUDE), None)
    if huge is not None:
        raise InputError(f"{name}: {huge:g} is beyond ±{MAX_MAGNITUDE:g}, where the trial's "
                         "arithmetic overflows")  # fmt: skip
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
    axis = axis[1:] if axis[:1] in ("+", "-") else axis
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


def is_history(path: str | Path) -> bool:
    """Whether ``path`` names a history: a directory, or a file ending in ``.npz``."""
    path = Path(path)
    return path.is_dir() or path.suffix == ".npz"


def load_trajectory(
    path: str | Path,
    joint_names: list[str],
    limits: tuple[np.ndarray, np.ndarray] | None = None,
) -> SampledTrajectory:
    """A joint reference from a History (a history directory or .npz) or a CSV file (header
    required). With ``limits`` (the joints' lower and upper limits), a CSV value more than a
    joint's range beyond a limit is refused, naming its line: the wrong file or units."""
    path = Path(path)
    if not os.path.lexists(path):
        raise TrajectoryError(f"trajectory file not found: {path}")
    if is_history(path):
        history = History.load(path)
        q = history.reference.get("q_ref")
        if q is None or q.shape[1] != len(joint_names):
            raise TrajectoryError(f"{path}: its reference does not have {len(joint_names)} joints")
        return SampledTrajectory(history.time, q)
    rows = read_csv_rows(path, "trajectory file", TrajectoryError)
    lines = iter(rows)
    first = next(lines, None)
    if first is None:
        raise TrajectoryError(f"{path}: empty file")
    header = [h.strip() for h in first]
    expected = ["time", *joint_names]
    if header != expected:
        raise TrajectoryError(
            f"{path}, line 1: header must be {','.join(expected)}, got {','.join(header)}"
        )
    rows.within_budget(len(expected) + 5, "reading trajectory")  # and a line number per row
    array, count, numbered = np.empty((rows.lines - 1, len(expected))), 0, []
    for number, row in enumerate(lines, start=2):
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
        array[count] = values
        count += 1
        numbered.append(number)
    if count < 6:
        raise TrajectoryError(f"{path}: needs at least 6 samples, got {count}")
    array = array[:count]
    if array[0, 0] != 0.0:  # the trial's samples are t_i = i / f_s from 0
        raise TrajectoryError(f"{path}, line 2: time must start at 0 s (the trial's first "
                              f"sample), got {array[0, 0]:g} s")  # fmt: skip
    steps = np.diff(array[:, 0])
    if np.any(steps <= 0):
        bad = numbered[int(np.argmax(steps <= 0)) + 1]
        raise TrajectoryError(f"{path}, line {bad}: time must increase")
    if limits is not None:
        lower, upper = (np.asarray(a, dtype=float) for a in limits)
        for j, name in enumerate(joint_names):
            span = upper[j] - lower[j]
            if not (np.isfinite(span) and 0 < span < 1e6):
                continue  # no meaningful range (a continuous joint)
            q = array[:, 1 + j]
            outside = (q < lower[j] - span) | (q > upper[j] + span)
            if outside.any():
                i = int(np.argmax(outside))
                raise TrajectoryError(
                    f"{path}, line {numbered[i]}: {name} = {q[i]:.6g} is far outside {name}'s "
                    f"range [{lower[j]:.6g}, {upper[j]:.6g}]"
                )
    return SampledTrajectory(array[:, 0], array[:, 1:])

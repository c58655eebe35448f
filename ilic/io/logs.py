"""Trial logs as a real controller writes them, and the feedforward it reads back (CSV).

A trial log is a CSV file with a header and one row per controller sample:

    time,q_<joint 1>,...,q_<joint n>,F_<axis 1>,...,F_<axis m>,m_<joint 1>,...,m_<joint n>
    [,u_<joint 1>,...,u_<joint n>]

- ``time`` [s]: the controller's uniform grid, t_i = t_0 + i/f_s;
- ``q_*``: the joint positions as measured, after the encoders [rad or m];
- ``F_*``: the force the environment exerts on the robot as the sensor measured it, in the
  task space's coordinates (for a frame task: world-aligned axes at the frame, [N] and
  [N m]; for the joint task: joint forces and torques [N or N m]);
- ``m_*``: the feedforward m_k(t_i) the controller applied in this trial (eq. 7) [N m or N];
- ``u_*`` (optional): the input u the controller commanded, K_v(q̇_d − q̇) + K_p(q_d − q) + m
  [N m or N].

Columns may come in any order; others are ignored. The feedforward file the learner writes
is ``time,m_<joint>...`` on the same grid. A simulated trial's log is
:meth:`TrialLog.from_record`: its q and F after the simulated sensors, never the true state.
"""

from __future__ import annotations

import csv
import hashlib
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ilic import _validation as check
from ilic.errors import InputError, LogError
from ilic.io.files import read_csv_rows, write_atomically
from ilic.sim.record import TrialRecord

#: Fewest samples a log may have (the FFT filter's minimum).
MIN_LOG_SAMPLES = 8


@dataclass(frozen=True)
class TrialLog:
    """One logged trial: time (N,) [s], measured q (N, n), measured F (N, m), the applied
    feedforward m (N, n) and optionally the commanded u (N, n); ``source`` is the file it was
    read from, for messages (not part of its content)."""

    time: np.ndarray
    q: np.ndarray
    force: np.ndarray
    m: np.ndarray
    u: np.ndarray | None = None
    source: str | None = None

    def __post_init__(self) -> None:
        arrays = {"time": self.time, "q": self.q, "force": self.force, "m": self.m}
        if self.u is not None:
            arrays["u"] = self.u
        for name, value in arrays.items():
            if value is None or isinstance(value, str | bytes | dict) or np.iscomplexobj(value):
                raise LogError(f"log {name} must be an array of real numbers, got "
                               f"{type(value).__name__} {_short(value)}")  # fmt: skip
            try:
                object.__setattr__(self, name, np.asarray(value, dtype=float))
            except (TypeError, ValueError, OverflowError):
                raise LogError(f"log {name} must be an array of real numbers, got "
                               f"{type(value).__name__} {_short(value)}") from None  # fmt: skip
        if self.source is not None and not isinstance(self.source, str):
            raise LogError(f"log source must be a file name (str) or None, got "
                           f"{type(self.source).__name__} {_short(self.source)}")  # fmt: skip
        count = self.time.shape[0] if self.time.ndim == 1 else -1
        if count < 0:
            raise LogError(f"log time must have shape (N,), got {self.time.shape}")
        for name in ("q", "force", "m", "u"):
            value = getattr(self, name)
            if value is not None and (value.ndim != 2 or value.shape[0] != count):
                raise LogError(f"log {name} must have shape ({count}, ...), got {value.shape}")
        if self.m.shape != self.q.shape:
            raise LogError(f"log m must have the shape of q {self.q.shape}, got {self.m.shape}")
        if self.u is not None and self.u.shape != self.q.shape:
            raise LogError(f"log u must have the shape of q {self.q.shape}, got {self.u.shape}")
        for name in ("time", "q", "force", "m", "u"):
            value = getattr(self, name)
            if value is not None and not np.all(np.isfinite(value)):
                i = int(np.argwhere(~np.isfinite(value))[0][0])
                raise LogError(f"{self.source or 'the log'}: {name} is not finite at sample {i}")

    @property
    def samples(self) -> int:
        """N, the log's samples."""
        return int(self.time.shape[0])

    @classmethod
    def from_record(cls, record: TrialRecord) -> TrialLog:
        """The log a simulated trial leaves, as the rig would write it: the positions after
        the encoders, the force after the sensor, the feedforward applied and the commanded
        u. It reads none of the record's true state."""
        return cls(record.time, record.q_measured, record.force_measured, record.m, record.u)

    def digest(self) -> str:
        """SHA-256 of the log's content (time, q, F, m and u as float64, with their shapes):
        the same trial gives the same digest however its CSV file was formatted."""
        hasher = hashlib.sha256()
        for name in ("time", "q", "force", "m", "u"):
            value = getattr(self, name)
            hasher.update(name.encode())
            if value is not None:
                array = np.ascontiguousarray(value, dtype="<f8")
                hasher.update(str(array.shape).encode())
                hasher.update(array.tobytes())
        return hasher.hexdigest()

    def on_grid(self, time: np.ndarray, *, resample: bool = False) -> TrialLog:
        """The log on the learner's grid ``time``: checked to be that grid (same number of
        uniformly spaced samples), or linearly interpolated onto it with ``resample``."""
        time = np.asarray(time, dtype=float)
        dt = float(time[1] - time[0])
        rate = 1.0 / dt
        if resample:
            if self.time[0] > time[0] + 0.5 * dt or self.time[-1] < time[-1] - 0.5 * dt:
                raise LogError(
                    f"log covers [{self.time[0]:.4g}, {self.time[-1]:.4g}] s, the "
                    f"learner's grid [{time[0]:.4g}, {time[-1]:.4g}] s"
                )

            def onto(values: np.ndarray | None) -> np.ndarray | None:
                if values is None:
                    return None
                return np.column_stack([np.interp(time, self.time, c) for c in values.T])

            return TrialLog(time.copy(), onto(self.q), onto(self.force), onto(self.m),
                            onto(self.u), self.source)  # fmt: skip
        if abs(self.time[0] - time[0]) > 0.5 * dt:
            raise LogError(
                f"log time starts at {self.time[0]:.6g} s, the learner's grid at "
                f"{time[0]:.6g} s: a log starts with the trial"
            )
        if self.samples != len(time):
            raise LogError(
                f"log has {self.samples} samples, the learner's grid {len(time)} "
                f"(at {rate:g} Hz); pass resample=True (--resample) to interpolate"
            )
        steps = np.diff(self.time)
        uneven = np.flatnonzero(np.abs(steps - dt) > 1e-3 * dt)
        if uneven.size:
            i = int(uneven[0])
            raise LogError(
                f"log time is unevenly spaced: step {steps[i]:.6g} s after "
                f"t = {self.time[i]:.6g} s (line {i + 2}), expected {dt:.6g} s"
            )
        return self


def _as_path(path: object, name: str) -> Path:
    """``path`` as a Path, refusing what is not a str or an os.PathLike (or is empty)."""
    if not isinstance(path, str | os.PathLike) or not os.fspath(path):
        raise InputError(f"{name} must be a file's path, got {type(path).__name__} "
                         f"{_short(path)}")  # fmt: skip
    return Path(path)


def _numeric(value: object, name: str, ndim: int) -> np.ndarray:
    """``value`` as a float array of ``ndim`` dimensions (NaN is refused later, by its line)."""
    if value is None or isinstance(value, str | bytes | dict) or np.iscomplexobj(value):
        raise InputError(f"{name} must be numeric, got {type(value).__name__} {_short(value)}")
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} must be numeric, got {type(value).__name__} "
                         f"{_short(value)}") from None  # fmt: skip
    if array.ndim != ndim:
        raise InputError(f"{name} must be a {ndim}-D array, got shape {array.shape}")
    return array


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_width(row: list[str], header: list[str], path: Path, number: int) -> None:
    """Refuse a row with values beyond the header's columns (whose columns are they?)."""
    if any(cell.strip() for cell in row[len(header) :]):
        raise LogError(f"{path}, line {number}: {len(row)} values, but the header names "
                       f"{len(header)} columns")  # fmt: skip


def _header(first: list[str], path: Path) -> list[str]:
    """A CSV file's header (its first row), refused when a column is named twice (which one
    is meant?)."""
    header = [h.strip() for h in first]
    seen: set[str] = set()
    for column in header:
        if column in seen:
            raise LogError(f"{path}: column {column!r} appears twice in the header; each "
                           "column must appear once")  # fmt: skip
        seen.add(column)
    return header


def log_columns(
    joint_names: list[str], axis_names: tuple[str, ...], *, commanded: bool = False
) -> list[str]:
    """The header of a trial log (with the optional u columns if ``commanded``)."""
    joint_names = check.names(joint_names, "joint_names")
    axis_names = tuple(check.names(axis_names, "axis_names"))
    columns = ["time", *(f"q_{j}" for j in joint_names), *(f"F_{a}" for a in axis_names),
               *(f"m_{j}" for j in joint_names)]  # fmt: skip
    return columns + [f"u_{j}" for j in joint_names] if commanded else columns


def _write_csv_atomically(path: Path, header: list[str], table: np.ndarray) -> Path:
    """Header and rows at full float precision, written atomically
    (:func:`ilic.io.files.write_atomically`); a non-finite value is refused (a rig must never
    read NaN)."""
    data = _csv_bytes(path, header, table)
    return write_atomically(path, lambda stream: stream.write(data))


def _csv_bytes(path: Path, header: list[str], table: np.ndarray) -> bytes:
    """The CSV text of header and rows at full float precision; a non-finite value is refused
    (an InputError naming ``path``, the column and the line)."""
    if not np.all(np.isfinite(table)):
        row, column = (int(i) for i in np.argwhere(~np.isfinite(table))[0])
        raise InputError(
            f"refusing to write {path}: {header[column]} is {table[row, column]} at line {row + 2}"
        )
    text = io.StringIO(newline="")
    writer = csv.writer(text)
    writer.writerow(header)
    writer.writerows([[repr(float(v)) for v in row] for row in table])
    return text.getvalue().encode()


def write_log(
    path: str | os.PathLike, log: TrialLog, joints: list[str], axes: tuple[str, ...] | list[str]
) -> Path:
    """Write a trial log (full float precision, atomically); the u columns when it has u.
    ``joints`` names q's columns and ``axes`` F's: one name each."""
    check.instance(log, TrialLog, "log", "an ilic TrialLog")
    joints, axes = check.column_names(joints, "joints"), check.column_names(axes, "axes")
    for name, names, columns in (("joints", joints, log.q.shape[1]),
                                 ("axes", axes, log.force.shape[1])):  # fmt: skip
        if len(names) != columns:
            what = "q" if name == "joints" else "F"
            raise InputError(f"{name} has {len(names)} names, the log's {what} {columns} "
                             f"columns: give one name per column")  # fmt: skip
        if len(set(names)) != len(names):
            raise InputError(f"{name} names a column twice: {names}")
    parts = [log.time[:, None], log.q, log.force, log.m]
    if log.u is not None:
        parts.append(log.u)
    header = log_columns(joints, tuple(axes), commanded=log.u is not None)
    return _write_csv_atomically(_as_path(path, "path"), header, np.hstack(parts))


def read_log(path: str | os.PathLike, joints: list[str], axes: tuple[str, ...]) -> TrialLog:
    """Read and check a trial log; errors name the file, the line and the problem."""
    path = _as_path(path, "path")
    joints = check.names(joints, "joints", distinct=True)
    axes = tuple(check.names(axes, "axes", distinct=True))
    rows = read_csv_rows(path, "log file", LogError)
    lines = iter(rows)
    first = next(lines, None)
    if first is None:
        raise LogError(f"{path}: empty file")
    header = _header(first, path)
    expected = log_columns(joints, axes)
    missing = [c for c in expected if c not in header]
    if missing:
        raise LogError(
            f"{path}: missing columns {', '.join(missing)}; a log needs {','.join(expected)} "
            "(F_* the force on the robot in the task's coordinates, m_* the feedforward "
            "applied), optionally u_* (the commanded input)"
        )
    commanded = [f"u_{j}" for j in joints]
    present = [c for c in commanded if c in header]
    if present and len(present) != len(commanded):
        absent = [c for c in commanded if c not in header]
        raise LogError(f"{path}: has {', '.join(present)} but not {', '.join(absent)}")
    columns = expected + (commanded if present else [])
    index = [header.index(c) for c in columns]
    rows.within_budget(len(columns), "reading log")
    data = np.empty((rows.lines - 1, len(columns)))
    count = 0
    for number, row in enumerate(lines, start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        _check_width(row, header, path, number)
        try:
            values = [float(row[i]) for i in index]
        except (ValueError, IndexError):
            raise LogError(f"{path}, line {number}: missing or non-numeric value") from None
        if not np.all(np.isfinite(values)):
            raise LogError(f"{path}, line {number}: NaN or infinite value")
        data[count] = values
        count += 1
    data = data[:count]
    if count < MIN_LOG_SAMPLES:
        raise LogError(f"{path}: needs at least {MIN_LOG_SAMPLES} samples, got {count}")
    time = data[:, 0]
    steps = np.diff(time)
    if np.any(steps <= 0):
        line = int(np.argmax(steps <= 0)) + 3
        raise LogError(f"{path}, line {line}: time does not increase")
    n, m = len(joints), len(axes)
    q, force = data[:, 1 : 1 + n], data[:, 1 + n : 1 + n + m]
    feedforward = data[:, 1 + n + m : 1 + 2 * n + m]
    u = data[:, 1 + 2 * n + m :] if present else None
    return TrialLog(time, q, force, feedforward, u, str(path))


def write_feedforward(path: str | os.PathLike, time: np.ndarray, m: np.ndarray, joints) -> Path:
    """m_{k+1} on the controller's grid: header ``time,m_<joint>...`` [s, N m or N],
    written atomically; a non-finite value is refused."""
    data = feedforward_csv(path, time, m, joints)
    return write_atomically(path, lambda stream: stream.write(data))


def feedforward_csv(path: str | os.PathLike, time: np.ndarray, m: np.ndarray, joints) -> bytes:
    """The bytes :func:`write_feedforward` writes to ``path`` (named in its errors)."""
    joints = check.column_names(joints, "joints")
    time, m = _numeric(time, "time", 1), _numeric(m, "m", 2)
    if m.shape != (time.size, len(joints)):
        raise InputError(f"m must have shape ({time.size}, {len(joints)}) (time's samples x "
                         f"joints' names), got {m.shape}")  # fmt: skip
    header = ["time", *(f"m_{j}" for j in joints)]
    return _csv_bytes(_as_path(path, "path"), header, np.column_stack([time, m]))


def read_feedforward(path: str | os.PathLike, joints: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(time (N,), m (N, n)) from a file :func:`write_feedforward` wrote (what the rig's
    controller loads for its next trial); other columns, such as an export's q_d, are
    ignored; errors name the file and the line."""
    path = _as_path(path, "path")
    joints = check.names(joints, "joints")
    rows = read_csv_rows(path, "feedforward file", LogError)
    lines = iter(rows)
    first = next(lines, None)
    if first is None:
        raise LogError(f"{path}: empty file")
    header = _header(first, path)
    expected = ["time", *(f"m_{j}" for j in joints)]
    missing = [c for c in expected if c not in header]
    if missing:
        raise LogError(
            f"{path}: missing columns {', '.join(missing)}; a feedforward needs "
            f"{','.join(expected)}"
        )
    index = [header.index(c) for c in expected]
    rows.within_budget(4 * len(expected), "reading feedforward")  # rows of Python floats
    values, numbered = [], []
    for number, row in enumerate(lines, start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        _check_width(row, header, path, number)
        try:
            numbers = [float(row[i]) for i in index]
        except (ValueError, IndexError):
            raise LogError(f"{path}, line {number}: missing or non-numeric value") from None
        if not np.all(np.isfinite(numbers)):
            raise LogError(f"{path}, line {number}: NaN or infinite value")
        values.append(numbers)
        numbered.append(number)
    if len(values) < 2:
        raise LogError(f"{path}: needs at least 2 samples, got {len(values)}")
    data = np.array(values)
    steps = np.diff(data[:, 0])
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise LogError(f"{path}, line {numbered[k]}: time must increase, got t = {data[k, 0]:g} s "
                       f"after {data[k - 1, 0]:g} s")  # fmt: skip
    return data[:, 0], data[:, 1:]

"""A learned feedforward for the rig: m_k and the joint reference q_d, q̇_d on the
controller's grid, optionally resampled to the rig's rate, as CSV and npz (docs/rigs.md).

Resampling (to ``rate`` [Hz], over the same duration): m is interpolated linearly between
the midpoints of the controller's samples, (t_i + dt/2, m_i) — the mean timing of the hold
the simulated controller applied (m(t) = m_i for t_i ≤ t < t_{i+1}) without its steps, so
that the exported torque changes by at most |m_{i+1} − m_i| f_s per second, the rate the
learner's limits bounded; q_d and q̇_d are the reference's cubic spline with its exact
derivative. The CSV is ``time,m_<joint>...,qd_<joint>...,vd_<joint>...`` [s, N m | N,
rad | m, rad/s | m/s]; ``ilic simulate --feedforward`` reads its m columns back.

Rig conventions: :meth:`ExportedFeedforward.ramped_in` prepends a ramp of m from zero to m(0)
at negative times (the rig holds q_d(0) while it runs), whose rate stays within a torque-rate
limit; :meth:`ExportedFeedforward.without_gravity` exports m − g(q_d), for a controller that
adds the model's gravity torque g(q) itself (the Franka's torque interface does);
:meth:`ExportedFeedforward.rate_crossing` finds where the exported m changes faster than a
limit.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ilic import _validation as check
from ilic.errors import InputError
from ilic.io.files import write_atomically
from ilic.io.npz import save_npz_atomically
from ilic.robot import RobotModel
from ilic.sim.setup import MAX_SAMPLING_RATE


@dataclass(frozen=True)
class ExportedFeedforward:
    """m (N, n) and q_d, q̇_d (N, n) at times (N,) for joints (n names)."""

    time: np.ndarray
    m: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    joints: tuple[str, ...]

    def resampled(self, rate: float) -> ExportedFeedforward:
        """On a uniform grid at ``rate`` [Hz] over [t_0, t_N−1] (module docstring)."""
        from scipy.interpolate import CubicSpline

        rate = check.positive(rate, "rate", "Hz")
        if rate > MAX_SAMPLING_RATE:
            raise InputError(f"rate must be <= {MAX_SAMPLING_RATE:g} Hz (a robot controller's "
                             f"rate), got {rate:g}")  # fmt: skip
        start, end = float(self.time[0]), float(self.time[-1])
        count = int(np.floor((end - start) * rate + 1e-9)) + 1
        if count < 2:
            raise InputError(f"rate {rate:g} Hz gives fewer than 2 samples over the trial")
        joints = len(self.joints)
        check.within_budget(count * 8 * (2 + 6 * joints),
                            f"a feedforward of {count} samples x {joints} joints")  # fmt: skip
        time = start + np.arange(count) / rate
        midpoints = self.time + 0.5 * np.diff(self.time, append=2 * self.time[-1] - self.time[-2])
        m = np.column_stack([np.interp(time, midpoints, self.m[:, j]) for j in range(joints)])
        spline = CubicSpline(self.time, self.q_d, axis=0)
        return ExportedFeedforward(time, m, spline(time), spline(time, 1), self.joints)

    def ramped_in(self, torque_rate: np.ndarray, share: float = 0.5) -> ExportedFeedforward:
        """m ramped from zero to m(t_0) before t_0 (module docstring): a smooth ramp
        (m(0) s(τ), s the quintic of eq. 61) at the export's sample spacing and negative times,
        long enough that its peak rate is at most ``share`` of ``torque_rate`` (n,) [per s];
        q_d held at q_d(t_0), q̇_d zero."""
        rates = np.asarray(torque_rate, dtype=float)
        dt = float(self.time[1] - self.time[0])
        start = np.abs(self.m[0])
        needed = np.where(np.isfinite(rates) & (start > 0), 1.875 * start / (share * rates), 0.0)
        duration = max(float(needed.max(initial=0.0)), dt)
        count = int(np.ceil(duration / dt))
        tau = np.arange(count) / count  # 0 <= τ < 1: the ramp ends where the trial starts
        blend = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        time = self.time[0] - dt * np.arange(count, 0, -1)
        n = len(self.joints)
        return ExportedFeedforward(
            np.concatenate([time, self.time]),
            np.vstack([blend[:, None] * self.m[0], self.m]),
            np.vstack([np.broadcast_to(self.q_d[0], (count, n)), self.q_d]),
            np.vstack([np.zeros((count, n)), self.v_d]),
            self.joints,
        )

    def without_gravity(self, robot: RobotModel) -> ExportedFeedforward:
        """m − g(q_d) (module docstring): for a rig whose controller adds g(q) itself."""
        gravity = np.array([robot.gravity(q) for q in self.q_d])
        return ExportedFeedforward(self.time, self.m - gravity, self.q_d, self.v_d, self.joints)

    def rate_crossing(self, torque_rate: np.ndarray) -> tuple[str, float, float, float] | None:
        """The first sample where |Δm|/Δt exceeds ``torque_rate`` (n,) [per s]: (joint, time
        [s], rate, limit), or None."""
        rate = np.abs(np.diff(self.m, axis=0)) / np.diff(self.time)[:, None]
        over = rate > np.asarray(torque_rate, dtype=float) * (1 + 1e-9)
        if not over.any():
            return None
        i, j = (int(v) for v in np.argwhere(over)[0])
        return self.joints[j], float(self.time[i + 1]), float(rate[i, j]), float(
            np.broadcast_to(torque_rate, (len(self.joints),))[j])  # fmt: skip

    def columns(self) -> list[str]:
        return [
            "time",
            *(f"m_{j}" for j in self.joints),
            *(f"qd_{j}" for j in self.joints),
            *(f"vd_{j}" for j in self.joints),
        ]

    def write(self, stem: str | os.PathLike) -> tuple[Path, Path]:
        """Write ``stem.csv`` and ``stem.npz`` (arrays time, m, q_d, v_d, joints), each
        atomically; a non-finite value is refused (a rig must never read NaN)."""
        csv_path, npz_path = export_files(stem)
        check_replaceable(csv_path, npz_path)
        table = np.column_stack([self.time, self.m, self.q_d, self.v_d])
        if not np.all(np.isfinite(table)):
            row, column = (int(i) for i in np.argwhere(~np.isfinite(table))[0])
            raise InputError(f"refusing to write {csv_path}: {self.columns()[column]} is "
                             f"{table[row, column]} at line {row + 2}")  # fmt: skip
        text = io.StringIO(newline="")
        writer = csv.writer(text)
        writer.writerow(self.columns())
        writer.writerows([[repr(float(v)) for v in row] for row in table])
        data = text.getvalue().encode()
        write_atomically(csv_path, lambda stream: stream.write(data))
        save_npz_atomically(npz_path, {
            "time": self.time, "m": self.m, "q_d": self.q_d, "v_d": self.v_d,
            "joints": np.array(self.joints),
        })  # fmt: skip
        return csv_path, npz_path


#: The arrays of an exported feedforward's ``.npz``.
EXPORT_ARRAYS = ("time", "m", "q_d", "v_d", "joints")


def check_replaceable(csv_path: Path, npz_path: Path) -> None:
    """Refuse to replace, under the names a stem gives, a file that is not an earlier
    export: a ``.csv`` whose header is not ``time,m_...``, an ``.npz`` that does not hold
    exactly :data:`EXPORT_ARRAYS` (a learner state, a history, a trajectory named as the
    stem). A missing file, or an export, may be replaced. OutputError names the file."""
    import zipfile

    from ilic.errors import OutputError

    def refuse(path: Path, what: str) -> OutputError:
        return OutputError(f"refusing to replace {path}: it is {what}, not an exported "
                           "feedforward; give --out another stem")  # fmt: skip

    if csv_path.is_file():
        try:
            with open(csv_path, "rb") as handle:
                first = handle.read(4096).split(b"\n", 1)[0].decode("utf-8", "replace")
        except OSError:
            first = ""
        if not first.strip().startswith("time,m_"):
            raise refuse(csv_path, f"a file with the header {first.strip()[:40]!r}")
    if npz_path.is_file():
        try:
            with zipfile.ZipFile(npz_path) as archive:
                names = sorted(archive.namelist())
        except (OSError, zipfile.BadZipFile):
            names = None
        if names != sorted(f"{a}.npy" for a in EXPORT_ARRAYS):
            raise refuse(npz_path, "an archive of other arrays" if names is not None
                         else "not an .npz archive")  # fmt: skip


def export_files(stem: str | os.PathLike) -> tuple[Path, Path]:
    """The two files :meth:`ExportedFeedforward.write` writes for ``stem`` (a ``.csv`` or
    ``.npz`` suffix is dropped first): ``stem.csv`` and ``stem.npz``."""
    stem = Path(stem)
    if stem.suffix in (".csv", ".npz"):
        stem = stem.with_suffix("")
    return stem.with_suffix(".csv"), stem.with_suffix(".npz")

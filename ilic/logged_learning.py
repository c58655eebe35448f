"""Learning from logged trials — the paper's real workflow, with learning off-line
between trials (Remark 3, Section 5.2).

A trial log is a CSV file with a header and one row per controller sample:

    time,q_<joint 1>,...,q_<joint n>,F_<axis 1>,...,F_<axis m>

``time`` [s] on the controller's uniform grid; ``q_*`` the measured joint positions
[rad or m]; ``F_*`` the measured force that the environment exerts on the robot, in the
task space's coordinates (for a frame task: world-aligned axes at the frame, [N] and
[N m]; for the joint task: joint torques [N m or N]). Velocities and accelerations are
estimated off-line by the FFT filter (:func:`ilic.sensing.fft_derivatives`); the
learner state (:class:`Learner`, an .npz file) keeps the target impedance, task space,
learning law, reference, current feedforward and every trial's error norms. A failed
step never overwrites the state.
"""

from __future__ import annotations

import csv
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ilic.errors import HistoryError, IlicError, InputError
from ilic.gains import model_based_gain
from ilic.impedance import TargetImpedance
from ilic.learning import LearningLaw, QFilter
from ilic.plant_inversion import ModelInertia, PlantInversionLaw
from ilic.records import load_npz_with_info, save_npz_atomically
from ilic.robot import RobotModel, load_robot
from ilic.sensing import fft_derivatives
from ilic.setup import FeedbackGains, Setup
from ilic.task_space import FramePose, TaskSpace, make_task_space

STATE_FORMAT = "ilic-learner-1"


class LogError(IlicError):
    """A trial log is malformed or does not match the learner."""


@dataclass(frozen=True)
class TrialLog:
    """One logged trial: time (N,), measured q (N, n), measured F (N, m)."""

    time: np.ndarray
    q: np.ndarray
    force: np.ndarray


def log_columns(joint_names: list[str], axis_names: tuple[str, ...]) -> list[str]:
    """The header a trial log must have."""
    return ["time", *(f"q_{j}" for j in joint_names), *(f"F_{a}" for a in axis_names)]


def write_log(path: str | os.PathLike, log: TrialLog, joints: list[str], axes) -> Path:
    """Write a trial log (full float precision)."""
    path = Path(path)
    table = np.column_stack([log.time, log.q, log.force])
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(log_columns(joints, tuple(axes)))
        writer.writerows([[repr(float(v)) for v in row] for row in table])
    return path


def read_log(path: str | os.PathLike, joints: list[str], axes: tuple[str, ...]) -> TrialLog:
    """Read and check a trial log; errors name the file, the line and the problem."""
    path = Path(path)
    if not path.is_file():
        raise LogError(f"log file not found: {path}")
    with path.open(newline="") as stream:
        rows = list(csv.reader(stream))
    if not rows:
        raise LogError(f"{path}: empty file")
    header = [h.strip() for h in rows[0]]
    expected = log_columns(joints, axes)
    missing = [c for c in expected if c not in header]
    if missing:
        raise LogError(
            f"{path}: missing columns {', '.join(missing)}; a log needs {','.join(expected)} "
            "(F_* is the force on the robot in the task's coordinates)"
        )
    index = [header.index(c) for c in expected]
    data = np.empty((len(rows) - 1, len(expected)))
    count = 0
    for number, row in enumerate(rows[1:], start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        try:
            values = [float(row[i]) for i in index]
        except (ValueError, IndexError):
            raise LogError(f"{path}, line {number}: missing or non-numeric value") from None
        if not np.all(np.isfinite(values)):
            raise LogError(f"{path}, line {number}: NaN or infinite value")
        data[count] = values
        count += 1
    data = data[:count]
    if count < 8:
        raise LogError(f"{path}: needs at least 8 samples, got {count}")
    time = data[:, 0]
    steps = np.diff(time)
    if np.any(steps <= 0):
        line = int(np.argmax(steps <= 0)) + 3
        raise LogError(f"{path}, line {line}: time does not increase")
    n = len(joints)
    return TrialLog(time, data[:, 1 : 1 + n], data[:, 1 + n :])


class Learner:
    """The off-line learner between logged trials: eq. 13 from the log, eq. 16 update."""

    def __init__(
        self,
        robot: RobotModel,
        task: TaskSpace,
        impedance: TargetImpedance,
        law_spec: dict[str, Any],
        time: np.ndarray,
        reference: dict[str, np.ndarray],
        derivative_cutoff_hz: float,
        feedforward: np.ndarray | None = None,
        norms: dict[str, list] | None = None,
    ) -> None:
        self.robot, self.task, self.impedance = robot, task, impedance
        self.law_spec = law_spec
        self.time = np.asarray(time, dtype=float)
        self.reference = reference
        self.derivative_cutoff_hz = float(derivative_cutoff_hz)
        n = robot.nv
        self.feedforward = np.zeros((len(self.time), n)) if feedforward is None else feedforward
        self.norms = norms or {"sup_w": [], "rms_w": [], "sup_reference_error": []}
        self.law = self._law()

    # -- construction ---------------------------------------------------------------
    @classmethod
    def from_setup(
        cls, setup: Setup, law_spec: dict[str, Any], derivative_cutoff_hz: float
    ) -> Learner:
        """A new learner for a setup; ``law_spec`` is ``{"kind": "constant", "L": [[...]]}``,
        ``{"kind": "model_based", "gamma": γ}`` or ``{"kind": "plant_inversion", "rate": γ,
        "Kp": [[...]], "Kv": [[...]], "contact_threshold": F_c}`` (the rig's PD gains; the
        log's samples with |F| > F_c count as contact), optionally with ``"q_cutoff_hz"``."""
        ref = setup.task_samples
        reference = {
            "x_ref": ref.position,
            "xd_ref": ref.velocity,
            "xdd_ref": ref.acceleration,
            "q_ref": setup.joint_samples.position,
        }
        learner = cls(
            setup.robot,
            setup.task,
            setup.impedance,
            law_spec,
            setup.settings.time,
            reference,
            derivative_cutoff_hz,
        )
        learner._setup = setup
        return learner

    def _law(self) -> LearningLaw | PlantInversionLaw:
        spec = self.law_spec
        q_filter = None
        if spec.get("q_cutoff_hz"):
            cutoff = spec["q_cutoff_hz"]
            q_filter = QFilter(
                tuple(cutoff) if isinstance(cutoff, list) else cutoff,
                order=int(spec.get("q_order", 4)),
            )
        if spec["kind"] == "constant":
            return LearningLaw(np.asarray(spec["L"], dtype=float), q_filter)
        if spec["kind"] == "model_based":
            setup = getattr(self, "_setup", None) or self._minimal_setup()
            return LearningLaw(model_based_gain(setup, float(spec["gamma"])), q_filter)
        if spec["kind"] == "plant_inversion":
            gains = FeedbackGains(np.asarray(spec["Kp"]), np.asarray(spec["Kv"]))
            return PlantInversionLaw(
                self.impedance, gains, self.task, ModelInertia(self.robot.model),
                float(spec["rate"]), "estimate", q_filter,
            )  # fmt: skip
        raise InputError(f"unknown learning-law kind {spec['kind']!r}")

    def _minimal_setup(self) -> Setup:
        from ilic.reference import SampledTrajectory
        from ilic.setup import FeedbackGains, TrialSettings

        n = self.robot.nv
        return Setup(
            self.robot,
            self.task,
            self.impedance,
            FeedbackGains(np.eye(n), np.eye(n)),
            SampledTrajectory(self.time, self.reference["q_ref"]),
            TrialSettings(self.sampling_rate, len(self.time)),
        )

    @property
    def sampling_rate(self) -> float:
        return 1.0 / float(self.time[1] - self.time[0])

    @property
    def trials(self) -> int:
        return len(self.norms["sup_w"])

    # -- one step ---------------------------------------------------------------------
    def impedance_error(
        self, log: TrialLog, *, resample: bool = False
    ) -> tuple[np.ndarray, np.ndarray, TrialLog]:
        """(w_k of eq. 13, X_k = h(q) as logged, the log on the learner's grid)."""
        log = self._on_grid(log, resample)
        x = np.stack([self.task.position(q) for q in log.q])
        x_f, xd, xdd = fft_derivatives(x, 1.0 / self.sampling_rate, self.derivative_cutoff_hz)
        ref = self.reference
        w = self.impedance.error(
            x_f, xd, xdd, log.force, ref["x_ref"], ref["xd_ref"], ref["xdd_ref"]
        )
        return w, x, log

    def step(self, log: TrialLog, *, resample: bool = False) -> np.ndarray:
        """m_{k+1} = m_k + Q[L(q_k) w_k] from a logged trial; updates the learner in memory."""
        w, x, log = self.impedance_error(log, resample=resample)
        if isinstance(self.law, PlantInversionLaw):
            threshold = float(self.law_spec.get("contact_threshold", 0.0))
            contact = np.linalg.norm(log.force, axis=1) > threshold
            following = self.law.step(
                log.q, x, log.force, contact, w, self.feedforward, self.sampling_rate
            )
        else:
            following = self.law.step(log.q, w, self.feedforward, self.sampling_rate)
        self.norms["sup_w"].append(np.abs(w).max(axis=0).tolist())
        self.norms["rms_w"].append(np.sqrt((w**2).mean(axis=0)).tolist())
        self.norms["sup_reference_error"].append(
            np.abs(self.reference["x_ref"] - x).max(axis=0).tolist()
        )
        self.feedforward = following
        return following

    def _on_grid(self, log: TrialLog, resample: bool) -> TrialLog:
        n, m = self.robot.nv, self.task.dim
        if log.q.shape[1] != n or log.force.shape[1] != m:
            raise LogError(
                f"log has {log.q.shape[1]} joints and {log.force.shape[1]} force "
                f"axes, the learner {n} and {m}"
            )
        dt = 1.0 / self.sampling_rate
        if resample:
            if log.time[0] > self.time[0] + 0.5 * dt or log.time[-1] < self.time[-1] - 0.5 * dt:
                raise LogError(
                    f"log covers [{log.time[0]:.4g}, {log.time[-1]:.4g}] s, the "
                    f"learner's grid [{self.time[0]:.4g}, {self.time[-1]:.4g}] s"
                )
            q = np.column_stack([np.interp(self.time, log.time, c) for c in log.q.T])
            f = np.column_stack([np.interp(self.time, log.time, c) for c in log.force.T])
            return TrialLog(self.time.copy(), q, f)
        if len(log.time) != len(self.time):
            raise LogError(
                f"log has {len(log.time)} samples, the learner's grid {len(self.time)} "
                f"(at {self.sampling_rate:g} Hz); pass resample=True (--resample) to interpolate"
            )
        steps = np.diff(log.time)
        uneven = np.flatnonzero(np.abs(steps - dt) > 1e-3 * dt)
        if uneven.size:
            i = int(uneven[0])
            raise LogError(
                f"log time is unevenly spaced: step {steps[i]:.6g} s after "
                f"t = {log.time[i]:.6g} s (line {i + 2}), expected {dt:.6g} s"
            )
        return log

    # -- persistence ----------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write the state atomically (temp file + rename)."""
        path = Path(path)
        info = {
            "format": STATE_FORMAT,
            "robot": self.robot.name,
            "urdf": str(self.robot.urdf_path) if self.robot.urdf_path else None,
            "locked_joints": self.robot.locked_joints,
            "joint_names": self.robot.joint_names,
            "task": self.task.label,
            "axes": list(self.task.axis_names),
            "impedance": {
                "Mm": self.impedance.inertia.tolist(),
                "Cm": self.impedance.damping.tolist(),
                "Km": self.impedance.stiffness.tolist(),
            },
            "reference_rotation": _rotation_of(self.task),
            "law": self.law_spec,
            "derivative_cutoff_hz": self.derivative_cutoff_hz,
            "norms": self.norms,
        }
        arrays = {
            "time": self.time,
            "feedforward": self.feedforward,
            **self.reference,
            "state.json": np.frombuffer(json.dumps(info).encode(), dtype=np.uint8),
        }
        return save_npz_atomically(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Learner:
        """Read a state written by :meth:`save` (the robot is reloaded from its URDF)."""
        arrays, info = load_npz_with_info(path, "state.json", "learner state", "learner state")
        if info.get("format") != STATE_FORMAT:
            raise HistoryError(f"{path} is not an ilic learner state")
        source = info["urdf"] if info["robot"] not in ("tt3000",) else info["robot"]
        robot = load_robot(source, locked_joints=info["locked_joints"])
        if robot.joint_names != info["joint_names"]:
            raise HistoryError(
                f"{path}: robot joints {robot.joint_names} differ from the "
                f"state's {info['joint_names']}"
            )
        axes = info["axes"]
        task = make_task_space(robot, info["task"] + ("@" + ",".join(axes)))
        if info.get("reference_rotation") is not None:
            task = FramePose(robot, task.frame, axes, np.array(info["reference_rotation"]))
        imp = info["impedance"]
        impedance = TargetImpedance(imp["Mm"], imp["Cm"], imp["Km"])
        reference = {k: arrays[k] for k in ("x_ref", "xd_ref", "xdd_ref", "q_ref")}
        return cls(
            robot,
            task,
            impedance,
            info["law"],
            arrays["time"],
            reference,
            info["derivative_cutoff_hz"],
            arrays["feedforward"],
            info["norms"],
        )

    def check_matches(self, robot_name: str | None = None, task: str | None = None) -> None:
        """Raise if the state belongs to another robot or task."""
        if robot_name is not None and robot_name != self.robot.name:
            raise HistoryError(
                f"learner state is for robot {self.robot.name!r}, not {robot_name!r}"
            )
        if task is not None and task != self.task.label:
            raise HistoryError(f"learner state is for task {self.task.label!r}, not {task!r}")


def _rotation_of(task: TaskSpace) -> list | None:
    rotation = getattr(task, "reference_rotation", None)
    return None if rotation is None else np.asarray(rotation).tolist()


def write_feedforward(path: str | os.PathLike, time: np.ndarray, m: np.ndarray, joints) -> Path:
    """m_{k+1} on the controller's grid: header ``time,m_<joint>...`` [s, N m or N]."""
    path = Path(path)
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(["time", *(f"m_{j}" for j in joints)])
        writer.writerows([[repr(float(v)) for v in row] for row in np.column_stack([time, m])])
    return path

"""Trial logs from ROS 2 bags and MCAP files (read with the pure-Python ``rosbags``; no ROS
install): ``sensor_msgs/JointState`` and ``geometry_msgs/WrenchStamped`` streams turned into
the :class:`~ilic.io.logs.TrialLog` a learner reads from a CSV log.

**Time.** Each message's time is its header stamp (the bag's receive time where the stamp is
zero). The trial's t = 0 is the first joint-state message at or after ``start`` [s after the
first joint-state message; default 0], and the controller's grid is t_i = t_0 + i / f_s for
the N samples of the learner's grid. Both streams must cover [t_0, t_{N−1}] (to half a sample);
q(t_i) and the wrench at t_i are linear interpolations of their streams, so a stream logged
at the controller's rate on its own clock is taken as it is, and one at another rate, or
with jitter, is resampled onto the grid.

**Wrench.** A message is the wrench the environment exerts on the robot: force f [N] and
torque τ [N m] in the axes of its frame (``header.frame_id``, or ``wrench_frame`` when the
message does not name a frame of the robot model), about that frame's origin. At each
sample, with the robot at the logged q, it is mapped into the task's coordinates F (what
eq. 6 and the CSV log hold):

- frame position (x, y, z): F = R_s f, the force in world axes (R_s: the sensor frame's
  orientation); the torque does not act on a translation task;
- frame pose: the force as above, and the torque about the task frame's origin,
  τ_w = R_s τ + (p_s − p_t) × R_s f, as the generalised force of φ = log₃(R₀ᵀR):
  F_φ = Jlog₃⁻ᵀ R_tᵀ τ_w, so that JᵀF is the joint torque the wrench exerts;
- joints (X = q): F = J_s(q)ᵀ [R_s f; R_s τ], the joint torques, J_s the sensor frame's
  Jacobian in world-aligned axes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ilic.errors import BagError, FrameNotFoundError
from ilic.io.logs import TrialLog
from ilic.tasks.base import WORLD_ALIGNED, TaskSpace
from ilic.tasks.frame_pose import FramePose
from ilic.tasks.frame_position import FramePosition
from ilic.tasks.joint_space import JointSpace

JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"


@dataclass(frozen=True)
class Streams:
    """The two streams of a bag: times [s], positions (K, n) in the robot's joint order,
    wrenches (L, 6) = (f, τ) in the sensor frame, and that frame's name."""

    joint_time: np.ndarray
    positions: np.ndarray
    wrench_time: np.ndarray
    wrenches: np.ndarray
    wrench_frame: str


def is_bag(path: str | os.PathLike) -> bool:
    """A ROS 2 bag folder (with metadata.yaml), an .mcap or a .db3 file."""
    path = Path(path)
    return path.is_dir() or path.suffix in (".mcap", ".db3")


def check_bag_files(path: Path) -> None:
    """Refuse a bag before it is opened: missing, not a regular file (a FIFO, a device), a
    folder holding one (its subfolders are not looked into), or files whose size is beyond
    the memory budget (``check_regular_file``: a regular file, within the budget)."""
    from ilic._validation import within_budget
    from ilic.io.files import TEXT_PARSE_FACTOR, check_regular_file

    if not os.path.lexists(path):
        raise BagError(f"bag not found: {path}")
    if not path.is_dir():
        check_regular_file(path, "bag", BagError)
        return
    try:
        entries = sorted(path.iterdir())
    except OSError as e:
        raise BagError(f"cannot read bag {path}: {e.strerror or e}") from None
    sizes = [check_regular_file(entry, "bag's file", BagError, factor=0).st_size
             for entry in entries if not entry.is_dir()]  # fmt: skip
    within_budget(sum(sizes) * TEXT_PARSE_FACTOR, f"reading bag {path} ({sum(sizes)} bytes)")


def read_streams(
    path: str | os.PathLike,
    joint_states: str,
    wrench: str,
    joints: list[str],
) -> Streams:
    """The joint-state and wrench streams of a bag (module docstring)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    check_bag_files(path)
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as e:  # rosbags raises its own errors for whatever it cannot read
        raise BagError(f"{path}: not a readable ROS 2 bag or MCAP file ({e})") from e
    try:
        topics = {c.topic: c.msgtype for c in reader.connections}
        for topic, msgtype in ((joint_states, JOINT_STATE), (wrench, WRENCH_STAMPED)):
            if topic not in topics:
                listed = ", ".join(f"{t} ({m})" for t, m in sorted(topics.items())) or "none"
                raise BagError(f"{path} has no topic {topic}; its topics: {listed}")
            if topics[topic] != msgtype:
                raise BagError(f"{path}: topic {topic} carries {topics[topic]}, expected {msgtype}")
        joint_time, positions, frames, wrench_time, wrenches = [], [], set(), [], []
        index: list[int] = []
        previous: list[str] | None = None
        wanted = [c for c in reader.connections if c.topic in (joint_states, wrench)]
        for connection, stamp, raw in reader.messages(connections=wanted):
            message = reader.deserialize(raw, connection.msgtype)
            time = _time(message.header.stamp, stamp)
            if connection.topic == joint_states:
                names = list(message.name)
                if names != previous:  # a joint-state message may list its joints anyhow
                    index, previous = _joint_index(path, joint_states, names, joints), names
                values = np.asarray(message.position, dtype=float)
                if values.shape != (len(names),):
                    raise BagError(f"{path}: a {joint_states} message has {len(names)} names "
                                   f"and {values.size} positions")  # fmt: skip
                positions.append(values[index])
                joint_time.append(time)
            else:
                w = message.wrench
                wrenches.append([w.force.x, w.force.y, w.force.z,
                                 w.torque.x, w.torque.y, w.torque.z])  # fmt: skip
                wrench_time.append(time)
                frames.add(message.header.frame_id)
    finally:
        reader.close()
    for topic, stream in ((joint_states, joint_time), (wrench, wrench_time)):
        if len(stream) < 2:
            raise BagError(f"{path}: topic {topic} has {len(stream)} message(s), need >= 2")
    if len(frames) > 1:
        raise BagError(f"{path}: {wrench} changes frame_id ({', '.join(sorted(frames))})")
    return Streams(np.array(joint_time), np.array(positions), np.array(wrench_time),
                   np.array(wrenches), frames.pop())  # fmt: skip


def _time(header_stamp, bag_stamp: int) -> float:
    """A message's time [s]: its header stamp, or the bag's receive time if that is zero."""
    seconds = header_stamp.sec + 1e-9 * header_stamp.nanosec
    return float(seconds) if seconds > 0 else 1e-9 * bag_stamp


def _joint_index(path: Path, topic: str, names: list[str], joints: list[str]) -> list[int]:
    missing = [j for j in joints if j not in names]
    if missing:
        raise BagError(
            f"{path}: the robot's joints {', '.join(missing)} are not in {topic}, whose names "
            f"are {', '.join(names) or 'empty'}"
        )
    return [names.index(j) for j in joints]


def read_bag_log(
    path: str | os.PathLike,
    task: TaskSpace,
    grid: np.ndarray,
    *,
    joint_states: str,
    wrench: str,
    wrench_frame: str | None = None,
    start: float = 0.0,
    feedforward: np.ndarray | None = None,
) -> TrialLog:
    """A trial log on the controller's grid (``grid``: t_i − t_0 [s]) from a bag's joint
    states and wrench, the wrench mapped into the task's coordinates (module docstring).
    ``feedforward`` (N, n) is the m_k the trial applied, which a bag does not carry
    (default zero: a trial without feedforward)."""
    robot = task.robot
    streams = read_streams(path, joint_states, wrench, robot.joint_names)
    frame = wrench_frame or streams.wrench_frame
    try:
        frame_id = robot.frame_id(frame)
    except FrameNotFoundError as e:
        hint = "" if wrench_frame else " (give --wrench-frame)"
        raise BagError(f"{path}: {wrench}'s frame {frame!r} is not in the robot model{hint}: "
                       f"{e}") from e  # fmt: skip
    later = streams.joint_time >= streams.joint_time[0] + start - 1e-9
    if not later.any():
        raise BagError(f"{path}: no joint state {start:g} s after the first")
    t0 = float(streams.joint_time[later][0])
    times = t0 + np.asarray(grid, dtype=float) - float(grid[0])
    dt = float(grid[1] - grid[0])
    for topic, stream in ((joint_states, streams.joint_time), (wrench, streams.wrench_time)):
        if stream[0] > times[0] + 0.5 * dt or stream[-1] < times[-1] - 0.5 * dt:
            raise BagError(
                f"{path}: {topic} covers [{stream[0] - t0:.4g}, {stream[-1] - t0:.4g}] s of the "
                f"trial, the controller's grid [0, {times[-1] - t0:.4g}] s ({len(times)} samples)"
            )
    q = _interpolate(streams.joint_time, streams.positions, times)
    wrenches = _interpolate(streams.wrench_time, streams.wrenches, times)
    pairs = zip(q, wrenches, strict=True)
    force = np.stack([task_force(task, frame_id, qi, wi) for qi, wi in pairs])
    m = np.zeros_like(q) if feedforward is None else np.asarray(feedforward, dtype=float)
    return TrialLog(time=np.asarray(grid, dtype=float).copy(), q=q, force=force, m=m)


def _interpolate(time: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    order = np.argsort(time, kind="stable")
    time, values = time[order], values[order]
    return np.column_stack([np.interp(at, time, column) for column in values.T])


def task_force(task: TaskSpace, frame_id: int, q: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """F in the task's coordinates of a wrench (f, τ) [N, N m] that the environment exerts
    on the robot, in the axes of frame ``frame_id`` and about its origin (module docstring)."""
    robot = task.robot
    model, data = robot.model, robot.data
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    sensor = data.oMf[frame_id]
    force = sensor.rotation @ wrench[:3]
    torque = sensor.rotation @ wrench[3:]
    if isinstance(task, FramePosition):
        return force[list(task.axes)]
    if isinstance(task, FramePose):
        target = data.oMf[task.frame_id]
        moment = torque + np.cross(sensor.translation - target.translation, force)
        local = target.rotation.T @ moment
        relative = task.reference_rotation.T @ target.rotation
        generalised = np.linalg.solve(pin.Jlog3(relative).T, local)
        return np.concatenate([force, generalised])[list(task.axes)]
    if isinstance(task, JointSpace):
        pin.computeJointJacobians(model, data, q)
        jacobian = pin.getFrameJacobian(model, data, frame_id, WORLD_ALIGNED)
        return (jacobian.T @ np.concatenate([force, torque]))[list(task.axes)]
    raise BagError(f"no wrench mapping for a {type(task).__name__} task")


def wrench_of(task: TaskSpace, frame_id: int, q: np.ndarray, force: np.ndarray) -> np.ndarray:
    """The inverse of :func:`task_force` for a frame task whose every axis is selected: the
    sensor-frame wrench (f, τ) whose task force is ``force`` (for writing test bags)."""
    robot = task.robot
    model, data = robot.model, robot.data
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    sensor = data.oMf[frame_id]
    if isinstance(task, FramePosition) and task.dim == 3:
        return np.concatenate([sensor.rotation.T @ force, np.zeros(3)])
    if isinstance(task, FramePose) and task.dim == 6:
        target = data.oMf[task.frame_id]
        relative = task.reference_rotation.T @ target.rotation
        local = pin.Jlog3(relative).T @ force[3:]
        moment = target.rotation @ local  # about the task frame's origin, world axes
        world_force = force[:3]
        torque = moment - np.cross(sensor.translation - target.translation, world_force)
        return np.concatenate([sensor.rotation.T @ world_force, sensor.rotation.T @ torque])
    raise BagError(f"wrench_of needs a full frame position or pose task, got {task.label}")

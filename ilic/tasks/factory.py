"""Task spaces from text (the CLI's ``--task``, files)."""

from __future__ import annotations

from ilic.errors import InputError
from ilic.robot import RobotModel
from ilic.tasks.base import TaskSpace, check_robot
from ilic.tasks.frame_pose import FramePose
from ilic.tasks.frame_position import FramePosition
from ilic.tasks.joint_space import JointSpace


def make_task_space(robot: RobotModel, spec: str) -> TaskSpace:
    """A task space from a string: ``joint``, ``frame:NAME`` (position),
    ``frame:NAME:position`` or ``frame:NAME:pose``; append ``@x,z`` to select axes."""
    check_robot(robot)
    if not isinstance(spec, str):
        raise InputError(f"spec: a task must be text such as 'joint' or 'frame:NAME', got "
                         f"{spec!r}")  # fmt: skip
    text, _, axes_text = spec.partition("@")
    axes = [a.strip() for a in axes_text.split(",")] if axes_text else None
    parts = text.split(":")
    if parts == ["joint"]:
        return JointSpace(robot, axes)
    if parts[0] == "frame" and len(parts) in (2, 3):
        kind = parts[2] if len(parts) == 3 else "position"
        if kind == "position":
            return FramePosition(robot, parts[1], axes)
        if kind == "pose":
            return FramePose(robot, parts[1], axes)
    raise InputError(
        f"spec: a task space must be 'joint', 'frame:NAME', 'frame:NAME:position' or "
        f"'frame:NAME:pose' (optionally '@axis,axis'), got {spec!r}"
    )

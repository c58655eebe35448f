"""X = the translation of a frame in the world [m] (world-aligned axes)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ilic.robot import RobotModel
from ilic.tasks.base import WORLD_ALIGNED, TaskSpace, check_frame, update_kinematics


class FramePosition(TaskSpace):
    """X = translation of a frame in the world [m]; Ẋ its linear velocity (world-aligned)."""

    full_axis_names = ("x", "y", "z")

    def __init__(
        self, robot: RobotModel, frame: str, axes: Sequence[int | str] | None = None
    ) -> None:
        self.frame = frame
        self.frame_id = check_frame(robot, frame)
        super().__init__(robot, axes)

    @property
    def label(self) -> str:
        return f"frame:{self.frame}:position"

    def _full_units(self) -> tuple[str, ...]:
        return ("m", "m", "m")

    def contact_force(self, q, frame_id, point, force):
        """F = f on the selected axes: a wrist sensor at the frame reads the contact force
        (its moment about the frame is outside a translation task)."""
        return np.asarray(force, dtype=float)[self._rows]

    def _full(self, q, v):
        model, data = self.robot.model, self.robot.data
        update_kinematics(model, data, q, v)
        pin.updateFramePlacement(model, data, self.frame_id)
        x = data.oMf[self.frame_id].translation.copy()
        jac = pin.getFrameJacobian(model, data, self.frame_id, WORLD_ALIGNED)[:3]
        if v is None:
            return x, jac, None
        acc = pin.getFrameClassicalAcceleration(model, data, self.frame_id, WORLD_ALIGNED)
        return x, jac, acc.linear.copy()

"""X = q: the joint-space task of the paper's experiment (eq. 59)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ilic.robot import RobotModel
from ilic.tasks.base import TaskSpace, check_robot


class JointSpace(TaskSpace):
    """X = q: the joint-space task of the paper's experiment (eq. 59), J = I."""

    def __init__(self, robot: RobotModel, axes: Sequence[int | str] | None = None) -> None:
        check_robot(robot)
        self.full_axis_names = tuple(robot.joint_names)
        super().__init__(robot, axes)

    @property
    def label(self) -> str:
        return "joint"

    def _full_units(self) -> tuple[str, ...]:
        prismatic = {
            i - 1
            for i, joint in enumerate(self.robot.model.joints)
            if i > 0 and joint.shortname().startswith("JointModelP")
        }
        return tuple("m" if i in prismatic else "rad" for i in range(self.robot.nv))

    def _full(self, q, v):
        nv = self.robot.nv
        return q.copy(), np.eye(nv), None if v is None else np.zeros(nv)

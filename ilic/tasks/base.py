"""The task-space family's base type: X = h(q) (eq. 3), J(q) (eq. 4), J̇(q, q̇)q̇ (eq. 25)
and f = JᵀF (eq. 5), with a selection of axes by name or index.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic.errors import InputError
from ilic.robot import RobotModel

WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


LOCAL = pin.ReferenceFrame.LOCAL


@dataclass(frozen=True)
class TaskKinematics:
    """Everything the task space gives at one state (q, q̇)."""

    position: np.ndarray  # X = h(q), (dim,)
    velocity: np.ndarray  # Ẋ = J q̇, (dim,)
    jacobian: np.ndarray  # J(q), (dim, nv)
    jacobian_dot_times_v: np.ndarray  # J̇(q, q̇) q̇, (dim,)


class TaskSpace(ABC):
    """A map X = h(q) from joint to task coordinates (eqs. 3–5, 25)."""

    #: Names of the full set of axes before selection.
    full_axis_names: tuple[str, ...]

    def __init__(self, robot: RobotModel, axes: Sequence[int | str] | None = None) -> None:
        check_robot(robot)
        self.robot = robot
        self.axes = self._select(axes)
        self._rows = list(self.axes)  # fancy index (a tuple would index dimensions)
        self.axis_names = tuple(self.full_axis_names[i] for i in self.axes)

    @property
    def dim(self) -> int:
        """Number of task coordinates m."""
        return len(self.axes)

    @property
    @abstractmethod
    def label(self) -> str:
        """Short description, e.g. ``"frame:ball_tip:position"``."""

    @property
    def units(self) -> tuple[str, ...]:
        """Unit of each selected axis."""
        return tuple(self._full_units()[i] for i in self.axes)

    def force_magnitude(self, force: ArrayLike) -> np.ndarray:
        """|F| per sample (N,) of a force (N, m) on the task's axes: on its translational axes
        (unit m, force in N), on all of them where it has none (X = q: N m or N)."""
        axes = [j for j, unit in enumerate(self.units) if unit == "m"] or list(range(self.dim))
        return np.linalg.norm(np.asarray(force, dtype=float)[:, axes], axis=1)

    @abstractmethod
    def _full_units(self) -> tuple[str, ...]: ...

    @abstractmethod
    def _full(
        self, q: np.ndarray, v: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(X, J, J̇q̇) over all axes; J̇q̇ is None when v is None."""

    # -- public evaluation -------------------------------------------------
    def position(self, q: ArrayLike) -> np.ndarray:
        """X = h(q) (eq. 3)."""
        x, _, _ = self._full(self.robot.configuration(q), None)
        return x[self._rows]

    def jacobian(self, q: ArrayLike) -> np.ndarray:
        """J(q) = ∂h/∂q (eq. 4), shape (dim, nv)."""
        _, jac, _ = self._full(self.robot.configuration(q), None)
        return jac[self._rows]

    def jacobian_dot_times_v(self, q: ArrayLike, v: ArrayLike) -> np.ndarray:
        """J̇(q, q̇) q̇, the velocity-product term of Ẍ = J q̈ + J̇ q̇ (eq. 25)."""
        return self.kinematics(q, v).jacobian_dot_times_v

    def velocity(self, q: ArrayLike, v: ArrayLike) -> np.ndarray:
        """Ẋ = J(q) q̇ (eq. 4)."""
        return self.kinematics(q, v).velocity

    def kinematics(self, q: ArrayLike, v: ArrayLike) -> TaskKinematics:
        """X, Ẋ, J and J̇q̇ at (q, q̇) from one pass through Pinocchio."""
        q = self.robot.configuration(q)
        v = check.vector(v, self.robot.nv, "v")
        x, jac, jdv = self._full(q, v)
        assert jdv is not None  # v was given
        jac = jac[self._rows]
        return TaskKinematics(x[self._rows], jac @ v, jac, jdv[self._rows])

    def evaluate(
        self, q: np.ndarray, v: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(X, J, J̇q̇) on the selected axes, without checking q and v (for loops over
        configurations that are already validated); J̇q̇ is None when v is None."""
        x, jac, jdv = self._full(q, v)
        rows = self._rows
        return x[rows], jac[rows], None if jdv is None else jdv[rows]

    def joint_torque(self, q: ArrayLike, force: ArrayLike) -> np.ndarray:
        """f = Jᵀ(q) F (eq. 5): a task-space force as joint torques."""
        return self.jacobian(q).T @ check.vector(force, self.dim, "force")

    def contact_force(
        self, q: np.ndarray, frame_id: int, point: np.ndarray, force: np.ndarray
    ) -> np.ndarray:
        """F (dim,): the task force that a contact force ``force`` [N] (world axes), applied
        to the robot at ``point`` [m] (world) on the body of frame ``frame_id``, gives in this
        task's coordinates, as a force–torque sensor at the task's frame reports it; the
        default is the generalised force J_pᵀ f on the selected joints (eq. 5 with X = q),
        which the frame tasks override. ``q`` is not checked (a trial's own state)."""
        return self._contact_wrench_torques(q, frame_id, point, force)[self._rows]

    def _contact_wrench_torques(
        self, q: np.ndarray, frame_id: int, point: np.ndarray, force: np.ndarray
    ) -> np.ndarray:
        """τ = J_pᵀ f, the joint torques of a force f at a point of a frame's body."""
        model, data = self.robot.model, self.robot.data
        update_kinematics(model, data, q, None)
        pin.updateFramePlacement(model, data, frame_id)
        origin = data.oMf[frame_id].translation
        jacobian = pin.getFrameJacobian(model, data, frame_id, WORLD_ALIGNED)
        r = np.asarray(point) - origin
        moment = np.array([r[1] * force[2] - r[2] * force[1], r[2] * force[0] - r[0] * force[2],
                           r[0] * force[1] - r[1] * force[0]])  # (p − o) × f  # fmt: skip
        return jacobian[:3].T @ force + jacobian[3:].T @ moment

    # -- helpers -------------------------------------------------------------
    def _select(self, axes: Sequence[int | str] | None) -> tuple[int, ...]:
        names = self.full_axis_names
        if axes is None:
            return tuple(range(len(names)))
        if isinstance(axes, str | int):
            axes = [axes]
        if not isinstance(axes, Sequence | np.ndarray):
            raise InputError(f"axes must be a list of axis names or indices, got "
                             f"{type(axes).__name__} {axes!r}")  # fmt: skip
        chosen: list[int] = []
        for axis in axes:
            if isinstance(axis, str):
                if axis not in names:
                    raise InputError(f"axes: unknown axis {axis!r}; axes: {', '.join(names)}")
                chosen.append(names.index(axis))
            elif isinstance(axis, int | np.integer) and 0 <= int(axis) < len(names):
                chosen.append(int(axis))
            else:
                raise InputError(f"axes: an axis index must be in 0..{len(names) - 1}, got "
                                 f"{axis!r}")  # fmt: skip
        if not chosen or len(set(chosen)) != len(chosen):
            raise InputError(f"axes must be a non-empty selection without repeats, got {axes!r}")
        return tuple(chosen)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.robot.name!r}, axes={list(self.axis_names)})"


def check_robot(robot: object) -> None:
    """Refuse a ``robot`` that is not a :class:`~ilic.robot.RobotModel`."""
    check.instance(robot, RobotModel, "robot", "an ilic.RobotModel (ilic.load_robot)")


def check_frame(robot: RobotModel, frame: object) -> int:
    """The index of ``frame`` of ``robot`` (both checked: a RobotModel, a frame's name)."""
    check_robot(robot)
    check.instance(frame, str, "frame", "a frame's name (str)")
    return robot.frame_id(frame)  # type: ignore[arg-type]


def update_kinematics(
    model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray | None
) -> None:
    """Forward kinematics (with zero acceleration, for J̇q̇) and joint Jacobians."""
    if v is None:
        pin.forwardKinematics(model, data, q)
    else:
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data)

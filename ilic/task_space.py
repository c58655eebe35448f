"""Task spaces X = h(q) (eq. 3) with J(q) (eq. 4), J̇(q, q̇)q̇ (eq. 25) and f = JᵀF (eq. 5).

Three kinds: :class:`JointSpace` (X = q, the paper's experiment), :class:`FramePosition`
(translation of a frame, world-aligned axes) and :class:`FramePose` (translation and
orientation of a frame). Each takes an optional selection of axes by name or index.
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

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_LOCAL = pin.ReferenceFrame.LOCAL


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

    def joint_torque(self, q: ArrayLike, force: ArrayLike) -> np.ndarray:
        """f = Jᵀ(q) F (eq. 5): a task-space force as joint torques."""
        return self.jacobian(q).T @ check.vector(force, self.dim, "force")

    # -- helpers -------------------------------------------------------------
    def _select(self, axes: Sequence[int | str] | None) -> tuple[int, ...]:
        names = self.full_axis_names
        if axes is None:
            return tuple(range(len(names)))
        if isinstance(axes, str | int):
            axes = [axes]
        chosen: list[int] = []
        for axis in axes:
            if isinstance(axis, str):
                if axis not in names:
                    raise InputError(f"unknown axis {axis!r}; axes: {', '.join(names)}")
                chosen.append(names.index(axis))
            elif isinstance(axis, int | np.integer) and 0 <= int(axis) < len(names):
                chosen.append(int(axis))
            else:
                raise InputError(f"axis index must be in 0..{len(names) - 1}, got {axis!r}")
        if not chosen or len(set(chosen)) != len(chosen):
            raise InputError(f"axes must be a non-empty selection without repeats, got {axes!r}")
        return tuple(chosen)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.robot.name!r}, axes={list(self.axis_names)})"


class JointSpace(TaskSpace):
    """X = q: the joint-space task of the paper's experiment (eq. 59), J = I."""

    def __init__(self, robot: RobotModel, axes: Sequence[int | str] | None = None) -> None:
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


class FramePosition(TaskSpace):
    """X = translation of a frame in the world [m]; Ẋ its linear velocity (world-aligned)."""

    full_axis_names = ("x", "y", "z")

    def __init__(
        self, robot: RobotModel, frame: str, axes: Sequence[int | str] | None = None
    ) -> None:
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        super().__init__(robot, axes)

    @property
    def label(self) -> str:
        return f"frame:{self.frame}:position"

    def _full_units(self) -> tuple[str, ...]:
        return ("m", "m", "m")

    def _full(self, q, v):
        model, data = self.robot.model, self.robot.data
        _forward(model, data, q, v)
        pin.updateFramePlacement(model, data, self.frame_id)
        x = data.oMf[self.frame_id].translation.copy()
        jac = pin.getFrameJacobian(model, data, self.frame_id, _WORLD_ALIGNED)[:3]
        if v is None:
            return x, jac, None
        acc = pin.getFrameClassicalAcceleration(model, data, self.frame_id, _WORLD_ALIGNED)
        return x, jac, acc.linear.copy()


class FramePose(TaskSpace):
    """X = [p, φ]: frame translation p [m] (world) and orientation φ = log₃(R₀ᵀR) [rad].

    φ is the rotation vector of the frame's orientation R relative to a fixed
    reference R₀ (default: the frame's orientation at the neutral configuration),
    so φ̇ = Jlog₃(R₀ᵀR) ω_local and J is the exact derivative of X. Choose R₀ near
    the task's orientations: the map is singular at |φ| = π.
    """

    full_axis_names = ("x", "y", "z", "rx", "ry", "rz")

    def __init__(
        self,
        robot: RobotModel,
        frame: str,
        axes: Sequence[int | str] | None = None,
        reference_rotation: ArrayLike | None = None,
    ) -> None:
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        if reference_rotation is None:
            model, data = robot.model, robot.data
            pin.framesForwardKinematics(model, data, robot.neutral())
            reference_rotation = data.oMf[self.frame_id].rotation.copy()
        rotation = check.finite_array(reference_rotation, "reference_rotation")
        if (
            rotation.shape != (3, 3)
            or not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-9)
            or np.linalg.det(rotation) < 0
        ):
            raise InputError("reference_rotation must be a rotation matrix (RᵀR = I, det R = 1)")
        self.reference_rotation = rotation
        super().__init__(robot, axes)

    @property
    def label(self) -> str:
        return f"frame:{self.frame}:pose"

    def _full_units(self) -> tuple[str, ...]:
        return ("m", "m", "m", "rad", "rad", "rad")

    def _full(self, q, v):
        model, data = self.robot.model, self.robot.data
        _forward(model, data, q, v)
        placement = pin.updateFramePlacement(model, data, self.frame_id)
        relative = self.reference_rotation.T @ placement.rotation
        jlog = pin.Jlog3(relative)
        x = np.concatenate([placement.translation, pin.log3(relative)])
        jac_world = pin.getFrameJacobian(model, data, self.frame_id, _WORLD_ALIGNED)
        jac_local = pin.getFrameJacobian(model, data, self.frame_id, _LOCAL)
        jac = np.vstack([jac_world[:3], jlog @ jac_local[3:]])
        if v is None:
            return x, jac, None
        linear = pin.getFrameClassicalAcceleration(model, data, self.frame_id, _WORLD_ALIGNED)
        angular = pin.getFrameAcceleration(model, data, self.frame_id, _LOCAL).angular
        omega = jac_local[3:] @ v
        rotational = jlog @ angular + _jlog3_dot_times(relative, x[3:], omega)
        return x, jac, np.concatenate([linear.linear, rotational])


#: Below this |φ| [rad] pin.Hlog3 (pin 4.1) loses accuracy (~1e-6 at 1e-3 rad, NaN below
#: ~1e-8 rad, e.g. at φ = 0 exactly); the series below is accurate to ~1e-10 there.
_SMALL_ROTATION = 3e-3


def _jlog3_dot_times(relative: np.ndarray, phi: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """(d/dt Jlog₃(R)) ω for Ṙ = R[ω]×: pin.Hlog3, or its series for small |φ|.

    Jlog₃(φ) = I + ½[φ]× + [φ]×²/12 + O(|φ|⁴) and φ̇ = Jlog₃ ω, so
    (d/dt Jlog₃) ω = ½[φ̇]×ω + ([φ̇]×[φ]× + [φ]×[φ̇]×)ω/12 + O(|φ|²|ω|²).
    """
    if np.linalg.norm(phi) >= _SMALL_ROTATION:
        return pin.Hlog3(relative, omega) @ omega
    cross = pin.skew(phi)  # [φ]× (np.cross is ~20x slower on 3-vectors)
    phi_dot = omega + cross @ (0.5 * omega + cross @ omega / 12.0)
    cross_dot = pin.skew(phi_dot)
    return cross_dot @ (0.5 * omega + cross @ omega / 12.0) + cross @ (cross_dot @ omega) / 12.0


def _forward(model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray | None) -> None:
    """Forward kinematics (with zero acceleration, for J̇q̇) and joint Jacobians."""
    if v is None:
        pin.forwardKinematics(model, data, q)
    else:
        pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.computeJointJacobians(model, data)


def make_task_space(robot: RobotModel, spec: str) -> TaskSpace:
    """A task space from a string: ``joint``, ``frame:NAME`` (position),
    ``frame:NAME:position`` or ``frame:NAME:pose``; append ``@x,z`` to select axes."""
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
        f"task space must be 'joint', 'frame:NAME', 'frame:NAME:position' or "
        f"'frame:NAME:pose' (optionally '@axis,axis'), got {spec!r}"
    )

"""X = [p, φ]: a frame's translation p [m] and its orientation φ = log₃(R₀ᵀR) [rad]."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic.errors import InputError
from ilic.robot import RobotModel
from ilic.tasks.base import LOCAL, WORLD_ALIGNED, TaskSpace, check_frame, update_kinematics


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
        self.frame_id = check_frame(robot, frame)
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

    def contact_force(self, q, frame_id, point, force):
        """F = [f, Jlog₃⁻ᵀ Rᵀ μ] on the selected axes: the contact force f [N] and its moment
        μ = (p − o) × f [N m] about the task frame's origin o, the moment in the task's
        rotation coordinates (so that Jᵀ F are the joint torques of the contact)."""
        model, data = self.robot.model, self.robot.data
        update_kinematics(model, data, q, None)
        placement = pin.updateFramePlacement(model, data, self.frame_id)
        force = np.asarray(force, dtype=float)
        moment = np.cross(np.asarray(point) - placement.translation, force)
        jlog = pin.Jlog3(self.reference_rotation.T @ placement.rotation)
        rotational = np.linalg.solve(jlog.T, placement.rotation.T @ moment)
        return np.concatenate([force, rotational])[self._rows]

    def _full(self, q, v):
        model, data = self.robot.model, self.robot.data
        update_kinematics(model, data, q, v)
        placement = pin.updateFramePlacement(model, data, self.frame_id)
        relative = self.reference_rotation.T @ placement.rotation
        jlog = pin.Jlog3(relative)
        x = np.concatenate([placement.translation, pin.log3(relative)])
        jac_world = pin.getFrameJacobian(model, data, self.frame_id, WORLD_ALIGNED)
        jac_local = pin.getFrameJacobian(model, data, self.frame_id, LOCAL)
        jac = np.vstack([jac_world[:3], jlog @ jac_local[3:]])
        if v is None:
            return x, jac, None
        linear = pin.getFrameClassicalAcceleration(model, data, self.frame_id, WORLD_ALIGNED)
        angular = pin.getFrameAcceleration(model, data, self.frame_id, LOCAL).angular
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

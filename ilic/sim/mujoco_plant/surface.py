"""Where the experiment's surface is in MuJoCo's world, and what MuJoCo's contact realises
there (docs/mujoco_plant.md, "Contact by geometry").

The experiment states its surface in task coordinates, n·X = offset (eq. 6,
:class:`ilic.environments.CompliantSurface`). :func:`world_plane` turns it into a plane in
the world, n_w·x = height, touched by the contact frame: for a frame task the normal's
translational part is n_w; for a joint-space task the normal must be one prismatic joint
whose axis moves the contact frame along a fixed world direction that no other joint
changes (the TT3000's z axis: its plane z₁ = −0.02 m is the horizontal plane at the
ball's height there).

The probe (:class:`SurfaceProbe`, run when the arm is built) measures what MuJoCo's soft
contact realises: it moves the contact frame into the surface along the normal by a
prescribed motion, asks MuJoCo's inverse dynamics (``mj_inverse``, which gives the contact
force the soft-contact model implies for a given motion) for the contact force at each
instant, and fits F_n = k d + c ḋ + m_E d̈ on
the penetration d that MuJoCo's collision detection reports. k, c and m_E (an inertia the
soft contact adds along the normal), with where contact starts, are the surface that the
ideal response X_e, F_e (eqs. 21–22) is computed against.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ilic.environments.compliant_surface import CompliantSurface
from ilic.errors import MujocoError
from ilic.tasks.base import TaskSpace
from ilic.tasks.frame_pose import FramePose
from ilic.tasks.frame_position import FramePosition
from ilic.tasks.joint_space import JointSpace

#: A joint-space surface maps to a world plane when, along the reference, the contact
#: frame's height along the joint's axis changes by the joint's motion alone: the other
#: joints' share and the axis' turn stay below this [m per m or rad, and rad].
JOINT_PLANE_TOLERANCE = 1e-9
#: Probe: configurations along the reference, samples per configuration, and the share of
#: the reference's deepest penetration the prescribed press spans.
PROBE_CONFIGURATIONS = 3
PROBE_SAMPLES = 240
PROBE_DEPTHS = (0.1, 1.0)
#: The probe's press lasts this long [s] (one period of a sine in the penetration).
PROBE_PERIOD = 0.5
#: The least depth [m] the probe presses to.
PROBE_MIN_DEPTH = 2e-3


@dataclass(frozen=True)
class WorldPlane:
    """The experiment's surface in the world: unit normal n_w (from the surface into free
    space) and the height n_w·x [m] of the contact frame where contact starts."""

    normal: np.ndarray  # (3,), world
    height: float  # [m]

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        return {"normal": self.normal.tolist(), "height": self.height}


def world_plane(
    task: TaskSpace, surface: CompliantSurface, frame_id: int, reference_q: np.ndarray
) -> WorldPlane:
    """The plane n_w·x = height at which the contact frame ``frame_id`` meets ``surface``
    (module docstring); MujocoError where the surface is no plane in the world."""
    if isinstance(task, FramePosition | FramePose):
        names = task.full_axis_names
        world = np.zeros(3)
        for j, axis in enumerate(task.axes):
            if surface.normal[j] == 0:
                continue
            if axis > 2:
                raise MujocoError(
                    f"environment: the surface's normal has a component on {names[axis]}, an "
                    "orientation axis; MuJoCo's surface is a plane in the world, whose normal "
                    "lies along x, y and z"
                )
            world[axis] = surface.normal[j]
        return WorldPlane(world / np.linalg.norm(world), float(surface.offset))
    if not isinstance(task, JointSpace):
        raise MujocoError(
            f"the MuJoCo plant places surfaces for joint-space and frame tasks, not for "
            f"{type(task).__name__}"
        )
    return _joint_plane(task, surface, frame_id, reference_q)


def _joint_plane(
    task: JointSpace, surface: CompliantSurface, frame_id: int, reference_q: np.ndarray
) -> WorldPlane:
    robot = task.robot
    used = np.flatnonzero(surface.normal)
    units = task.units
    if used.size != 1 or units[used[0]] != "m":
        named = ", ".join(f"{task.axis_names[j]} [{units[j]}]" for j in used)
        raise MujocoError(
            f"environment: a joint-space surface becomes a plane in MuJoCo's world only when "
            f"its normal is one prismatic joint, got a normal on {named}; give the task as a "
            "frame task (task.kind = 'position') to place a surface anywhere"
        )
    axis = int(used[0])
    joint = task.axes[axis]
    sign = float(np.sign(surface.normal[axis]))
    model, data = robot.model, robot.data
    directions, shares = [], []
    for q in reference_q:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        jacobian = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)[:3]
        direction = jacobian[:, joint]
        directions.append(direction)
        others = np.delete(jacobian, joint, axis=1)
        shares.append(np.abs(direction @ others).max(initial=0.0))
    directions = np.array(directions)
    turn = np.abs(directions - directions[0]).max()
    if (
        np.abs(np.linalg.norm(directions[0]) - 1) > 1e-9
        or turn > JOINT_PLANE_TOLERANCE
        or (max(shares) > JOINT_PLANE_TOLERANCE)
    ):
        raise MujocoError(
            f"environment: the joint-space surface on {task.axis_names[axis]} is no plane in "
            f"the world for frame {model.frames[frame_id].name!r}: along the reference other "
            f"joints move that frame along {task.axis_names[axis]}'s axis (by up to "
            f"{max(shares):.3g} m per unit) or the axis turns (by {turn:.3g}); give the task "
            "as a frame task (task.kind = 'position')"
        )
    normal = sign * directions[0]
    q0 = reference_q[0]
    pin.framesForwardKinematics(model, data, q0)
    start = data.oMf[frame_id].translation
    height = float(normal @ start - sign * q0[joint] + surface.offset)
    return WorldPlane(normal, height)


@dataclass(frozen=True)
class SurfaceProbe:
    """What MuJoCo's contact realises on the experiment's surface, measured by
    the probe: stiffness k [N/m], damping c [N s/m], the inertia m_E [kg] it adds
    along the normal, the task coordinate ``offset`` where contact starts (along the task's
    normal), each the mean over ``configurations`` probes, their spread (largest relative
    deviation of k from the mean) and the fit's relative RMS residual."""

    stiffness: float
    damping: float
    mass: float
    offset: float
    spread: float
    residual: float
    configurations: int
    per_configuration: tuple[tuple[float, float, float], ...]

    def environment(self, nominal: CompliantSurface) -> CompliantSurface:
        """The surface MuJoCo realises, as a :class:`CompliantSurface` in the task's
        coordinates: ``nominal``'s normal and friction with the measured k, c, m_E and
        offset."""
        from dataclasses import replace

        return replace(
            nominal, offset=self.offset, stiffness=self.stiffness, damping=self.damping,
            mass=self.mass, exponent=1.0, hunt_crossley=False,
        )  # fmt: skip

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        return {
            "stiffness": self.stiffness,
            "damping": self.damping,
            "mass": self.mass,
            "offset": self.offset,
            "spread": self.spread,
            "residual": self.residual,
            "configurations": self.configurations,
        }


def probe_configurations(
    surface: CompliantSurface, reference_x: np.ndarray
) -> tuple[np.ndarray, float]:
    """Samples of the reference to probe at (the deepest penetration, and the first and last
    sample at least half as deep) and the depth [m] the probe presses to: the reference's
    deepest penetration, at least :data:`PROBE_MIN_DEPTH` (a reference that stays off the
    surface is probed where it comes closest)."""
    depth = surface.offset - reference_x @ surface.normal
    deepest = float(depth.max())
    if deepest <= 0:
        return np.array([int(np.argmax(depth))]), PROBE_MIN_DEPTH
    deep = np.flatnonzero(depth >= 0.5 * deepest)
    chosen = [int(deep[0]), int(np.argmax(depth)), int(deep[-1])]
    return np.array(sorted(set(chosen)))[:PROBE_CONFIGURATIONS], max(deepest, PROBE_MIN_DEPTH)

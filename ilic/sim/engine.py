"""The engine a plant runs on: ilic's own trial loop, or MuJoCo (docs/mujoco_plant.md).

``"ilic"`` (the default) integrates the plant with ilic's trial loop (:mod:`ilic.sim.trial`,
compiled in :mod:`ilic.sim.compiled`): the contact is the environment's formula (eq. 6).
``"mujoco"`` (:class:`MujocoEngine`) hands the arm to MuJoCo, an engine ilic did not write:
MuJoCo compiles the arm from the user's URDF, applies the plant's differences with its own
mechanisms (body inertias, a payload body, joint ``damping``, ``frictionloss`` and
``armature``, actuator ``ctrlrange``), and computes the contact from geometry, a sphere (or
the contact link's collision geometry) touching a plane geom; the PD loop of eq. 7, its
zero-order hold and the sensors stay ilic's (:mod:`ilic.sim.mujoco_plant`).

This module holds the specification only; nothing here imports MuJoCo.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from ilic import _validation as check
from ilic.errors import InputError

#: The engines a plant can run on.
ENGINES = ("ilic", "mujoco")
#: MuJoCo's integrators by name (``mjtIntegrator``).
INTEGRATORS = ("RK4", "implicitfast", "implicit", "Euler")
#: How the tool touches the surface in MuJoCo.
CONTACT_GEOMETRIES = ("sphere", "link")


@dataclass(frozen=True)
class MujocoEngine:
    """The plant integrated by MuJoCo (module docstring; docs/mujoco_plant.md).

    ``contact_frame``: the robot frame whose geometry touches the surface; None: the task's
    frame (a frame task), or the frame farthest from the base (a joint-space task, e.g. the
    TT3000's ``ball_tip``). ``contact_geometry``: ``"sphere"``, a sphere of
    ``contact_radius`` [m] centred on the contact frame (the plane geom is then placed
    ``contact_radius`` beyond the experiment's surface, so that contact starts where the
    surface says: n·X = offset at the frame); or ``"link"``, the collision geometry of the
    contact frame's link from the URDF (the plane geom at the surface itself, so contact
    starts where that geometry touches; the probe measures where).

    ``impedance`` is d of MuJoCo's ``solimp``, held constant over the penetration: MuJoCo's
    soft contact adds an inertia d/((1 − d) Â) to the arm along the normal (Â the contact's
    inverse inertia at MuJoCo's reference pose), so a small d keeps it small; the probe
    measures it with the stiffness and damping. ``integrator`` is MuJoCo's; ``substeps``
    the MuJoCo steps per controller sample (None: the trial's ``substeps``).
    """

    contact_frame: str | None = None
    contact_geometry: Literal["sphere", "link"] = "sphere"
    contact_radius: float = 0.01  # [m]
    impedance: float = 0.01  # d of solimp [-], in (0, 1)
    integrator: Literal["RK4", "implicitfast", "implicit", "Euler"] = "RK4"
    substeps: int | None = None

    def __post_init__(self) -> None:
        if self.contact_frame is not None and not (
            isinstance(self.contact_frame, str) and self.contact_frame
        ):
            raise InputError(
                f"plant.contact_frame must be a frame name, got {self.contact_frame!r}"
            )
        if self.contact_geometry not in CONTACT_GEOMETRIES:
            raise InputError(
                f"plant.contact_geometry must be one of {', '.join(CONTACT_GEOMETRIES)}, got "
                f"{self.contact_geometry!r}"
            )
        radius = check.positive(self.contact_radius, "plant.contact_radius", "m")
        object.__setattr__(self, "contact_radius", radius)
        impedance = check.scalar(self.impedance, "plant.mujoco_impedance")
        if not 1e-4 <= impedance <= 0.9999 or math.isnan(impedance):
            raise InputError(
                "plant.mujoco_impedance (d of MuJoCo's solimp) must be in [0.0001, 0.9999], got "
                f"{impedance:g}"
            )
        object.__setattr__(self, "impedance", impedance)
        if self.integrator not in INTEGRATORS:
            raise InputError(
                f"plant.integrator must be one of {', '.join(INTEGRATORS)}, got {self.integrator!r}"
            )
        if self.substeps is not None:
            object.__setattr__(
                self, "substeps", check.integer(self.substeps, "plant.mujoco_substeps", 1, 1000)
            )

    def describe(self) -> dict[str, Any]:
        return {
            "engine": "mujoco",
            "contact_frame": self.contact_frame,
            "contact_geometry": self.contact_geometry,
            "contact_radius": self.contact_radius,
            "impedance": self.impedance,
            "integrator": self.integrator,
            "substeps": self.substeps,
        }


Engine = Literal["ilic"] | MujocoEngine


def engine_spec(value: Any) -> Engine:
    """``"ilic"``, or a :class:`MujocoEngine` from ``"mujoco"`` or one given."""
    if isinstance(value, MujocoEngine):
        return value
    if isinstance(value, str) and value == "mujoco":
        return MujocoEngine()
    if isinstance(value, str) and value == "ilic":
        return "ilic"
    raise InputError(
        f"plant.engine must be one of {', '.join(ENGINES)} (or an ilic.sim.MujocoEngine), got "
        f"{value!r}"
    )

"""The plant: the arm the simulator integrates, the nominal model plus stated differences.

The controller (the PD of eq. 7), the learning laws and the gain checks know only the
nominal model, ``setup.robot`` (the URDF the user gives). The simulator integrates a
:class:`Plant`: that model with, each optional (docs/plant.md),

- inertial errors (:class:`InertialDifferences`): per-link mass, centre-of-mass and rotational
  inertia errors and an unknown payload on a frame, in a modified copy of the Pinocchio
  model, so M(q) and V(q, q̇) of eq. 2 are the plant's;
- joint friction (:class:`JointFriction`): τ_f = −F_c tanh(q̇/v_s) − b q̇ per joint, a
  Coulomb force smoothed near zero speed plus viscous friction, defaulting to the URDF's
  ``<dynamics friction damping>``; it enters eq. 2 as M q̈ + V = u + f + τ_f;
- actuators (:class:`Actuators`): torque saturation at the URDF's effort limits (or given)
  and a control delay of d whole samples, τ_i = sat(u_{i−d}); before the first command
  reaches the joints (i < d) the drives hold u_0, the command of the first sample, as if the
  controller had held the arm at its initial state before the trial began.

The surface the arm touches (damping, tangential friction, Hunt–Crossley contact) is the
setup's environment: the simulator's truth, which no learning law is given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from ilic import _validation as check
from ilic.errors import FrameNotFoundError, InputError, JointNotFoundError
from ilic.robot import RobotModel
from ilic.sim.engine import Engine, MujocoEngine, engine_spec

#: Per-joint values: one per joint in the order of q, one for every joint, or {joint: value}.
PerJoint = float | Sequence[float] | np.ndarray | Mapping[str, float]

#: RK4's stability limit on the negative real axis is h λ ≈ −2.785; friction's slope near
#: zero speed must stay inside it with a margin (see :func:`check_integrable`).
RK4_STABLE_STEP = 2.5


@dataclass(frozen=True)
class LinkDifference:
    """The plant's ``link`` differs from the URDF's: its mass times ``mass_scale``, its centre
    of mass moved by ``com_offset`` [m] (link frame), its rotational inertia about the centre
    of mass times ``inertia_scale`` plus ``inertia_offset`` [kg m²] (3×3 in the link's axes,
    or its diagonal; e.g. the rotational inertia of a link the URDF makes a point mass)."""

    link: str
    mass_scale: float = 1.0  # [-], >= 0
    com_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [m], link frame
    inertia_scale: float = 1.0  # [-], >= 0
    inertia_offset: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # [kg m²]

    def __post_init__(self) -> None:
        if not isinstance(self.link, str):
            raise InputError(f"plant.inertia.links: link must be a link name, got {self.link!r}")
        where = f"plant.inertia.links[{self.link!r}]"
        for name in ("mass_scale", "inertia_scale"):
            value = check.non_negative(getattr(self, name), f"{where}.{name}")
            object.__setattr__(self, name, value)
        offset = check.vector(self.com_offset, 3, f"{where}.com_offset")
        object.__setattr__(self, "com_offset", offset)
        added = check.square_matrix(self.inertia_offset, 3, f"{where}.inertia_offset")
        if not np.allclose(added, added.T, rtol=1e-10, atol=1e-15):
            raise InputError(f"{where}.inertia_offset must be symmetric, got {added.tolist()}")
        object.__setattr__(self, "inertia_offset", added)

    def rotational_inertia(self, nominal: np.ndarray) -> np.ndarray:
        """The plant's rotational inertia about the centre of mass, from the URDF's; an
        InputError if it is not positive semi-definite."""
        inertia = nominal * self.inertia_scale + self.inertia_offset
        smallest = float(np.linalg.eigvalsh(inertia).min())
        if smallest < -1e-12 * max(1.0, float(np.abs(inertia).max())):
            raise InputError(
                f"plant.inertia.links[{self.link!r}]: the plant's rotational inertia "
                f"{np.round(inertia, 9).tolist()} is not positive semi-definite (smallest "
                f"eigenvalue {smallest:.4g} kg m²)"
            )
        return inertia

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        return {"link": self.link, "mass_scale": self.mass_scale,
                "com_offset": self.com_offset.tolist(), "inertia_scale": self.inertia_scale,
                "inertia_offset": self.inertia_offset.tolist()}  # fmt: skip


@dataclass(frozen=True)
class Payload:
    """A rigid body fixed to ``frame`` that the model does not have: ``mass`` [kg], centre of
    mass ``com`` [m] in the frame, ``inertia`` [kg m²] about the centre of mass in the
    frame's axes (3×3, or its diagonal; default 0: a point mass)."""

    frame: str
    mass: float  # [kg], >= 0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))  # [m], in the frame
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))  # [kg m²]

    def __post_init__(self) -> None:
        if not isinstance(self.frame, str):
            raise InputError(
                f"plant.inertia.payload.frame must be a frame name, got {self.frame!r}"
            )
        object.__setattr__(
            self, "mass", check.non_negative(self.mass, "plant.inertia.payload.mass", "kg")
        )
        object.__setattr__(self, "com", check.vector(self.com, 3, "plant.inertia.payload.com"))
        inertia = check.symmetric_positive_definite(
            self.inertia, 3, "plant.inertia.payload.inertia", semidefinite=True
        )
        object.__setattr__(self, "inertia", inertia)

    def body(self) -> pin.Inertia:
        """The payload's spatial inertia in ``frame``."""
        return pin.Inertia(self.mass, self.com, self.inertia)

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description."""
        return {"frame": self.frame, "mass": self.mass, "com": self.com.tolist(),
                "inertia": self.inertia.tolist()}  # fmt: skip


@dataclass(frozen=True)
class InertialDifferences:
    """Per-link errors (:class:`LinkDifference`, at most one per link) and a payload."""

    links: tuple[LinkDifference, ...] = ()
    payload: Payload | None = None

    def __post_init__(self) -> None:
        if isinstance(self.links, str | bytes) or not isinstance(self.links, Sequence):
            raise InputError(f"plant.inertia.links must be a list of LinkDifference entries, got "
                             f"{type(self.links).__name__} {self.links!r}")  # fmt: skip
        links = tuple(self.links)
        for entry in links:
            if not isinstance(entry, LinkDifference):
                raise InputError(
                    f"plant.inertia.links must hold LinkDifference entries, got {entry!r}"
                )
        names = [entry.link for entry in links]
        repeated = sorted({name for name in names if names.count(name) > 1})
        if repeated:
            raise InputError(f"plant.inertia.links names link {repeated[0]!r} more than once")
        if self.payload is not None and not isinstance(self.payload, Payload):
            raise InputError(f"plant.inertia.payload must be a Payload, got {self.payload!r}")
        object.__setattr__(self, "links", links)


@dataclass(frozen=True)
class JointFriction:
    """Joint friction τ_f = −F_c tanh(q̇/v_s) − b q̇ (per joint).

    ``coulomb`` F_c [N m or N] and ``viscous`` b [N m s/rad or N s/m] default to the URDF's
    ``<dynamics friction>`` and ``<dynamics damping>`` (None), or are given per joint: one
    value per joint in the order of q, one value for every joint, or a mapping
    {joint name: value} (joints not named keep the URDF's). ``smoothing_speed`` v_s
    [rad/s or m/s] smooths the Coulomb term near zero speed: at |q̇| = v_s it is 76 % of
    F_c, at 3 v_s 99.5 %; below v_s it acts as a viscous term of slope F_c/v_s, so the
    joint creeps under a load below F_c instead of sticking (no stiction is modelled).
    """

    coulomb: PerJoint | None = None
    viscous: PerJoint | None = None
    smoothing_speed: PerJoint = 0.01

    def __post_init__(self) -> None:
        for name in ("coulomb", "viscous", "smoothing_speed"):
            value = getattr(self, name)
            if value is not None:
                checked = check.per_joint(
                    value, f"plant.friction.{name}", strictly_positive=name == "smoothing_speed"
                )
                object.__setattr__(self, name, checked)


@dataclass(frozen=True)
class Actuators:
    """Torque saturation and control delay.

    ``effort_limit`` [N m or N]: ``"urdf"`` (the URDF's ``<limit effort>``; a joint without one
    does not saturate), None (no saturation), or per joint as in :class:`JointFriction`.
    ``delay`` d: whole samples between the controller's command u_i and the torque at the
    joints, τ_i = sat(u_{i−d}); for i < d the joints get u_0.
    """

    effort_limit: PerJoint | str | None = "urdf"
    delay: int = 0

    def __post_init__(self) -> None:
        delay = self.delay
        whole = isinstance(delay, int | np.integer) and not isinstance(delay, bool)
        if not whole and isinstance(delay, float | np.floating) and float(delay).is_integer():
            delay, whole = int(delay), True
        if not whole or delay < 0:
            raise InputError(
                f"plant.actuators.delay must be a whole number of samples >= 0, got {delay!r}"
            )
        object.__setattr__(self, "delay", int(delay))
        limit = self.effort_limit
        if limit is None or (isinstance(limit, str) and limit == "urdf"):
            return
        if isinstance(limit, str):
            raise InputError(
                "plant.actuators.effort_limit must be 'urdf', None or per-joint limits, got "
                f"{limit!r}"
            )
        checked = check.per_joint(limit, "plant.actuators.effort_limit", strictly_positive=True)
        object.__setattr__(self, "effort_limit", checked)


@dataclass(frozen=True)
class Plant:
    """How the simulated arm differs from the nominal model; every part is optional and
    None means no difference of that kind (``Plant()`` is the model itself). ``label``
    names the plant in the history (e.g. a scenario's name). ``engine`` is what integrates
    it (:mod:`ilic.sim.engine`): ``"ilic"``, ilic's trial loop, or ``"mujoco"`` (or a
    :class:`~ilic.sim.engine.MujocoEngine` with its options), MuJoCo with contact by
    geometry (docs/mujoco_plant.md)."""

    inertia: InertialDifferences | None = None
    friction: JointFriction | None = None
    actuators: Actuators | None = None
    label: str = "custom"
    engine: Engine | str = "ilic"

    def __post_init__(self) -> None:
        object.__setattr__(self, "engine", engine_spec(self.engine))
        for name, kind in (("inertia", InertialDifferences), ("friction", JointFriction),
                           ("actuators", Actuators)):  # fmt: skip
            value = getattr(self, name)
            if value is not None and not isinstance(value, kind):
                raise InputError(f"plant.{name} must be a {kind.__name__}, got {value!r}")
        if not isinstance(self.label, str):
            raise InputError(f"plant.label must be a string, got {self.label!r}")


@dataclass(frozen=True, eq=False)
class PlantModel:
    """A :class:`Plant` resolved on a robot: what the trial loops integrate.

    ``model`` is the Pinocchio model with the inertial errors (the nominal model itself when
    there are none); ``coulomb``, ``viscous``, ``smoothing_speed`` (n,) the joint friction;
    ``effort_limit`` (n,) the saturation (inf: none); ``delay`` d in samples.
    """

    model: pin.Model
    joint_names: tuple[str, ...]
    coulomb: np.ndarray
    viscous: np.ndarray
    smoothing_speed: np.ndarray
    effort_limit: np.ndarray
    delay: int
    spec: Plant | None
    inertial: dict[str, Any]

    @property
    def mujoco(self) -> MujocoEngine | None:
        """The MuJoCo engine's options where MuJoCo integrates this plant (None: ilic's loop)."""
        engine = None if self.spec is None else self.spec.engine
        return engine if isinstance(engine, MujocoEngine) else None

    @property
    def friction_on(self) -> bool:
        return bool(np.any(self.coulomb > 0) or np.any(self.viscous > 0))

    @property
    def saturation_on(self) -> bool:
        return bool(np.any(np.isfinite(self.effort_limit)))

    @property
    def differences(self) -> list[str]:
        """The kinds of difference from the nominal model that are on."""
        out = []
        if self.inertial.get("links"):
            out.append("link_inertia")
        if self.inertial.get("payload"):
            out.append("payload")
        if self.friction_on:
            out.append("joint_friction")
        if self.saturation_on:
            out.append("saturation")
        if self.delay:
            out.append("delay")
        return out

    def friction_torque(self, v: np.ndarray) -> np.ndarray:
        """τ_f = −F_c tanh(q̇/v_s) − b q̇ [N m or N] at joint velocities v."""
        return -(self.coulomb * np.tanh(v / self.smoothing_speed) + self.viscous * v)

    def actuate(self, commanded: np.ndarray, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(τ_i, where it saturated) from the commands u_0..u_i (rows of ``commanded``):
        τ_i = sat(u_{i−d}), u_0 for i < d."""
        u = commanded[i - self.delay if i >= self.delay else 0]
        limit = self.effort_limit
        return np.clip(u, -limit, limit), np.abs(u) > limit

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """The plant's gravity torques g(q) [N m or N]."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.model.createData(), q))

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description (strict JSON: null for no limit)."""
        engine = self.mujoco
        return {
            "label": "ideal" if self.spec is None else self.spec.label,
            "engine": {"engine": "ilic"} if engine is None else engine.describe(),
            "differences": self.differences,
            "inertia": self.inertial,
            "friction": None if not self.friction_on else {
                "coulomb": self.coulomb.tolist(), "viscous": self.viscous.tolist(),
                "smoothing_speed": self.smoothing_speed.tolist(),
            },
            "actuators": {
                "effort_limit": [float(x) if np.isfinite(x) else None for x in self.effort_limit],
                "delay_samples": self.delay,
            },
        }  # fmt: skip


def resolve_plant(plant: Plant | None, robot: RobotModel) -> PlantModel:
    """The plant on ``robot``: names checked (JointNotFoundError / FrameNotFoundError listing
    the valid ones), URDF defaults filled in, the inertial errors applied to a model copy."""
    n = robot.nv
    none = np.zeros(n)
    if plant is None:
        return PlantModel(robot.model, tuple(robot.joint_names), none, none, np.ones(n),
                          np.full(n, np.inf), 0, None, {})  # fmt: skip
    model, inertial = robot.model, {}
    if plant.inertia is not None:
        model, inertial = _with_inertial_errors(robot, plant.inertia)
    coulomb, viscous, speed = none, none, np.ones(n)
    if plant.friction is not None:
        friction = plant.friction
        coulomb = _per_joint(friction.coulomb, robot, robot.joint_friction, "friction.coulomb")
        viscous = _per_joint(friction.viscous, robot, robot.joint_damping, "friction.viscous")
        speed = _per_joint(friction.smoothing_speed, robot, np.full(n, 0.01),
                           "friction.smoothing_speed")  # fmt: skip
    limit, delay = np.full(n, np.inf), 0
    if plant.actuators is not None:
        actuators = plant.actuators
        delay = actuators.delay
        if isinstance(actuators.effort_limit, str):  # "urdf"
            limit = robot.effort_limits
        elif actuators.effort_limit is not None:
            limit = _per_joint(actuators.effort_limit, robot, robot.effort_limits,
                               "actuators.effort_limit")  # fmt: skip
    return PlantModel(model, tuple(robot.joint_names), coulomb, viscous, speed, limit, delay,
                      plant, inertial)  # fmt: skip


def check_holds(plant: PlantModel, q: np.ndarray) -> None:
    """The actuators can hold the plant against gravity at q (the reference's start):
    |g_j(q)| <= the effort limit of joint j, else InputError naming the joint."""
    gravity = plant.gravity(q)
    short = np.flatnonzero(np.abs(gravity) > plant.effort_limit)
    if short.size:
        j = int(short[0])
        raise InputError(
            f"plant.actuators.effort_limit of {plant.joint_names[j]} is "
            f"{plant.effort_limit[j]:.4g}, below the gravity torque {abs(gravity[j]):.4g} at "
            "the reference's start q_d(0): the arm cannot hold itself"
        )


def check_integrable(plant: PlantModel, q: np.ndarray, step: float) -> None:
    """Friction's slope near zero speed, F_c/v_s + b, against RK4 with step h = dt/substeps:
    on each joint h (F_c/v_s + b)/m_j <= 2.5, m_j = 1/(M⁻¹(q))_jj the joint's inertia with
    the others free (RK4 is stable to h λ ≈ −2.785 on the real axis); else InputError
    naming the smoothing speed that would do."""
    if not plant.friction_on:
        return
    data = plant.model.createData()
    inverse = pin.computeMinverse(plant.model, data, q)
    inverse = np.triu(inverse) + np.triu(inverse, 1).T
    inertia = 1.0 / np.diag(inverse)
    slope = plant.coulomb / plant.smoothing_speed + plant.viscous
    ratio = step * slope / inertia
    bad = np.flatnonzero(ratio > RK4_STABLE_STEP)
    if bad.size:
        j = int(bad[0])
        room = RK4_STABLE_STEP * inertia[j] / step - plant.viscous[j]
        needed = "" if room <= 0 else f"; smoothing_speed >= {_round_up(plant.coulomb[j] / room)}"
        raise InputError(
            f"plant.friction.smoothing_speed of {plant.joint_names[j]} "
            f"({plant.smoothing_speed[j]:.3g}) makes friction too stiff for the integrator: "
            f"h (F_c/v_s + b)/m = {ratio[j]:.3g} > {RK4_STABLE_STEP:g} (RK4 step h = "
            f"{step:.4g} s, joint inertia m = {inertia[j]:.4g}){needed}, or more substeps"
        )


def _round_up(value: float) -> str:
    """``value`` rounded up to three significant digits, as text."""
    step = 10.0 ** (math.floor(math.log10(value)) - 2)
    return f"{math.ceil(value / step - 1e-9) * step:.3g}"


def _per_joint(value: PerJoint | None, robot: RobotModel, default: np.ndarray, name: str):
    """One value per joint from a number, a vector or a {joint: value} mapping."""
    n = robot.nv
    if value is None:
        return np.array(default, dtype=float)
    if isinstance(value, Mapping):
        out = np.array(default, dtype=float)
        joints = robot.joint_names
        for joint, number in value.items():
            if joint not in joints:
                raise JointNotFoundError(
                    f"plant.{name} names joint {joint!r}, which robot {robot.name!r} does not "
                    f"have; joints: {', '.join(joints)}"
                )
            out[joints.index(joint)] = number
        return out
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        return np.full(n, float(array))
    if array.shape != (n,):
        raise InputError(
            f"plant.{name} must have one value per joint ({n} for robot {robot.name!r}), got "
            f"{array.size}"
        )
    return array.copy()


# -- inertial errors ---------------------------------------------------------------------


def link_inertia(model: pin.Model, link: str) -> tuple[int, pin.SE3, pin.Inertia]:
    """(parent joint, link frame in the joint frame, the link's own spatial inertia in its
    frame) of a URDF link of a Pinocchio model. Pinocchio merges the inertia of links fixed to
    a joint's child into the joint's inertia and keeps each merged one on its fixed joint's
    frame: a link on a fixed joint is that frame's inertia, a link on a movable joint the
    joint's inertia less the merged ones."""
    frame = model.frames[model.getFrameId(link, pin.FrameType.BODY)]
    joint = int(frame.parentJoint)
    parent = model.frames[frame.parentFrame]
    if parent.type == pin.FrameType.FIXED_JOINT:
        return joint, frame.placement, pin.Inertia(parent.inertia)
    parameters = np.array(model.inertias[joint].toDynamicParameters())
    for other in model.frames:
        if (
            other.type == pin.FrameType.FIXED_JOINT
            and other.parentJoint == joint
            and other.inertia.mass > 0
        ):
            parameters -= other.placement.act(other.inertia).toDynamicParameters()
    own = pin.Inertia.FromDynamicParameters(parameters)
    return joint, frame.placement, frame.placement.actInv(own)


def changed_link_inertias(
    robot: RobotModel, errors: InertialDifferences
) -> list[tuple[LinkDifference, pin.Inertia, pin.Inertia]]:
    """(difference, the URDF's inertia, the plant's inertia) of each link ``errors`` names,
    both spatial inertias in the link's frame (the URDF link frame, which is also MuJoCo's
    body frame); FrameNotFoundError for a link the robot does not have."""
    links = robot.link_names
    changed = []
    for entry in errors.links:
        if entry.link not in links:
            raise FrameNotFoundError(
                f"plant.inertia.links names link {entry.link!r}, which robot {robot.name!r} "
                f"does not have or which is fixed to the world; links: {', '.join(links)}"
            )
        _, _, own = link_inertia(robot.model, entry.link)
        plant = pin.Inertia(
            own.mass * entry.mass_scale,
            own.lever + entry.com_offset,
            entry.rotational_inertia(own.inertia),
        )
        changed.append((entry, own, plant))
    return changed


def payload_frame(robot: RobotModel, payload: Payload) -> pin.Frame:
    """The Pinocchio frame a payload is fixed to; FrameNotFoundError or InputError when the
    frame does not exist or is fixed to the world."""
    model = robot.model
    if not model.existFrame(payload.frame):
        raise FrameNotFoundError(
            f"plant.inertia.payload.frame {payload.frame!r} is not a frame of robot "
            f"{robot.name!r}; frames: {', '.join(robot.frame_names)}"
        )
    frame = model.frames[model.getFrameId(payload.frame)]
    if frame.parentJoint == 0:
        raise InputError(
            f"plant.inertia.payload.frame {payload.frame!r} is fixed to the world: a payload "
            "there does not load the arm"
        )
    return frame


def _with_inertial_errors(
    robot: RobotModel, errors: InertialDifferences
) -> tuple[pin.Model, dict[str, Any]]:
    """A copy of the robot's model with the link errors and the payload, and their
    description (with the nominal and plant masses)."""
    model = pin.Model(robot.model)
    described: list[dict[str, Any]] = []
    for entry, own, changed in changed_link_inertias(robot, errors):
        joint, placement, _ = link_inertia(model, entry.link)
        delta = (
            placement.act(changed).toDynamicParameters() - placement.act(own).toDynamicParameters()
        )
        _add_to_joint(model, joint, delta)
        described.append({**entry.describe(), "nominal_mass": own.mass, "plant_mass": changed.mass})
    payload = errors.payload
    if payload is not None:
        frame = payload_frame(robot, payload)
        _add_to_joint(
            model, int(frame.parentJoint), frame.placement.act(payload.body()).toDynamicParameters()
        )
    description = {"links": described, "payload": None if payload is None else payload.describe()}
    return model, description


def _add_to_joint(model: pin.Model, joint: int, parameters: np.ndarray) -> None:
    """Add dynamic parameters (mass, first moments, inertia) to a joint's body."""
    total = np.array(model.inertias[joint].toDynamicParameters()) + parameters
    model.inertias[joint] = pin.Inertia.FromDynamicParameters(total)


# -- what the record says about the actuators ----------------------------------------------


@dataclass(frozen=True)
class Saturation:
    """How often and where the actuators saturated in one trial, per joint: the number of
    samples, their share of the trial, and the first and last time [s] (None: never)."""

    joints: tuple[str, ...]
    samples: np.ndarray  # (n,) int
    share: np.ndarray  # (n,)
    first_time: tuple[float | None, ...]
    last_time: tuple[float | None, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            joint: {"samples": int(self.samples[j]), "share": float(self.share[j]),
                    "first_time": self.first_time[j], "last_time": self.last_time[j]}
            for j, joint in enumerate(self.joints)
        }  # fmt: skip


def saturation(saturated: np.ndarray, time: np.ndarray, joints: Sequence[str]) -> Saturation:
    """:class:`Saturation` of a record's ``saturated`` flags (N, n) at ``time`` (N,)."""
    flags = np.asarray(saturated, dtype=bool)
    first, last = [], []
    for j in range(flags.shape[1]):
        hits = np.flatnonzero(flags[:, j])
        first.append(float(time[hits[0]]) if hits.size else None)
        last.append(float(time[hits[-1]]) if hits.size else None)
    counts = flags.sum(axis=0)
    return Saturation(tuple(joints), counts, counts / max(len(flags), 1), tuple(first), tuple(last))

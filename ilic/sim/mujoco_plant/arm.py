"""The plant as MuJoCo builds it: the user's URDF compiled by MuJoCo, the plant's differences
applied with MuJoCo's own mechanisms, the experiment's surface as a plane geom touched by a
sphere (or the contact link's collision geometry), and that contact measured
(docs/mujoco_plant.md).

- inertia: each link's mass, centre of mass and rotational inertia set on its MuJoCo body,
  the plant's (:func:`ilic.sim.plant.changed_link_inertias`) where the plant changes them and
  the URDF's elsewhere, so that MuJoCo's M(q) is Pinocchio's for the same plant (checked at
  build, :data:`INERTIA_AGREEMENT`); a rotational inertia whose principal moments break the
  triangle inequality (a point mass given an inertia about one axis) is raised to the
  nearest one that holds it; the payload is a body of its own on its frame's link;
- joints: MuJoCo's ``damping`` (the viscous b), ``frictionloss`` (the Coulomb F_c: MuJoCo's
  dry friction, which sticks) and ``armature`` (the model's rotor inertia); the URDF's joint
  limits stay MuJoCo's hard limits;
- actuators: a motor per joint, ``ctrlrange`` at the effort limit where the plant saturates;
  the control delay is the controller's output queue (:mod:`ilic.sim.mujoco_plant.trial`);
- contact: one explicit contact pair per contact geom with the surface, nothing else collides;
  the normal in MuJoCo's direct form (negative ``solref`` = (−stiffness, −damping)) with a
  constant impedance d, set so that the realised stiffness and damping are the surface's
  k = stiffness / ((1 − d) Â) (Â the contact's inverse inertia at MuJoCo's reference pose,
  ``efc_diagApprox``), then measured by a probe
  (:class:`ilic.sim.mujoco_plant.surface.SurfaceProbe`);
  surface friction μ is the pair's, with MuJoCo's friction regularisation at a time constant
  of two MuJoCo steps (its stability limit).

Builds are cached per robot (weakly) and per plant, surface and timing (:class:`ArmRequest`),
so that the many :class:`~ilic.sim.setup.Setup` copies a learning run makes share one compiled
model.
"""

from __future__ import annotations

import json
import weakref
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from ilic.environments.compliant_surface import CompliantSurface
from ilic.environments.free_space import FreeSpace
from ilic.errors import MujocoError
from ilic.sim.engine import MujocoEngine
from ilic.sim.mujoco_plant.surface import (
    PROBE_DEPTHS,
    PROBE_PERIOD,
    PROBE_SAMPLES,
    SurfaceProbe,
    WorldPlane,
    probe_configurations,
    world_plane,
)
from ilic.sim.mujoco_plant.urdf import mujoco_urdf
from ilic.sim.plant import changed_link_inertias, link_inertia, payload_frame
from ilic.tasks.frame_pose import FramePose
from ilic.tasks.frame_position import FramePosition

if TYPE_CHECKING:
    import mujoco

    from ilic.environments.base import Environment
    from ilic.robot import RobotModel
    from ilic.sim.plant import PlantModel
    from ilic.tasks.base import TaskSpace

#: MuJoCo's M(q) and g(q) must equal Pinocchio's for the same plant to this share of their
#: largest entry, at the reference's start and middle; a larger gap means MuJoCo read the URDF
#: differently, and the build is refused.
INERTIA_AGREEMENT = 1e-6
#: MuJoCo's integrators by name.
_INTEGRATOR = {"Euler": 0, "RK4": 1, "implicit": 2, "implicitfast": 3}
#: MuJoCo's friction regularisation (docs/mujoco_plant.md, "Friction"): the ratio of the
#: friction rows' impedance to the normal's (``impratio``), which makes sliding saturate at
#: μ F_n within millimetres per second, and the time constant [s] of the friction rows'
#: reference (``solreffriction``), long so that the soft cone adds little normal force to a
#: sliding contact (2 μ v / ((1 − d) Â τ F_n) of it at sliding speed v).
FRICTION_IMPEDANCE_RATIO = 1000.0
FRICTION_TIME_CONSTANT = 5.0
#: The surface geom's name, and the payload body's.
SURFACE_GEOM = "ilic_surface"
PAYLOAD_BODY = "ilic_payload"


@dataclass(frozen=True, eq=False)
class MujocoArm:
    """A compiled MuJoCo plant and how ilic reads it: the MuJoCo address of each of ilic's
    joints (``qpos``, ``dof``, ``actuator``), the contact geoms and the body and Pinocchio
    frame that carry them, the surface (geom, world plane, probe) and the steps per sample."""

    model: mujoco.MjModel
    qpos: np.ndarray  # (n,) int
    dof: np.ndarray  # (n,) int
    actuator: np.ndarray  # (n,) int
    effort_limit: np.ndarray  # (n,) [N m or N], inf: none
    contact_frame: str
    contact_frame_id: int  # Pinocchio's
    contact_geoms: tuple[int, ...]
    surface_geom: int | None
    plane: WorldPlane | None
    probe: SurfaceProbe | None
    substeps: int
    notes: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> dict[str, Any]:
        """The build, for the history: contact, surface, probe, bounds applied."""
        return {
            "mujoco": _mujoco_version(),
            "contact_frame": self.contact_frame,
            "surface": None if self.plane is None else self.plane.describe(),
            "probe": None if self.probe is None else self.probe.describe(),
            "substeps": self.substeps,
            "timestep": float(self.model.opt.timestep),
            **self.notes,
        }


def _mujoco_version() -> str:
    import mujoco

    return mujoco.__version__


# -- the cache ------------------------------------------------------------------------------

_BUILDS: weakref.WeakKeyDictionary[RobotModel, dict[str, MujocoArm]] = weakref.WeakKeyDictionary()


@dataclass(frozen=True, eq=False)
class ArmRequest:
    """What a MuJoCo plant is built from (a :class:`~ilic.sim.setup.Setup`'s parts): the
    model, the plant, the task and its environment, the sample period ``dt`` [s] and the
    trial's substeps, and the references on the trial's grid, joint (N, n) and task (N, m)."""

    robot: RobotModel
    plant: PlantModel
    task: TaskSpace
    environment: Environment
    dt: float
    substeps: int
    joint_reference: np.ndarray
    task_reference: np.ndarray

    def key(self) -> str:
        """What identifies the build, for the cache."""
        reference = self.joint_reference
        return json.dumps(
            {
                "plant": self.plant.describe(),
                "environment": self.environment.describe(),
                "task": [self.task.label, list(self.task.axes)],
                "dt": self.dt,
                "substeps": self.substeps,
                "reference": reference[:: max(1, len(reference) // 64)].round(12).tolist(),
            },
            sort_keys=True,
            default=str,
        )


def mujoco_arm(request: ArmRequest) -> MujocoArm:
    """The MuJoCo plant of a setup whose plant runs on MuJoCo (:attr:`Setup.mujoco_arm`),
    built once per robot, plant, task, surface, reference and timing."""
    engine = request.plant.mujoco
    if engine is None:
        raise MujocoError("this setup's plant runs on ilic's engine, not on MuJoCo")
    key = request.key()
    builds = _BUILDS.setdefault(request.robot, {})
    if key not in builds:
        builds[key] = build_arm(request, engine)
    return builds[key]


# -- building ---------------------------------------------------------------------------------


def build_arm(request: ArmRequest, engine: MujocoEngine) -> MujocoArm:
    """Compile the requested plant in MuJoCo (module docstring) and measure its contact."""
    import mujoco

    robot, plant = request.robot, request.plant
    environment = request.environment
    _check_environment(environment)
    frame_name, frame_id = _contact_frame(robot, request.task, engine)
    link, placement = _anchor(robot, frame_id)
    link_mode = engine.contact_geometry == "link"
    prepared = mujoco_urdf(robot, collision_link=link if link_mode else None)
    try:
        spec = mujoco.MjSpec.from_string(prepared.text, assets=prepared.assets)
    except Exception as e:  # MuJoCo raises ValueError with its own message
        raise MujocoError(f"MuJoCo cannot read the URDF of robot {robot.name!r}: "
                          f"{_one_line(e)}") from e  # fmt: skip
    substeps = engine.substeps or request.substeps
    step = request.dt / substeps
    spec.option.timestep = step
    spec.option.integrator = _INTEGRATOR[engine.integrator]
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = FRICTION_IMPEDANCE_RATIO
    spec.option.gravity = np.array(robot.model.gravity.linear)
    notes: dict[str, Any] = {"bounds": {"mass": [], "inertia": []}}
    _set_inertias(spec, robot, plant, notes)
    _set_joints(spec, robot, plant)
    limits = _add_actuators(spec, robot, plant)
    for geom in spec.geoms:
        geom.contype, geom.conaffinity = 0, 0
    contact_names = _contact_geoms(spec, link, placement, engine, link_mode, frame_name)
    plane = None
    if isinstance(environment, CompliantSurface):
        reference = request.joint_reference
        picked = reference[:: max(1, len(reference) // 50)]
        plane = world_plane(request.task, environment, frame_id, picked)
        _add_surface(spec, plane, engine, link_mode, environment, contact_names, step)
    try:
        model = spec.compile()
    except Exception as e:
        raise MujocoError(f"MuJoCo cannot compile robot {robot.name!r}: {_one_line(e)}") from e
    names = robot.joint_names
    joints = []
    for name in names:
        index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if index < 0:
            raise MujocoError(f"MuJoCo's model of robot {robot.name!r} has no joint {name!r}")
        joints.append(index)
    qpos = np.array([model.jnt_qposadr[j] for j in joints])
    dof = np.array([model.jnt_dofadr[j] for j in joints])
    actuator = np.array(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"ilic_{n}") for n in names]
    )
    if model.nv != robot.nv:
        raise MujocoError(
            f"MuJoCo's model of robot {robot.name!r} has {model.nv} degrees of freedom, "
            f"Pinocchio's {robot.nv}"
        )
    geoms = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in contact_names)
    surface = (
        None if plane is None else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, SURFACE_GEOM)
    )
    arm = MujocoArm(model, qpos, dof, actuator, limits, frame_name, frame_id, geoms, surface,
                    plane, None, substeps, notes)  # fmt: skip
    notes["inertia_agreement"] = _check_inertia(arm, request)
    if plane is None:
        return arm
    probe = _calibrate_and_probe(arm, request, environment, engine)
    return MujocoArm(model, qpos, dof, actuator, limits, frame_name, frame_id, geoms, surface,
                     plane, probe, substeps, notes)  # fmt: skip


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split())


def _check_environment(environment: Any) -> None:
    if isinstance(environment, FreeSpace):
        return
    if not isinstance(environment, CompliantSurface):
        raise MujocoError(
            f"environment: the MuJoCo plant's surface is a plane geom, and a "
            f"{type(environment).__name__} is a formula; run it on ilic's engine (plant.engine "
            "= 'ilic')"
        )
    if environment.hunt_crossley or environment.exponent != 1.0:
        raise MujocoError(
            "environment: MuJoCo's contact is a linear spring-damper; a Hunt-Crossley or "
            "nonlinear surface (hunt_crossley, exponent != 1) has no MuJoCo equivalent: give its "
            "damping [N s/m] as a Kelvin-Voigt surface, or run it on ilic's engine"
        )
    if environment.mass != 0:
        raise MujocoError(
            "environment: a surface with inertia (mass > 0) moves with the tool, which MuJoCo's "
            "fixed plane geom cannot; run it on ilic's engine"
        )


def _contact_frame(robot: RobotModel, task: TaskSpace, engine: MujocoEngine) -> tuple[str, int]:
    """The contact frame's name and Pinocchio index (the engine's, the task's frame, or the
    frame farthest from the base)."""
    name = engine.contact_frame
    if name is None and isinstance(task, FramePosition | FramePose):
        name = task.frame
    if name is None:
        frames = robot.model.frames
        index = max(range(len(frames)), key=lambda i: (frames[i].parentJoint, i))
        name = frames[index].name
    if not robot.model.existFrame(name):
        raise MujocoError(
            f"plant.contact_frame {name!r} is not a frame of robot {robot.name!r}; frames: "
            f"{', '.join(robot.frame_names)}"
        )
    frame_id = int(robot.model.getFrameId(name))
    if robot.model.frames[frame_id].parentJoint == 0:
        raise MujocoError(f"plant.contact_frame {name!r} is fixed to the world: it cannot press")
    if isinstance(task, FramePosition | FramePose):
        task_joint = robot.model.frames[task.frame_id].parentJoint
        if robot.model.frames[frame_id].parentJoint != task_joint:
            raise MujocoError(
                f"plant.contact_frame {name!r} is not on the body of the task frame "
                f"{task.frame!r}: a sensor at the task frame would not read its contact"
            )
    return name, frame_id


def _anchor(robot: RobotModel, frame_id: int) -> tuple[str, pin.SE3]:
    """The URDF link (a MuJoCo body) that carries a Pinocchio frame, and the frame's placement
    in that link: the frame itself if it is a link, else a link on the same joint."""
    model, data = robot.model, robot.data
    frame = model.frames[frame_id]
    if frame.type == pin.FrameType.BODY:
        return frame.name, pin.SE3.Identity()
    links = [i for i, f in enumerate(model.frames)
             if f.type == pin.FrameType.BODY and f.parentJoint == frame.parentJoint]  # fmt: skip
    children = [i for i in links if model.frames[i].parentFrame == frame_id]
    link = (children or links)[0]
    pin.framesForwardKinematics(model, data, robot.neutral())
    return model.frames[link].name, data.oMf[link].actInv(data.oMf[frame_id])


def _quaternion(rotation: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) of a rotation matrix."""
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    return np.array([w, x, y, z])


def _balanced(inertia: np.ndarray) -> tuple[np.ndarray, bool]:
    """The rotational inertia nearest ``inertia`` whose principal moments satisfy the triangle
    inequality (I₁ + I₂ ≥ I₃), raising the two smaller ones equally; and whether it changed."""
    moments, axes = np.linalg.eigh(0.5 * (inertia + inertia.T))
    moments = np.maximum(moments, 0.0)
    short = moments[2] - moments[0] - moments[1]
    if short <= 1e-12 * max(moments[2], 1e-300):
        return inertia, False
    moments[:2] += 0.5 * short
    return axes @ np.diag(moments) @ axes.T, True


def _full_inertia(inertia: np.ndarray) -> list[float]:
    """MuJoCo's ``fullinertia`` (ixx, iyy, izz, ixy, ixz, iyz)."""
    i = inertia
    return [i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]]


def _set_body_inertia(body: Any, inertia: pin.Inertia, notes: dict[str, Any], name: str) -> None:
    rotational, changed = _balanced(np.array(inertia.inertia))
    if changed:
        notes["bounds"]["inertia"].append(
            {
                "body": name,
                "given": np.diag(inertia.inertia).tolist(),
                "used": np.diag(rotational).tolist(),
            }  # fmt: skip
        )
    body.mass = float(inertia.mass)
    body.ipos = np.array(inertia.lever)
    body.iquat = np.array([1.0, 0.0, 0.0, 0.0])
    body.fullinertia = np.array(_full_inertia(rotational))
    body.explicitinertial = True


def _set_inertias(spec: Any, robot: RobotModel, plant: Any, notes: dict[str, Any]) -> None:
    """Every moving link's inertia (the plant's where it changes it) and the payload body."""
    differences = plant.spec.inertia if plant.spec is not None else None
    changed = {}
    if differences is not None:
        changed = {entry.link: inertia
                   for entry, _, inertia in changed_link_inertias(robot, differences)}  # fmt: skip
    for link in robot.link_names:
        body = spec.body(link)
        if body is None:
            raise MujocoError(f"MuJoCo's model of robot {robot.name!r} has no body {link!r}")
        inertia = changed.get(link)
        if inertia is None:
            inertia = link_inertia(robot.model, link)[2]
        if inertia.mass <= 0:
            notes["bounds"]["mass"].append(link)
            continue
        _set_body_inertia(body, inertia, notes, link)
    payload = None if differences is None else differences.payload
    if payload is None or payload.mass == 0:
        return
    payload_frame(robot, payload)  # the frame exists and moves
    anchor, placement = _anchor(robot, int(robot.model.getFrameId(payload.frame)))
    holder = spec.body(anchor).add_body(
        name=PAYLOAD_BODY, pos=np.array(placement.translation),
        quat=_quaternion(placement.rotation),
    )  # fmt: skip
    _set_body_inertia(holder, payload.body(), notes, PAYLOAD_BODY)


def _set_joints(spec: Any, robot: RobotModel, plant: Any) -> None:
    """MuJoCo's joint damping, frictionloss and armature from the plant and the model."""
    armature = np.array(robot.model.armature)
    for j, name in enumerate(robot.joint_names):
        joint = spec.joint(name)
        if joint is None:
            raise MujocoError(f"MuJoCo's model of robot {robot.name!r} has no joint {name!r}")
        joint.damping = np.array([float(plant.viscous[j]), 0.0, 0.0])  # linear, no polynomial
        joint.frictionloss = float(plant.coulomb[j])
        joint.armature = float(armature[j])


def _add_actuators(spec: Any, robot: RobotModel, plant: Any) -> np.ndarray:
    """A motor per joint (gear 1), ctrlrange at the plant's effort limit where it has one."""
    import mujoco

    limits = np.array(plant.effort_limit, dtype=float)
    for j, name in enumerate(robot.joint_names):
        actuator = spec.add_actuator(name=f"ilic_{name}", target=name,
                                     trntype=mujoco.mjtTrn.mjTRN_JOINT)  # fmt: skip
        if np.isfinite(limits[j]):
            actuator.ctrllimited = True
            actuator.ctrlrange = np.array([-limits[j], limits[j]])
    return limits


def _contact_geoms(
    spec: Any, link: str, placement: pin.SE3, engine: MujocoEngine, link_mode: bool, frame: str
) -> list[str]:
    """Names of the geoms that touch the surface: a sphere at the contact frame, or the
    contact link's collision geoms (MujocoError where it has none)."""
    import mujoco

    body = spec.body(link)
    if not link_mode:
        sphere = body.add_geom(
            name="ilic_contact_sphere", type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=np.array([engine.contact_radius, 0.0, 0.0]),
            pos=np.array(placement.translation), mass=0.0,
        )  # fmt: skip
        sphere.contype, sphere.conaffinity = 0, 0
        return ["ilic_contact_sphere"]
    names = []
    for k, geom in enumerate(body.geoms):
        geom.name = f"ilic_contact_{k}"
        names.append(geom.name)
    if not names:
        raise MujocoError(
            f"plant.contact_geometry 'link': link {link!r} (of contact frame {frame!r}) has no "
            "collision geometry in the URDF; declare a sphere instead (plant.contact_geometry = "
            "'sphere', plant.contact_radius)"
        )
    return names


def _add_surface(
    spec: Any,
    plane: WorldPlane,
    engine: MujocoEngine,
    link_mode: bool,
    environment: CompliantSurface,
    contacts: list[str],
    step: float,
) -> None:
    """The plane geom and one contact pair per contact geom (solref set by the calibration)."""
    import mujoco

    height = plane.height - (0.0 if link_mode else engine.contact_radius)
    rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), plane.normal).matrix()
    spec.worldbody.add_geom(
        name=SURFACE_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=np.array([0.0, 0.0, 1.0]),
        pos=height * plane.normal, quat=_quaternion(rotation), contype=0, conaffinity=0,
    )  # fmt: skip
    mu = float(environment.friction)
    d = engine.impedance
    for name in contacts:
        pair = spec.add_pair(geomname1=SURFACE_GEOM, geomname2=name)
        pair.condim = 3 if mu > 0 else 1
        pair.friction = np.array([mu, mu, 0.0, 0.0, 0.0])
        pair.solimp = np.array([d, d, 0.001, 0.5, 2.0])
        pair.solref = np.array([-1.0, -0.0])  # set by _calibrate_and_probe
        pair.solreffriction = np.array([FRICTION_TIME_CONSTANT, 1.0])


# -- checks and measurements -------------------------------------------------------------------


def set_state(arm: MujocoArm, data: Any, q: np.ndarray, v: np.ndarray, a: np.ndarray | None = None
              ) -> None:  # fmt: skip
    """Write ilic's (q, q̇[, q̈]) into MuJoCo's data."""
    data.qpos[arm.qpos] = q
    data.qvel[arm.dof] = v
    if a is not None:
        data.qacc[arm.dof] = a


def _check_inertia(arm: MujocoArm, request: ArmRequest) -> float:
    """MuJoCo's M(q) and g(q) against Pinocchio's plant at two reference configurations; the
    largest relative gap, or MujocoError above :data:`INERTIA_AGREEMENT`."""
    import mujoco

    model, plant = arm.model, request.plant.model
    data, pin_data = mujoco.MjData(model), plant.createData()
    reference = request.joint_reference
    worst = 0.0
    zero = np.zeros(model.nv)
    for q in (reference[0], reference[len(reference) // 2]):
        set_state(arm, data, q, zero)
        mujoco.mj_forward(model, data)
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, full)
        mass_mujoco = full[np.ix_(arm.dof, arm.dof)]
        mass_pinocchio = pin.crba(plant, pin_data, q)
        mass_pinocchio = np.triu(mass_pinocchio) + np.triu(mass_pinocchio, 1).T
        gravity_mujoco = data.qfrc_bias[arm.dof]
        gravity_pinocchio = pin.computeGeneralizedGravity(plant, pin_data, q)
        scale = max(np.abs(mass_pinocchio).max(), 1e-12)
        gap_mass = np.abs(mass_mujoco - mass_pinocchio).max() / scale
        scale_g = max(np.abs(gravity_pinocchio).max(), 1e-9 * scale)
        gap_gravity = np.abs(gravity_mujoco - gravity_pinocchio).max() / scale_g
        worst = max(worst, float(gap_mass), float(gap_gravity))
    if worst > INERTIA_AGREEMENT:
        raise MujocoError(
            f"MuJoCo's model of robot {request.robot.name!r} differs from Pinocchio's: M(q) or "
            f"g(q) off by {worst:.3g} of their largest entry (tolerance {INERTIA_AGREEMENT:g}); "
            "MuJoCo reads this URDF differently (docs/mujoco_plant.md)"
        )
    return worst


def _surface_distance(arm: MujocoArm, data: Any) -> float:
    """The smallest signed distance [m] between the contact geoms and the surface."""
    import mujoco

    return min(
        mujoco.mj_geomDistance(arm.model, data, arm.surface_geom, geom, 1.0, None)
        for geom in arm.contact_geoms
    )


def normal_force(arm: MujocoArm, data: Any) -> tuple[float, float, int]:
    """The total normal force [N] of the contacts between the contact geoms and the surface,
    their mean penetration rate ḋ [m/s] (MuJoCo's constraint velocity of the normal rows,
    which is positive apart) and the number of contacts."""
    import mujoco

    total, rate, count = 0.0, 0.0, 0
    wrench = np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        if arm.surface_geom not in contact.geom:
            continue
        mujoco.mj_contactForce(arm.model, data, i, wrench)
        total += wrench[0]
        rate -= data.efc_vel[contact.efc_address]
        count += 1
    return total, rate / max(count, 1), count


def _calibrate_and_probe(
    arm: MujocoArm, request: ArmRequest, environment: CompliantSurface, engine: MujocoEngine
) -> SurfaceProbe:
    """Set the pairs' solref for the surface's k and c from MuJoCo's Â, then measure."""
    import mujoco

    model = arm.model
    samples, deepest = probe_configurations(environment, request.task_reference)
    q = request.joint_reference[samples[0]]
    data = mujoco.MjData(model)
    path = _press(arm, request.robot, data, q, deepest)
    set_state(arm, data, path[0][len(path[0]) // 2], np.zeros(model.nv))
    mujoco.mj_forward(model, data)
    rows = [data.contact[i].efc_address for i in range(data.ncon)
            if arm.surface_geom in data.contact[i].geom]  # fmt: skip
    if not rows:
        raise MujocoError(
            f"the contact geometry of frame {arm.contact_frame!r} does not touch the surface "
            "where the reference presses into it"
        )
    inverse_inertia = float(data.efc_diagA[rows[0]])
    # each contact (a mesh on a plane makes several) pushes with its share of the stiffness
    scale = (1.0 - engine.impedance) * inverse_inertia / len(rows)
    model.pair_solref[:, 0] = -environment.stiffness * scale
    model.pair_solref[:, 1] = -environment.damping * scale
    fits = [_fit(arm, request, data, request.joint_reference[i], deepest) for i in samples]
    fits_array = np.array([f[:4] for f in fits])
    stiffness, damping, mass, offset = fits_array.mean(axis=0)
    spread = float(np.abs(fits_array[:, 0] / stiffness - 1).max())
    residual = float(max(f[4] for f in fits))
    return SurfaceProbe(
        float(stiffness), float(max(damping, 0.0)), float(max(mass, 0.0)), float(offset),
        spread, residual, len(fits), tuple(tuple(f[:3]) for f in fits),
    )  # fmt: skip


def _press(
    arm: MujocoArm, robot: RobotModel, data: Any, q_center: np.ndarray, deepest: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The probe's prescribed press at a configuration: q, q̇, q̈ (samples, n) moving the
    contact frame along the surface's normal so that the penetration runs a sine over
    :data:`PROBE_DEPTHS` of ``deepest``, and the time step."""
    import mujoco

    plane = arm.plane
    assert plane is not None
    model, pin_data = robot.model, robot.data
    pin.computeJointJacobians(model, pin_data, q_center)
    pin.updateFramePlacements(model, pin_data)
    jacobian = pin.getFrameJacobian(model, pin_data, arm.contact_frame_id,
                                    pin.LOCAL_WORLD_ALIGNED)[:3]  # fmt: skip
    direction = np.linalg.pinv(jacobian) @ plane.normal  # joint motion per metre along n_w
    set_state(arm, data, q_center, np.zeros(arm.model.nv))
    mujoco.mj_kinematics(arm.model, data)
    start = _surface_distance(arm, data)  # signed distance at q_center
    low, high = PROBE_DEPTHS
    middle, amplitude = 0.5 * (low + high) * deepest, 0.5 * (high - low) * deepest
    time = np.linspace(0.0, PROBE_PERIOD, PROBE_SAMPLES)
    omega = 2 * np.pi / PROBE_PERIOD
    depth = middle + amplitude * np.sin(omega * time)
    rate = amplitude * omega * np.cos(omega * time)
    curvature = -amplitude * omega**2 * np.sin(omega * time)
    shift = -depth - start  # along n_w: the distance goes from `start` to −depth
    q = q_center + shift[:, None] * direction
    v = -rate[:, None] * direction
    a = -curvature[:, None] * direction
    return q, v, a, time


def _fit(
    arm: MujocoArm, request: ArmRequest, data: Any, q_center: np.ndarray, deepest: float
) -> tuple[float, float, float, float, float]:
    """(k, c, m_E, offset, relative residual) at one configuration: F_n regressed on the
    penetration, its rate (MuJoCo's) and its acceleration (the rate's central differences)
    along the probe's press; the offset where the penetration extrapolates to zero, in the
    task coordinate along the surface's normal."""
    import mujoco

    q, v, a, time = _press(arm, request.robot, data, q_center, deepest)
    model = arm.model
    force, penetration, rate, along = (np.empty(len(time)) for _ in range(4))
    environment = request.environment
    for i in range(len(time)):
        set_state(arm, data, q[i], v[i], a[i])
        mujoco.mj_inverse(model, data)
        force[i], rate[i], count = normal_force(arm, data)
        if count == 0:
            raise MujocoError(
                f"the contact geometry of frame {arm.contact_frame!r} leaves the surface during "
                "the probe's press"
            )
        penetration[i] = -_surface_distance(arm, data)
        along[i] = request.task.position(q[i]) @ environment.normal  # type: ignore[union-attr]
    acceleration = np.gradient(rate, time[1] - time[0])
    inner = slice(3, -3)
    design = np.column_stack([penetration, rate, acceleration])[inner]
    coefficients, *_ = np.linalg.lstsq(design, force[inner], rcond=None)
    residual = force[inner] - design @ coefficients
    relative = float(np.sqrt(np.mean(residual**2)) / max(np.sqrt(np.mean(force[inner] ** 2)),
                                                          1e-300))  # fmt: skip
    # penetration = β (offset − n·X): where it reaches zero along the task's normal
    slope, intercept = np.polyfit(along, penetration, 1)
    offset = -intercept / slope
    stiffness, damping, mass = (float(c) for c in coefficients)
    if not stiffness > 0:
        raise MujocoError(f"the probe measured a contact stiffness of {stiffness:.4g} N/m")
    return stiffness, damping, mass, float(offset), relative

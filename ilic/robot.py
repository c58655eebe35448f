"""RobotModel: a fixed-base URDF arm in Pinocchio, with the joint-space dynamics of eq. 2.

``M(q) q̈ + V(q, q̇) = u + f`` where V gathers Coriolis, centrifugal and gravity
torques and f = Jᵀ F is the external force in joint space (eq. 5).

A URDF ``continuous`` joint is loaded as a revolute joint with unbounded limits: its
coordinate is the angle an encoder reports, not Pinocchio's (cos θ, sin θ) pair, so
nq = nv on every arm; M(q) and V(q, q̇) are the same functions of the angle
(docs/continuous_joints.md). Arms that cannot be modelled as independent joints on a fixed
base — a floating base, an unlocked mimic joint, a joint that moves no mass — are refused
with what to do instead.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ElementTree
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic.errors import (
    InputError,
    JointNotFoundError,
    RobotNotFoundError,
    UnsupportedRobotError,
    UrdfError,
)
from ilic.urdf_check import UrdfReport, check_urdf, pinned_visual_urdf

#: Robots shipped with ilic, by name → URDF path inside the ``ilic.robots`` package.
BUNDLED_ROBOTS: dict[str, str] = {"tt3000": "tt3000/tt3000.urdf"}


def bundled_urdf(name: str) -> Path:
    """Path of a URDF shipped with ilic (see :data:`BUNDLED_ROBOTS`).

    Installed, the top-level ``robots/`` folder is the package ``ilic.robots``; in a
    source checkout imported in place (``python -m pytest`` at the root) it is beside
    the ``ilic/`` folder.
    """
    try:
        folder = Path(str(resources.files("ilic.robots")))
    except ModuleNotFoundError:
        folder = Path(__file__).resolve().parent.parent / "robots"
    return folder / BUNDLED_ROBOTS[name]


def example_robot_names() -> list[str]:
    """Names of the fixed-base robots that example-robot-data can load."""
    from example_robot_data import robots_loader

    return sorted(
        name
        for name, loader in robots_loader.ROBOTS.items()
        if getattr(loader, "urdf_filename", "") and not getattr(loader, "free_flyer", False)
    )


def _floating_example_robots() -> list[str]:
    """example-robot-data names that its loaders put on a free-flyer (floating base)."""
    from example_robot_data import robots_loader

    return sorted(
        name
        for name, loader in robots_loader.ROBOTS.items()
        if getattr(loader, "urdf_filename", "") and getattr(loader, "free_flyer", False)
    )


def _example_robot_urdf(name: str) -> tuple[Path, list[str]]:
    """URDF path and package directories of an example-robot-data robot."""
    from example_robot_data import getModelPath, robots_loader

    loader = robots_loader.ROBOTS[name]
    subpath = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    model_path = getModelPath(subpath)
    return (Path(model_path) / subpath).resolve(), [
        os.path.normpath(os.path.join(model_path, "../.."))
    ]


def _example_robot_srdf(name: str) -> Path | None:
    """The SRDF of an example-robot-data robot (its named postures), if it has one."""
    from example_robot_data import getModelPath, robots_loader

    loader = robots_loader.ROBOTS[name]
    if not getattr(loader, "srdf_filename", ""):
        return None
    subpath = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    srdf = Path(getModelPath(subpath)) / loader.path / loader.srdf_subpath / loader.srdf_filename
    return srdf.resolve() if srdf.is_file() else None


def _srdf_postures(path: Path | None) -> dict[str, dict[str, float]]:
    """Named postures (``<group_state>``) of an SRDF: name → {joint: value}."""
    if path is None:
        return {}
    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError):
        return {}
    postures: dict[str, dict[str, float]] = {}
    for state in root.iter("group_state"):
        values = postures.setdefault(state.get("name", ""), {})
        for joint in state.iter("joint"):
            try:
                values[joint.get("name", "")] = float(joint.get("value", "nan"))
            except ValueError:
                continue
    return {name: values for name, values in postures.items() if name}


@dataclass(frozen=True)
class _ArmUrdf:
    """A URDF as ilic loads it: continuous joints rewritten as revolute ones."""

    xml: str  # the URDF text Pinocchio builds the model from
    continuous: tuple[str, ...]  # joints that were ``continuous`` (unbounded angles)
    mimic: dict[str, str]  # joint → the joint it mimics
    floating: tuple[str, ...]  # ``floating`` or ``planar`` joints


def _arm_urdf(path: Path) -> _ArmUrdf:
    """Read a (checked) URDF and turn each ``continuous`` joint into a revolute joint whose
    coordinate is the angle (docs/continuous_joints.md); the limits are set unbounded after
    Pinocchio builds the model."""
    tree = ElementTree.parse(path)
    continuous, mimic, floating = [], {}, []
    for joint in tree.getroot().findall("joint"):
        name, kind = joint.get("name", ""), joint.get("type", "")
        if kind in ("floating", "planar"):
            floating.append(name)
        element = joint.find("mimic")
        if element is not None and kind != "fixed":
            mimic[name] = element.get("joint", "")
        if kind != "continuous":
            continue
        continuous.append(name)
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ElementTree.SubElement(joint, "limit")
        limit.set("lower", "-1")  # placeholders: unbounded once the model is built
        limit.set("upper", "1")
        limit.set("effort", limit.get("effort", "0"))
        limit.set("velocity", limit.get("velocity", "0"))
    text = ElementTree.tostring(tree.getroot(), encoding="unicode")
    return _ArmUrdf(text, tuple(continuous), mimic, tuple(floating))


def _build_model(arm: _ArmUrdf, path: Path) -> pin.Model:
    """Pinocchio's model of an arm URDF, continuous joints unbounded."""
    try:
        model = pin.buildModelFromXML(arm.xml)
    except (RuntimeError, ValueError) as e:
        raise UrdfError(f"Pinocchio cannot build a model from {path}: {e}") from e
    for name in arm.continuous:
        index = model.joints[model.getJointId(name)].idx_q
        model.lowerPositionLimit[index] = -np.inf
        model.upperPositionLimit[index] = np.inf
    return model


class RobotModel:
    """A fixed-base arm: Pinocchio model and data, with eq. 2's M(q), V(q, q̇), g(q).

    Build it with :func:`load_robot`. All joints are revolute or prismatic
    (nq = nv; a URDF ``continuous`` joint is a revolute one with unbounded limits, listed in
    ``continuous_joints``); configurations are in [rad] or [m], torques in [N m] or [N].
    ``postures`` are the named configurations of the robot's SRDF (example-robot-data).
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        name: str,
        urdf_path: Path | None = None,
        package_dirs: Sequence[str] = (),
        locked_joints: Mapping[str, float] | None = None,
        report: UrdfReport | None = None,
        continuous_joints: Sequence[str] = (),
        postures: Mapping[str, np.ndarray] | None = None,
        urdf_text: str | None = None,
    ) -> None:
        if model.nq != model.nv:
            raise UnsupportedRobotError(
                f"robot {name!r} has nq = {model.nq} != nv = {model.nv}: ilic handles "
                "revolute and prismatic joints (load_robot turns a URDF's continuous joints "
                "into unbounded revolute ones); spherical, planar and free joints are not arms' "
                "joints"
            )
        if model.nv == 0:
            raise UrdfError(f"robot {name!r} has no movable joint")
        self.model = model
        self.data = model.createData()
        self.name = name
        self.urdf_path = urdf_path
        self.package_dirs = list(package_dirs)
        self.locked_joints: dict[str, float] = dict(locked_joints or {})
        self.report = report
        self.continuous_joints = tuple(continuous_joints)
        self.postures = {k: np.array(v, dtype=float) for k, v in (postures or {}).items()}
        self._urdf_text = urdf_text

    # -- sizes and names -------------------------------------------------
    @property
    def nq(self) -> int:
        """Number of configuration coordinates."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Number of velocity coordinates (= nq)."""
        return int(self.model.nv)

    @property
    def joint_names(self) -> list[str]:
        """Names of the movable joints, in the order of q."""
        return list(self.model.names)[1:]

    @property
    def frame_names(self) -> list[str]:
        """Names of every Pinocchio frame (links, joints, fixed frames)."""
        return [frame.name for frame in self.model.frames]

    @property
    def lower_limits(self) -> np.ndarray:
        """Lower joint limits [rad or m]."""
        return np.array(self.model.lowerPositionLimit)

    @property
    def upper_limits(self) -> np.ndarray:
        """Upper joint limits [rad or m]."""
        return np.array(self.model.upperPositionLimit)

    def far_outside_range(self, q: np.ndarray) -> tuple[int, int] | None:
        """The first (sample, joint) of ``q`` (N, nv) more than the joint's range beyond one of
        its limits (the wrong file or units, not a margin), or None; joints without a finite
        range (continuous ones) are not checked."""
        lower, upper = self.lower_limits, self.upper_limits
        span = upper - lower
        bounded = np.isfinite(span) & (span > 0) & (span < 1e6)
        with np.errstate(invalid="ignore"):
            outside = ((q < lower - span) | (q > upper + span)) & bounded
        if not outside.any():
            return None
        i, j = np.argwhere(outside)[0]
        return int(i), int(j)

    @property
    def effort_limits(self) -> np.ndarray:
        """The URDF's ``<limit effort>`` per joint [N m or N] (inf where none is given)."""
        limits = np.array(self.model.effortLimit, dtype=float)
        return np.where(limits > 0, limits, np.inf)

    @property
    def joint_friction(self) -> np.ndarray:
        """The URDF's ``<dynamics friction>`` per joint: Coulomb friction [N m or N] (0 where
        none is given). Pinocchio's dynamics ignore it; :class:`ilic.sim.plant.Plant` uses it."""
        return np.array(self.model.friction, dtype=float)

    @property
    def joint_damping(self) -> np.ndarray:
        """The URDF's ``<dynamics damping>`` per joint: viscous friction [N m s/rad or N s/m]
        (0 where none is given); ignored by Pinocchio's dynamics like :attr:`joint_friction`."""
        return np.array(self.model.damping, dtype=float)

    @property
    def link_names(self) -> list[str]:
        """Names of the links that move (Pinocchio's body frames on a joint)."""
        return [
            frame.name
            for frame in self.model.frames
            if frame.type == pin.FrameType.BODY and frame.parentJoint > 0
        ]

    def neutral(self) -> np.ndarray:
        """Pinocchio's neutral configuration."""
        return np.array(pin.neutral(self.model))

    def posture(self, name: str) -> np.ndarray:
        """A named configuration: ``neutral`` or one of the SRDF's ``postures``."""
        if name == "neutral":
            return self.neutral()
        if name not in self.postures:
            known = ", ".join(["neutral", *self.postures])
            raise InputError(f"robot {self.name!r} has no posture {name!r}; postures: {known}")
        return self.postures[name].copy()

    def frame_positions(self, q: ArrayLike | None = None) -> np.ndarray:
        """World position [m] of every frame (rows in the order of :attr:`frame_names`) at
        ``q`` (default: the neutral configuration), shape (frames, 3)."""
        q = self.neutral() if q is None else self.configuration(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        return np.array([placement.translation for placement in self.data.oMf])

    def frame_id(self, frame: str) -> int:
        """Index of a frame, or FrameNotFoundError listing the frames."""
        from ilic.errors import FrameNotFoundError

        if not self.model.existFrame(frame):
            raise FrameNotFoundError(
                f"robot {self.name!r} has no frame {frame!r}; frames: {', '.join(self.frame_names)}"
            )
        return int(self.model.getFrameId(frame))

    # -- dynamics (eq. 2) ------------------------------------------------
    def configuration(self, q: ArrayLike, name: str = "q") -> np.ndarray:
        """``q`` checked: finite, shape (nq,)."""
        return check.vector(q, self.nq, name)

    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """Joint-space inertia M(q) of eq. 2 (rotor inertia ``armature`` included)."""
        q = self.configuration(q)
        mass = pin.crba(self.model, self.data, q)
        return np.triu(mass) + np.triu(mass, 1).T

    def nonlinear_effects(self, q: ArrayLike, v: ArrayLike) -> np.ndarray:
        """V(q, q̇) of eq. 2: Coriolis, centrifugal and gravity torques."""
        q = self.configuration(q)
        v = check.vector(v, self.nv, "v")
        return np.array(pin.nonLinearEffects(self.model, self.data, q, v))

    def gravity(self, q: ArrayLike) -> np.ndarray:
        """Gravity torques g(q) (the part of V that does not depend on q̇)."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, self.configuration(q)))

    def inverse_dynamics(self, q: ArrayLike, v: ArrayLike, a: ArrayLike) -> np.ndarray:
        """Joint torques M(q) q̈ + V(q, q̇) (Pinocchio's RNEA)."""
        q = self.configuration(q)
        v = check.vector(v, self.nv, "v")
        a = check.vector(a, self.nv, "a")
        return np.array(pin.rnea(self.model, self.data, q, v, a))

    def forward_dynamics(
        self, q: ArrayLike, v: ArrayLike, tau: ArrayLike, f_ext: ArrayLike | None = None
    ) -> np.ndarray:
        """Joint accelerations q̈ = M⁻¹(u + f − V) of eq. 2 (Pinocchio's ABA).

        ``f_ext`` is the external force in joint space, f = Jᵀ F (eq. 5) [N m or N].
        """
        q = self.configuration(q)
        v = check.vector(v, self.nv, "v")
        torque = check.vector(tau, self.nv, "tau")
        if f_ext is not None:
            torque = torque + check.vector(f_ext, self.nv, "f_ext")
        return np.array(pin.aba(self.model, self.data, q, v, torque))

    # -- geometry for drawing ----------------------------------------------
    @cached_property
    def visual_model(self) -> pin.GeometryModel:
        """Visual geometry from the URDF (loaded on first use; only meshes that
        :func:`ilic.urdf_check.pinned_visual_urdf` accepts are read)."""
        if self.urdf_path is None:
            raise UrdfError(f"robot {self.name!r} was not loaded from a URDF: no visual geometry")
        full = (
            pin.buildModelFromXML(self._urdf_text)
            if self._urdf_text is not None
            else pin.buildModelFromUrdf(str(self.urdf_path))
        )
        pinned = pinned_visual_urdf(self.urdf_path, self.package_dirs)  # checked, absolute
        try:
            visual = pin.buildGeomFromUrdfString(full, pinned, pin.GeometryType.VISUAL)
        except (ValueError, RuntimeError) as e:  # a mesh the loader cannot read
            reason = str(e).partition("message: ")[2] or str(e)  # coal's, without its hint
            lines = [line.strip(" ;") for line in reason.splitlines()]
            reason = "; ".join(x for x in lines if x and not x.startswith("Hint:"))
            raise UrdfError(f"robot {self.name!r}: cannot load its visual meshes: {reason}") from e
        if not self.locked_joints:
            return visual
        locked_ids, q_locked = _locked_joint_ids(full, self.locked_joints, self.name)
        _, (visual,) = pin.buildReducedModel(full, [visual], locked_ids, q_locked)
        return visual

    def __repr__(self) -> str:
        return f"RobotModel({self.name!r}, nq={self.nq}, joints={self.joint_names})"


def _locked_joint_ids(
    model: pin.Model, locked: Mapping[str, float], robot: str
) -> tuple[list[int], np.ndarray]:
    """Joint indices to lock, and the full configuration they are locked at."""
    q_locked = np.array(pin.neutral(model))
    ids = []
    movable = list(model.names)[1:]
    for joint, value in locked.items():
        if not model.existJointName(joint):
            raise JointNotFoundError(
                f"locked_joints: robot {robot!r} has no joint {joint!r} to lock; joints: "
                f"{', '.join(movable)}"
            )
        joint_id = int(model.getJointId(joint))
        if model.joints[joint_id].nq != 1:
            raise InputError(f"joint {joint!r} of robot {robot!r} has nq != 1 and cannot be locked")
        q_locked[model.joints[joint_id].idx_q] = float(
            check.finite_array(value, f"locked_joints[{joint!r}]")
        )
        ids.append(joint_id)
    return ids, q_locked


def load_robot(
    name_or_path: str | os.PathLike,
    *,
    locked_joints: Sequence[str] | Mapping[str, float] = (),
    package_dirs: Sequence[str | os.PathLike] = (),
    armature: ArrayLike | None = None,
) -> RobotModel:
    """Load a fixed-base arm into Pinocchio.

    ``name_or_path`` is ``"tt3000"`` (bundled, Section 5), an example-robot-data
    name (``"panda"``, ``"ur5"``, ...) or the path of a URDF file. The file is
    checked first (:func:`ilic.urdf_check.check_urdf`) so that a bad file gets
    an error that names the link or joint at fault.

    ``locked_joints`` lists joints to remove (held at their neutral value, or at
    the value given in a mapping), e.g. the Panda's fingers.
    ``armature`` [kg m² or kg] is rotor inertia added to the diagonal of M(q).

    A ``continuous`` joint becomes a revolute joint with unbounded limits (the module
    docstring). UnsupportedRobotError says why and what to do for a floating base, a mimic
    joint that is not locked, or (UrdfError) a joint that moves no mass.
    """
    if not isinstance(name_or_path, str | os.PathLike):
        raise InputError(
            f"name_or_path: load_robot takes a robot name or a URDF path, got "
            f"{type(name_or_path).__name__} {name_or_path!r}"
        )
    text = os.fspath(name_or_path)
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if not text.strip() or "\0" in text:
        raise InputError(f"name_or_path: load_robot takes a robot name or a URDF path, got "
                         f"{text!r}")  # fmt: skip
    if (
        "<" in text
        or "\n" in text
        or len(text) > 4096
        or any(len(part) > 255 for part in Path(text).parts)
    ):
        shown = text.strip()[:40] + ("..." if len(text.strip()) > 40 else "")
        raise InputError(
            f"name_or_path: load_robot takes a robot name or the path of a URDF file, not the "
            f"URDF's text or a name longer than a file name can be ({shown!r}); write the text "
            "to a .urdf file and pass its path"
        )
    name_or_path = text
    locked = check.names_or_mapping(locked_joints, "locked_joints")
    if (
        isinstance(package_dirs, str | bytes)
        or not isinstance(package_dirs, Sequence)
        or not all(isinstance(d, str | os.PathLike) for d in package_dirs)
    ):
        raise InputError(f"package_dirs must be a list of folders, got {package_dirs!r}")
    name, path, dirs, srdf = _resolve(name_or_path)
    dirs = [*dirs, *(str(d) for d in package_dirs)]
    report = check_urdf(path, package_dirs=dirs, fixed_joints=list(locked))
    arm = _arm_urdf(path)
    model = _build_model(arm, path)
    postures = _srdf_postures(srdf)
    locked_ids, q_locked = _locked_joint_ids(model, locked, name)
    _check_arm(arm, locked, name)
    if locked:
        kept = [n for n in list(model.names)[1:] if n not in locked]
        model = pin.buildReducedModel(model, locked_ids, q_locked)
    else:
        kept = list(model.names)[1:]
    configurations = {
        posture: np.array([values.get(joint, 0.0) for joint in kept])
        for posture, values in postures.items()
        if any(joint in values for joint in kept)
    }
    robot = RobotModel(
        model, name=name, urdf_path=path, package_dirs=dirs, locked_joints=locked, report=report,
        continuous_joints=[j for j in arm.continuous if j not in locked],
        postures=configurations, urdf_text=arm.xml,
    )  # fmt: skip
    _check_mass_matrix(robot)
    if armature is not None:
        robot.model.armature = check.vector(armature, robot.nv, "armature")
        if np.any(robot.model.armature < 0):
            raise InputError(f"armature must be >= 0, got {robot.model.armature.tolist()}")
    return robot


def _check_arm(arm: _ArmUrdf, locked: Mapping[str, float], robot: str) -> None:
    """Refuse what ilic cannot model: a floating base, an unlocked mimic joint."""
    if arm.floating:
        raise UnsupportedRobotError(
            f"robot {robot!r} has a floating or planar joint ({', '.join(arm.floating)}): ilic "
            "needs a fixed-base arm; give a URDF whose root link is bolted to the world"
        )
    unlocked = {j: parent for j, parent in arm.mimic.items() if j not in locked}
    if unlocked:
        pairs = ", ".join(f"{j} mimics {parent}" for j, parent in unlocked.items())
        lock = sorted({*unlocked, *unlocked.values()})
        raise UnsupportedRobotError(
            f"robot {robot!r}: {pairs}; ilic drives every joint on its own and cannot express "
            f"the coupling: lock them (locked_joints={lock}, --lock {','.join(lock)})"
        )


def _check_mass_matrix(robot: RobotModel) -> None:
    """M(q) must be positive definite (at the neutral configuration)."""
    mass = robot.mass_matrix(robot.neutral())
    diagonal = np.diag(mass)
    try:
        np.linalg.cholesky(mass)
    except np.linalg.LinAlgError:
        j = int(np.argmin(diagonal))
        joint = robot.joint_names[j]
        raise UnsupportedRobotError(
            f"robot {robot.name!r}: the mass matrix is singular at the neutral configuration "
            f"(joint {joint!r} has M_jj = {diagonal[j]:.3g}): a joint moves no inertia; lock it "
            f"(locked_joints=[{joint!r}], --lock {joint}) or give its links an <inertial>"
        ) from None


def _resolve(name_or_path: str | os.PathLike) -> tuple[str, Path, list[str], Path | None]:
    """(robot name, URDF path, package dirs, SRDF path or None) for a bundled name, an
    example-robot-data name, or a file."""
    text = os.fspath(name_or_path)
    if text in BUNDLED_ROBOTS:
        return text, bundled_urdf(text), [], None
    path = Path(text).expanduser()
    if path.suffix.lower() == ".urdf" or os.sep in text or path.exists():
        if not path.exists():
            raise UrdfError(f"URDF file not found: {path}")
        if not path.is_file():
            raise UrdfError(f"URDF path is not a file: {path}")
        from ilic._validation import check_regular_file

        check_regular_file(path, "URDF file", UrdfError)  # its size against the memory budget
        return path.stem, path.resolve(), [str(path.resolve().parent)], None
    names = example_robot_names()
    if text in names:
        urdf, dirs = _example_robot_urdf(text)
        return text, urdf, dirs, _example_robot_srdf(text)
    if text in _floating_example_robots():
        urdf, _ = _example_robot_urdf(text)
        raise UnsupportedRobotError(
            f"example-robot-data loads {text!r} on a free-flyer (a floating base, nq = nv + 1 "
            "at its root): ilic needs a fixed-base arm; to bolt its root link to the world, "
            f"load its URDF by path: {urdf}"
        )
    known = ", ".join([*BUNDLED_ROBOTS, *names])
    raise RobotNotFoundError(
        f"unknown robot {text!r}: not a URDF file, not bundled, not in example-robot-data; "
        f"known robots: {known}"
    )

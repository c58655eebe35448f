"""The user's URDF as MuJoCo compiles it (docs/mujoco_plant.md, "The arm").

MuJoCo reads URDF itself; this module only prepares the file so that MuJoCo builds the arm
that Pinocchio built, and nothing that would silently differ:

- ``<mujoco><compiler fusestatic="false" .../>``: every URDF link stays a body, so frames keep
  their names; ``inertiafromgeom="false"``: masses come from the ``<inertial>`` elements only,
  never from geometry (a link with none has none, as in Pinocchio), bounded below by
  :data:`MASS_BOUND` and :data:`INERTIA_BOUND` where MuJoCo needs a body to have some;
- visual geometry is dropped (the plant needs none; DAE meshes, which MuJoCo cannot read, are
  only ever visual there), and so is the collision geometry of every link but the contact link
  in ``"link"`` contact mode, whose meshes are resolved (``package://``, ``file://``, relative
  paths; only regular files inside the URDF's folder or a package folder,
  :func:`ilic.urdf_check.checked_mesh`) and handed to MuJoCo as assets, converted to STL by
  trimesh where MuJoCo cannot read the format;
- ``<dynamics>`` is dropped: joint damping and friction are the plant's
  (:class:`ilic.sim.plant.JointFriction`), set on MuJoCo's joints afterwards;
- joints ilic locks (:func:`ilic.load_robot`'s ``locked_joints``) become fixed joints whose
  origin includes the locked value, as Pinocchio's reduced model has them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from ilic.errors import MujocoError, UrdfError
from ilic.robot import RobotModel
from ilic.urdf_check import checked_mesh

#: The least mass [kg] and principal moment of inertia [kg m²] MuJoCo gives a body (its
#: compiler's ``boundmass`` and ``boundinertia``): a URDF link without ``<inertial>`` (a
#: mounting frame, a sensor) or a point mass gets this much instead of nothing.
MASS_BOUND = 1e-6
INERTIA_BOUND = 1e-9
#: Mesh formats MuJoCo reads; any other is converted to STL.
MUJOCO_MESH_FORMATS = (".stl", ".obj", ".msh")
#: Elements of a URDF that MuJoCo's parser does not use (ROS and Gazebo extensions).
_IGNORED = ("transmission", "gazebo", "mujoco")


@dataclass(frozen=True)
class MujocoUrdf:
    """A URDF ready for MuJoCo: its text, the mesh files it names (asset name → bytes), and
    the links whose collision geometry it keeps."""

    text: str
    assets: dict[str, bytes]
    collision_links: tuple[str, ...]


def mujoco_urdf(robot: RobotModel, collision_link: str | None = None) -> MujocoUrdf:
    """The robot's URDF prepared for MuJoCo (module docstring); ``collision_link`` keeps that
    link's collision geometry (None: no collision geometry at all)."""
    if robot.urdf_path is None:
        raise MujocoError(f"robot {robot.name!r} was not loaded from a URDF: MuJoCo needs one")
    path = Path(robot.urdf_path)
    try:
        root = ElementTree.parse(path).getroot()
    except (OSError, ElementTree.ParseError) as e:
        raise MujocoError(f"cannot read the URDF of robot {robot.name!r} ({path}): {e}") from e
    for name in _IGNORED:
        for element in root.findall(name):
            root.remove(element)
    extension = ElementTree.Element("mujoco")
    ElementTree.SubElement(
        extension, "compiler", fusestatic="false", discardvisual="true",
        inertiafromgeom="false", boundmass=repr(MASS_BOUND), boundinertia=repr(INERTIA_BOUND),
        strippath="false", balanceinertia="false",
    )  # fmt: skip
    root.insert(0, extension)
    assets: dict[str, bytes] = {}
    kept: list[str] = []
    for link in root.findall("link"):
        for visual in link.findall("visual"):
            link.remove(visual)
        name = link.get("name", "")
        for collision in link.findall("collision"):
            if name != collision_link:
                link.remove(collision)
                continue
            kept.append(name)
            _attach_mesh(collision, name, path, robot, assets)
    for joint in root.findall("joint"):
        for element in joint.findall("dynamics") + joint.findall("mimic"):
            joint.remove(element)
        name = joint.get("name", "")
        if name in robot.locked_joints:
            _lock(joint, robot.locked_joints[name])
    text = ElementTree.tostring(root, encoding="unicode")
    return MujocoUrdf(text, assets, tuple(dict.fromkeys(kept)))


def _lock(joint: ElementTree.Element, value: float) -> None:
    """Turn a joint into a fixed one at ``value`` [rad or m]: origin ∘ the joint's motion."""
    kind = joint.get("type", "")
    origin = joint.find("origin")
    if origin is None:
        origin = ElementTree.SubElement(joint, "origin")
    xyz = np.array([float(x) for x in origin.get("xyz", "0 0 0").split()])
    rpy = np.array([float(x) for x in origin.get("rpy", "0 0 0").split()])
    axis_element = joint.find("axis")
    axis = np.array([1.0, 0.0, 0.0]) if axis_element is None else np.array(
        [float(x) for x in axis_element.get("xyz", "1 0 0").split()])  # fmt: skip
    axis = axis / np.linalg.norm(axis)
    rotation = pin.rpy.rpyToMatrix(*rpy)
    if kind == "prismatic":
        xyz = xyz + rotation @ (axis * value)
    elif kind in ("revolute", "continuous"):
        rotation = rotation @ pin.AngleAxis(value, axis).matrix()
    joint.set("type", "fixed")
    origin.set("xyz", " ".join(repr(float(x)) for x in xyz))
    origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(rotation)))
    for element in joint.findall("axis") + joint.findall("limit"):
        joint.remove(element)


def _attach_mesh(
    collision: ElementTree.Element,
    link: str,
    urdf: Path,
    robot: RobotModel,
    assets: dict[str, bytes],
) -> None:
    """Resolve a collision ``<mesh>`` of the contact link and add it to ``assets`` (as STL
    where MuJoCo cannot read its format); a file that does not resolve or does not convert
    is a MujocoError naming the link."""
    geometry = collision.find("geometry")
    mesh = None if geometry is None else geometry.find("mesh")
    if mesh is None:
        return
    filename = mesh.get("filename", "")
    try:
        found = checked_mesh(filename, urdf, robot.package_dirs, f"link {link!r}: its "
                             f"collision mesh {filename!r}")  # fmt: skip
    except UrdfError as e:
        folders = ", ".join(robot.package_dirs) or "none"
        raise MujocoError(f"{e} (package folders: {folders})") from e
    name = f"ilic_{link}_{len(assets)}"
    if found.suffix.lower() in MUJOCO_MESH_FORMATS:
        from ilic._validation import read_regular_file

        what = f"link {link!r}'s collision mesh"
        assets[name + found.suffix.lower()] = read_regular_file(found, what, MujocoError, factor=1)
        mesh.set("filename", name + found.suffix.lower())
        return
    try:
        import trimesh

        loaded = trimesh.load(str(found), force="mesh")
        data = loaded.export(file_type="stl")
    except Exception as e:  # trimesh raises many kinds for a file it cannot read
        raise MujocoError(
            f"link {link!r}: MuJoCo cannot read its collision mesh {found.name} "
            f"({found.suffix} is not STL, OBJ or MSH) and trimesh could not convert it: "
            f"{type(e).__name__}: {e}"
        ) from e
    if not data:
        raise MujocoError(f"link {link!r}: its collision mesh {found.name} holds no triangles")
    assets[name + ".stl"] = bytes(data)
    mesh.set("filename", name + ".stl")

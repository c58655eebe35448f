"""Check a URDF before Pinocchio sees it, and name the link or joint at fault.

Pinocchio (through urdfdom) either fails with a cryptic message or, worse,
silently builds a model whose mass matrix is singular (a moving link with no
``<inertial>``, an ``<inertial>`` it dropped because ``<mass>`` is missing, a
negative mass, ...). :func:`inspect_urdf` parses the file with ``yourdfpy`` and
lists those problems by name; :func:`check_urdf` raises :class:`UrdfError` if
there are any.

Mass rule: a link without ``<inertial>`` is *massless*, and so is a link whose
mass is exactly 0 with an all-zero inertia tensor. A massless link is fine as
long as every non-fixed joint moves some mass (its child subtree, including
links rigidly attached below it, has a link with mass > 0). A negative mass,
or a zero mass with a nonzero inertia, is always an error.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING
from urllib.parse import unquote

import numpy as np

from ilic.errors import UrdfError

if TYPE_CHECKING:
    import yourdfpy
    from lxml import etree

__all__ = [
    "MESH_MEMORY_FACTOR",
    "MOVABLE_JOINT_TYPES",
    "JointInfo",
    "LinkInfo",
    "UrdfReport",
    "check_urdf",
    "checked_mesh",
    "inspect_urdf",
    "pinned_visual_urdf",
]

#: Joint types with one degree of freedom, i.e. what an arm's controller drives.
MOVABLE_JOINT_TYPES: tuple[str, ...] = ("revolute", "continuous", "prismatic")
_KNOWN_JOINT_TYPES: tuple[str, ...] = (*MOVABLE_JOINT_TYPES, "fixed", "floating", "planar")
_INERTIA_ATTRIBUTES: tuple[str, ...] = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
#: Relative tolerance of the principal-moment checks (scaled by the largest moment).
_REL_TOL = 1e-9
#: Absolute floor of that tolerance [kg m^2]: round-off far below any physical body.
_ABS_TOL = 1e-15

Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


@dataclass(frozen=True)
class JointInfo:
    """One ``<joint>``; limits are [rad] (revolute) or [m] (prismatic), None if absent."""

    name: str
    type: str
    parent: str
    child: str
    axis: tuple[float, float, float]
    lower: float | None
    upper: float | None
    effort: float | None
    velocity: float | None
    mimic: str | None = None  # the joint this one mimics (<mimic joint="...">), if any


@dataclass(frozen=True)
class LinkInfo:
    """One ``<link>``: mass [kg] and 3x3 inertia about the COM [kg m^2].

    Both are None without ``<inertial>`` (or without its ``<mass>`` / ``<inertia>``).
    """

    name: str
    mass: float | None
    inertia: Matrix3 | None


@dataclass(frozen=True)
class UrdfReport:
    """What :func:`inspect_urdf` found: the kinematic tree, errors and warnings."""

    path: Path
    robot_name: str
    joints: tuple[JointInfo, ...]
    links: tuple[LinkInfo, ...]
    errors: tuple[str, ...]
    warnings: tuple[str, ...]

    @property
    def ok(self) -> bool:
        """True when there is no error (warnings are allowed)."""
        return not self.errors

    @property
    def movable_joints(self) -> tuple[JointInfo, ...]:
        """Revolute, continuous and prismatic joints, in file order."""
        return tuple(j for j in self.joints if j.type in MOVABLE_JOINT_TYPES)


def inspect_urdf(
    path: str | os.PathLike,
    package_dirs: Sequence[str | os.PathLike] = (),
    *,
    fixed_joints: Sequence[str] = (),
) -> UrdfReport:
    """Parse and check a URDF file.

    Dynamics problems go to ``errors`` and unresolved meshes to ``warnings``;
    this never raises for them. Raises :class:`UrdfError` if the file is
    missing, is not well-formed XML, or is not a URDF (root is not ``<robot>``,
    a required name/element is missing, a number does not parse).
    ``package_dirs`` are directories that contain packages (``package://pkg/...``
    resolves to ``<dir>/pkg/...``); the URDF's own directory and its parents are
    searched too. ``fixed_joints`` are joints that will be locked: they need move no mass.
    """
    file = Path(os.fspath(path))
    if not file.exists():
        raise UrdfError(f"URDF file not found: {file}")
    if not file.is_file():
        raise UrdfError(f"URDF path is not a file: {file}")
    xml_root = _parse_xml(file)
    urdf = _load_yourdfpy(file)
    robot = urdf.robot

    errors: list[str] = []
    warnings: list[str] = []
    links = tuple(
        _inspect_link(link, xml, errors)
        for link, xml in zip(robot.links, xml_root.findall("link"), strict=True)
    )
    joints = tuple(
        _inspect_joint(joint, xml, errors, warnings)
        for joint, xml in zip(robot.joints, xml_root.findall("joint"), strict=True)
    )
    _check_tree(robot.name, links, joints, errors)
    _check_movable(robot.name, joints, errors)
    _check_moved_mass(links, joints, errors, set(fixed_joints))
    base = file.absolute().parent
    dirs = tuple(Path(os.fspath(d)).expanduser().absolute() for d in package_dirs)
    for link in robot.links:
        _check_meshes(link, base, dirs, errors, warnings)
    return UrdfReport(
        path=file.absolute(),
        robot_name=robot.name,
        joints=joints,
        links=links,
        errors=tuple(errors),
        warnings=tuple(warnings),
    )


def check_urdf(
    path: str | os.PathLike,
    package_dirs: Sequence[str | os.PathLike] = (),
    *,
    fixed_joints: Sequence[str] = (),
) -> UrdfReport:
    """:func:`inspect_urdf`, then raise :class:`UrdfError` if there is any error.

    The message has one line per error, each prefixed by the path as given and a
    colon. Otherwise return the report, warnings included.
    """
    report = inspect_urdf(path, package_dirs, fixed_joints=fixed_joints)
    if report.errors:
        prefix = os.fspath(path)
        raise UrdfError("\n".join(f"{prefix}: {e}" for e in report.errors))
    return report


# --------------------------------------------------------------------------- parsing


def _parse_xml(file: Path) -> etree._Element:
    """Strictly parse the XML (yourdfpy silently recovers from broken XML)."""
    from lxml import etree

    try:
        tree = etree.parse(str(file), etree.XMLParser(remove_blank_text=True))
    except etree.XMLSyntaxError as e:
        raise UrdfError(f"malformed XML in {file}: {e.msg}") from e
    except OSError as e:
        raise UrdfError(f"cannot read URDF file {file}: {e}") from e
    root = tree.getroot()
    if root.tag != "robot":
        raise UrdfError(f"{file} is not a URDF: expected root element <robot>, got <{root.tag}>")
    # yourdfpy crashes with a bare KeyError/AttributeError on these: name them first.
    problems = []
    if root.get("name") is None:
        problems.append("<robot> must have a 'name' attribute, got none")
    for tag in ("link", "joint"):
        for element in root.findall(tag):
            if element.get("name") is None:
                problems.append(
                    f"<{tag}> on line {element.sourceline} must have a 'name' attribute, got none"
                )
    for element in root.findall("joint"):
        for child in ("parent", "child"):
            if element.find(child) is None:
                problems.append(
                    f"joint {element.get('name')!r} on line {element.sourceline} must contain "
                    f"<{child} link=...>, got none"
                )
    if problems:
        raise UrdfError(f"{file} is not a valid URDF: " + "; ".join(problems))
    return root


def _load_yourdfpy(file: Path) -> yourdfpy.URDF:
    """Load with yourdfpy without touching meshes; structural failures become UrdfError."""
    import yourdfpy

    try:
        with np.errstate(invalid="ignore", over="ignore"):  # sin(inf) in an <origin rpy>
            return yourdfpy.URDF.load(
                str(file),
                build_scene_graph=False,
                build_collision_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
                filename_handler=yourdfpy.filename_handler_null,
            )
    except KeyError as e:
        detail = f"a <robot>, <link> or <joint> element has no {e.args[0]!r} attribute"
    except AttributeError as e:
        detail = f"a required element is missing, e.g. <parent>/<child> of a <joint> ({e})"
    except ValueError as e:
        detail = f"a number does not parse ({e})"
    except Exception as e:  # yourdfpy raises whatever its parsing code hits
        detail = f"yourdfpy failed with {type(e).__name__}: {e}"
    raise UrdfError(f"{file} is not a valid URDF: {detail}")


# --------------------------------------------------------------------------- checks


def _inspect_link(link: yourdfpy.Link, xml: etree._Element, errors: list[str]) -> LinkInfo:
    """LinkInfo of one link; appends its inertial errors."""
    where = f"link {link.name!r}"
    inertial = link.inertial
    if inertial is None:
        return LinkInfo(name=link.name, mass=None, inertia=None)

    # yourdfpy fills in defaults (mass 0, ixx=iyy=izz=1) where urdfdom refuses the
    # <inertial> and Pinocchio then silently drops it: check the raw elements.
    xml_mass = xml.find("inertial/mass")
    xml_inertia = xml.find("inertial/inertia")
    mass = inertial.mass
    if xml_mass is None:
        errors.append(f"{where}: <inertial> must contain <mass value=...>, got no <mass>")
        mass = None
    elif xml_mass.get("value") is None:
        errors.append(f"{where}: <mass> must have a 'value' attribute, got none")
        mass = None
    tensor: np.ndarray | None = inertial.inertia
    if xml_inertia is None:
        errors.append(f"{where}: <inertial> must contain <inertia ixx=... izz=...>, got none")
        tensor = None
    else:
        missing = [a for a in _INERTIA_ATTRIBUTES if xml_inertia.get(a) is None]
        if missing:
            errors.append(
                f"{where}: <inertia> must have attributes {', '.join(_INERTIA_ATTRIBUTES)}, "
                f"missing {missing}"
            )
            tensor = None

    origin = inertial.origin
    if origin is not None and not np.all(np.isfinite(origin)):
        raw = _origin_text(xml.find("inertial/origin"))
        errors.append(f"{where}: <inertial> <origin> must be finite, got {raw}")
    if mass is not None:
        mass = float(mass)
        if not math.isfinite(mass):
            errors.append(f"{where}: mass must be a finite number, got {mass!r}")
        elif mass < 0:
            errors.append(f"{where}: mass must be > 0 kg, got {mass!r}")
        elif mass == 0 and tensor is not None and np.any(tensor != 0):
            errors.append(f"{where}: mass must be > 0 kg when the inertia is nonzero, got {mass!r}")
    if tensor is not None:
        _check_inertia(where, tensor, errors)
    inertia = None if tensor is None else _matrix3(tensor)
    return LinkInfo(name=link.name, mass=mass, inertia=inertia)


def _check_inertia(where: str, tensor: np.ndarray, errors: list[str]) -> None:
    """Finite, positive semi-definite, principal moments obeying the triangle inequality."""
    if not np.all(np.isfinite(tensor)):
        entries = (
            tensor[0, 0],
            tensor[0, 1],
            tensor[0, 2],
            tensor[1, 1],
            tensor[1, 2],
            tensor[2, 2],
        )
        values = ", ".join(
            f"{a}={_g(v)}" for a, v in zip(_INERTIA_ATTRIBUTES, entries, strict=True)
        )
        errors.append(f"{where}: inertia must be finite, got {values}")
        return
    moments = np.linalg.eigvalsh(tensor)  # ascending
    tol = max(_REL_TOL * float(np.max(np.abs(moments))), _ABS_TOL)
    if moments[0] < -tol:
        errors.append(
            f"{where}: inertia must be positive semi-definite, got principal moments "
            f"{_vec(moments)} kg m^2"
        )
    elif moments[0] + moments[1] < moments[2] - tol:
        errors.append(
            f"{where}: principal moments of inertia must satisfy I1 + I2 >= I3, got "
            f"{_vec(moments)} kg m^2 ({_g(moments[0])} + {_g(moments[1])} < {_g(moments[2])})"
        )


def _inspect_joint(
    joint: yourdfpy.Joint, xml: etree._Element, errors: list[str], warnings: list[str]
) -> JointInfo:
    """JointInfo of one joint; appends its type, limit, origin and axis errors."""
    where = f"joint {joint.name!r}"
    jtype = joint.type or ""
    if jtype not in _KNOWN_JOINT_TYPES:
        errors.append(
            f"{where}: type must be one of {', '.join(_KNOWN_JOINT_TYPES)}, got {joint.type!r}"
        )
    if joint.parent is None:
        errors.append(f"{where}: <parent> must have a 'link' attribute, got none")
    if joint.child is None:
        errors.append(f"{where}: <child> must have a 'link' attribute, got none")

    axis = np.asarray(joint.axis, dtype=float)
    if axis.shape != (3,):
        raise UrdfError(f"{where}: <axis xyz> must have 3 numbers, got {axis.size}")
    if not np.all(np.isfinite(axis)):
        errors.append(f"{where}: <axis> must be finite, got {_vec(axis)}")
    elif jtype not in ("fixed", "floating") and not np.any(axis):
        errors.append(f"{where}: <axis> must be a nonzero vector, got {_vec(axis)}")
    if joint.origin is not None and not np.all(np.isfinite(joint.origin)):
        errors.append(f"{where}: <origin> must be finite, got {_origin_text(xml.find('origin'))}")

    limit = joint.limit
    if limit is None and jtype in ("revolute", "prismatic"):
        errors.append(f"{where}: a {jtype} joint must have a <limit>, got none")
    if limit is not None:
        for attribute in ("effort", "velocity"):
            if getattr(limit, attribute) is None:
                errors.append(f"{where}: <limit> must have an '{attribute}' attribute, got none")
        if limit.lower is not None and limit.upper is not None and limit.lower > limit.upper:
            warnings.append(
                f"{where}: lower limit must be <= upper limit, got lower={limit.lower!r} > "
                f"upper={limit.upper!r}"
            )
    return JointInfo(
        name=joint.name,
        type=jtype,
        parent=joint.parent or "",
        child=joint.child or "",
        axis=(float(axis[0]), float(axis[1]), float(axis[2])),
        lower=None if limit is None else _opt_float(limit.lower),
        upper=None if limit is None else _opt_float(limit.upper),
        effort=None if limit is None else _opt_float(limit.effort),
        velocity=None if limit is None else _opt_float(limit.velocity),
        mimic=getattr(getattr(joint, "mimic", None), "joint", None),
    )


def _check_tree(
    robot: str, links: Sequence[LinkInfo], joints: Sequence[JointInfo], errors: list[str]
) -> None:
    """Unique names, defined links, one parent per link, one root, everything connected."""
    for kind, names in (("link", [lk.name for lk in links]), ("joint", [j.name for j in joints])):
        duplicates = sorted({n for n in names if names.count(n) > 1})
        for name in duplicates:
            errors.append(f"{kind} name {name!r} must be unique, got {names.count(name)} {kind}s")
    if not links:
        errors.append(f"robot {robot!r} must have at least one <link>, got none")
        return
    defined = {lk.name for lk in links}
    parent_joints: dict[str, list[str]] = {}
    for j in joints:
        for role, link in (("parent", j.parent), ("child", j.child)):
            if link and link not in defined:
                errors.append(f"joint {j.name!r}: {role} link {link!r} is not a defined <link>")
        if j.child:
            parent_joints.setdefault(j.child, []).append(j.name)
    for link, names in parent_joints.items():
        if len(names) > 1:
            errors.append(f"link {link!r} must be the child of one joint, got joints {names}")

    roots = [lk.name for lk in links if lk.name not in parent_joints]
    if not roots:
        errors.append("expected one root link (not the child of any joint), got none: a cycle")
        return
    if len(roots) > 1:
        errors.append(f"expected one root link (not the child of any joint), got {roots}")
    reached = set(_subtree(roots[0], joints))
    for root in roots[1:]:
        reached.update(_subtree(root, joints))
    unreached = [lk.name for lk in links if lk.name not in reached]
    if unreached:
        errors.append(f"links {unreached} are not connected to a root link: a cycle")


def _check_movable(robot: str, joints: Sequence[JointInfo], errors: list[str]) -> None:
    """An arm needs at least one joint the controller can drive."""
    if not any(j.type in MOVABLE_JOINT_TYPES for j in joints):
        found = f"joint types {sorted({j.type for j in joints})}" if joints else "no joints"
        errors.append(
            f"robot {robot!r} has no movable joint: expected a revolute, continuous or "
            f"prismatic joint, got {found}"
        )


def _check_moved_mass(
    links: Sequence[LinkInfo],
    joints: Sequence[JointInfo],
    errors: list[str],
    locked: set[str] = frozenset(),  # type: ignore[assignment]
) -> None:
    """Every non-fixed joint that is not locked must move some mass, else M(q) is singular."""
    massive = {
        lk.name for lk in links if lk.mass is not None and lk.mass > 0 and math.isfinite(lk.mass)
    }
    defined = {lk.name for lk in links}
    for j in joints:
        if j.type == "fixed" or j.type not in _KNOWN_JOINT_TYPES or j.child not in defined:
            continue
        if j.name in locked:
            continue
        moved = _subtree(j.child, joints)
        if not massive.intersection(moved):
            errors.append(
                f"joint {j.name!r} moves links {moved} but none has <inertial> mass: "
                f"the mass matrix would be singular; lock it (locked_joints=[{j.name!r}], "
                f"--lock {j.name}) or give one of those links an <inertial>"
            )


def _subtree(link: str, joints: Sequence[JointInfo]) -> list[str]:
    """``link`` and every link below it, depth first in file order (cycle safe)."""
    children: dict[str, list[str]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j.child)
    seen: list[str] = []
    stack = [link]
    while stack:
        current = stack.pop()
        if current in seen:
            continue
        seen.append(current)
        stack.extend(reversed(children.get(current, [])))
    return seen


def _check_meshes(
    link: yourdfpy.Link,
    base: Path,
    package_dirs: Sequence[Path],
    errors: list[str],
    warnings: list[str],
) -> None:
    """Warn about visual/collision meshes whose file cannot be found."""
    for kind, items in (("visual", link.visuals), ("collision", link.collisions)):
        for item in items:
            mesh = None if item.geometry is None else item.geometry.mesh
            if mesh is None:
                continue
            if not mesh.filename:
                errors.append(
                    f"link {link.name!r} {kind} <mesh> must have a 'filename' attribute, got none"
                )
            elif resolve_mesh(mesh.filename, base, package_dirs) is None:
                warnings.append(
                    f"link {link.name!r} {kind} mesh {mesh.filename!r} does not resolve"
                )


def resolve_mesh(filename: str, base: Path, package_dirs: Sequence[Path]) -> Path | None:
    """The existing file a mesh URI names, or None.

    ``package://pkg/sub`` -> ``<d>/pkg/sub`` for d in package_dirs, then the URDF
    directory and its parents (``<d>/sub`` too when d itself is named ``pkg``);
    ``file://`` and plain paths are absolute or relative to the URDF directory.
    """
    if filename.startswith("package://"):
        package, _, sub = filename[len("package://") :].partition("/")
        candidates: list[Path] = []
        for d in (*package_dirs, base, *base.parents):
            candidates.append(d / package / sub)
            if d.name == package:
                candidates.append(d / sub)
        return next((c for c in candidates if c.is_file()), None)
    if filename.startswith("file://"):
        filename = unquote(filename[len("file://") :])
    elif "://" in filename:
        return None
    candidate = Path(filename)
    if not candidate.is_absolute():
        candidate = base / candidate
    return candidate if candidate.is_file() else None


# --------------------------------------------------------------------------- formatting


def _g(x: float) -> str:
    return f"{float(x):.6g}"


def _vec(values: np.ndarray) -> str:
    return "(" + ", ".join(_g(v) for v in values) + ")"


def _origin_text(origin: etree._Element) -> str:
    """The <origin> attributes as written (yourdfpy's 4x4 matrix smears a NaN everywhere)."""
    return f'xyz="{origin.get("xyz", "0 0 0")}" rpy="{origin.get("rpy", "0 0 0")}"'


def _matrix3(m: np.ndarray) -> Matrix3:
    rows = [(float(r[0]), float(r[1]), float(r[2])) for r in m]
    return (rows[0], rows[1], rows[2])


def _opt_float(x: float | str | None) -> float | None:
    return None if x is None else float(x)


# --------------------------------------------------------------------------- meshes to read

#: Memory a mesh file needs once loaded and drawn, in multiples of its size (the loader's
#: mesh, its bounding volumes and the scene's copy of the file).
MESH_MEMORY_FACTOR = 8


def pinned_visual_urdf(path: str | os.PathLike, package_dirs: Sequence[str | os.PathLike]) -> str:
    """The URDF's XML with every visual mesh checked and named by its absolute path, and no
    collision geometry: what a loader may read and nothing else.

    A mesh is accepted only as a regular file inside the URDF's folder or a package folder:
    ``package://pkg/sub`` is ``<d>/pkg/sub`` (or ``<d>/sub`` when ``d`` is named ``pkg``) for
    ``d`` in ``package_dirs``, or ``<a>/sub`` for a folder ``a`` named ``pkg`` that holds the
    URDF; other paths (``file://`` too) are relative to the URDF's folder. Symbolic links
    are followed before the check; a Collada mesh's texture images obey the same rule. Other
    URL schemes, a path outside those folders, a device or FIFO, a missing file and meshes
    above the memory budget (:data:`MESH_MEMORY_FACTOR` times their size) are UrdfErrors.
    """
    from lxml import etree

    from ilic import _validation as check

    file = Path(os.fspath(path)).absolute()
    try:
        tree = etree.parse(str(file), etree.XMLParser(resolve_entities=False, no_network=True))
    except (etree.XMLSyntaxError, OSError) as e:
        raise UrdfError(f"cannot read URDF file {file}: {e}") from e
    folder = Path(os.path.realpath(file.parent))
    dirs = [Path(os.path.realpath(os.fspath(d))) for d in package_dirs]
    total = 0
    for link in tree.getroot().iter("link"):
        for collision in link.findall("collision"):
            link.remove(collision)
        for mesh in link.findall("visual/geometry/mesh"):
            where = f"{file}: link {link.get('name')!r} visual mesh {mesh.get('filename')!r}"
            found = _safe_mesh(mesh.get("filename") or "", file, folder, dirs, where)
            total += found.stat().st_size
            if found.suffix.lower() == ".dae":
                total += _check_textures(found, [folder, *dirs], where)
            mesh.set("filename", str(found))
    check.within_budget(MESH_MEMORY_FACTOR * total, f"the visual meshes of {file}")
    return etree.tostring(tree, encoding="unicode")


def checked_mesh(
    filename: str, urdf: str | os.PathLike, package_dirs: Sequence[str | os.PathLike], where: str
) -> Path:
    """The real path of the mesh ``filename`` that ``urdf`` names, checked as
    :func:`pinned_visual_urdf` checks its meshes (a regular file inside the URDF's folder or a
    package folder, within the memory budget); ``where`` begins the UrdfError's message."""
    from ilic import _validation as check

    file = Path(os.fspath(urdf)).absolute()
    folder = Path(os.path.realpath(file.parent))
    dirs = [Path(os.path.realpath(os.fspath(d))) for d in package_dirs]
    found = _safe_mesh(filename, file, folder, dirs, where)
    check.within_budget(MESH_MEMORY_FACTOR * found.stat().st_size, f"the mesh {found}")
    return found


def _safe_mesh(filename: str, urdf: Path, folder: Path, dirs: Sequence[Path], where: str) -> Path:
    """The real path of one mesh URI, checked (:func:`pinned_visual_urdf`)."""
    if filename.startswith("package://"):
        package, _, sub = filename[len("package://") :].partition("/")
        if package in ("", ".", "..") or "\\" in package:
            raise UrdfError(f"{where}: {package!r} is not a package name")
        candidates: list[tuple[Path, Path]] = []
        for d in dirs:
            candidates.append((d / package, d / package / sub))
            if d.name == package:
                candidates.append((d, d / sub))
        candidates += [(a, a / sub) for a in urdf.parents if a.name == package]
        chosen = next((c for c in candidates if os.path.lexists(c[1])), None)
        if chosen is None:
            raise UrdfError(f"{where}: package {package!r} or its file not found")
        roots, candidate = [Path(os.path.realpath(chosen[0]))], chosen[1]
    else:
        if filename.startswith("file://"):
            filename = unquote(filename[len("file://") :])
        elif "://" in filename:
            scheme = filename.partition("://")[0]
            raise UrdfError(f"{where}: {scheme}:// meshes are not read, only local files")
        if not filename:
            raise UrdfError(f"{where}: the filename is empty")
        roots, candidate = [folder, *dirs], urdf.parent / filename
    return _inside(candidate, roots, where)


def _inside(candidate: Path, roots: Sequence[Path], where: str) -> Path:
    """``candidate``'s real path if it is a regular file inside one of ``roots``."""
    import stat

    real = Path(os.path.realpath(candidate))
    if not any(real == r or r in real.parents for r in roots):
        raise UrdfError(
            f"{where} resolves to {real}, outside the URDF's folder and its packages; refused"
        )
    try:
        mode = real.stat().st_mode
    except OSError as e:
        raise UrdfError(f"{where}: {real} cannot be read: {e.strerror}") from e
    if not stat.S_ISREG(mode):
        raise UrdfError(f"{where}: {real} is not a regular file; refused")
    return real


def _check_textures(dae: Path, roots: Sequence[Path], where: str) -> int:
    """The size of the texture images a Collada mesh names (``<init_from>``, relative to
    its folder), each checked as a mesh is; an unreadable file names none."""
    import xml.etree.ElementTree as ElementTree

    from ilic import _validation as check

    check.within_budget(MESH_MEMORY_FACTOR * dae.stat().st_size, f"the mesh {dae}")
    try:
        root = ElementTree.parse(dae).getroot()
    except (ElementTree.ParseError, OSError, ValueError):
        return 0  # nothing a loader could read textures from either
    total = 0
    for element in root.iter():
        if isinstance(element.tag, str) and element.tag.endswith("init_from") and element.text:
            image = Path(element.text)
            if not image.is_absolute():
                image = dae.parent / image
            texture = f"{where} texture {element.text!r}"
            if os.path.lexists(image):
                total += _inside(image, roots, texture).stat().st_size
            elif not any(Path(os.path.realpath(image)).is_relative_to(r) for r in roots):
                raise UrdfError(f"{texture} is outside the URDF's folder and its packages; refused")
    return total

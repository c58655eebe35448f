"""``ilic view`` of a URDF whose meshes cannot or must not be read: one line on stderr, exit
2, nothing written, every input unchanged; a mesh outside the URDF's folder and its
packages, a device, a FIFO or a mesh above the memory budget is refused before it is
opened. The bundled and example-robot-data robots still load their meshes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from viz_support import digest

import ilic
from ilic.cli.main import main
from ilic.robot import bundled_urdf
from ilic.urdf_check import pinned_visual_urdf

pytest_plugins = ["viz_fixtures"]

BOX = '<geometry><box size="0.18 0.18 0.10"/></geometry>'  # the TT3000's carriage
STL = b"solid m\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 0.1 0 0\nvertex 0 0.1 0\n" \
      b"endloop\nendfacet\nendsolid m\n"  # fmt: skip
UP = "../" * 32  # past the root from any temporary folder
DAE_TEXTURE = """<?xml version="1.0"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
<library_images><image id="t"><init_from>{}</init_from></image></library_images>
</COLLADA>
"""


def tt3000_with_mesh(folder: Path, name: str, filename: str) -> Path:
    """The TT3000's URDF with its carriage drawn by the mesh ``filename``."""
    text = bundled_urdf("tt3000").read_text()
    assert BOX in text
    urdf = folder / f"{name}.urdf"
    urdf.write_text(text.replace(BOX, f'<geometry><mesh filename="{filename}"/></geometry>', 1))
    return urdf


def hostile(tmp_path: Path) -> list[tuple[str, str, str]]:
    """(case, mesh filename, the start of the message) for meshes ilic view must refuse; the
    files they need are made in ``tmp_path``, the URDF's folder (a sibling is outside)."""
    outside = tmp_path.parent / f"{tmp_path.name}-outside"
    outside.mkdir(exist_ok=True)
    (outside / "m.stl").write_bytes(STL)
    (tmp_path / "damaged.stl").write_bytes(b"solid x\nfacet garbage\n")
    (tmp_path / "empty.stl").write_bytes(b"")
    (tmp_path / "escape.stl").symlink_to(outside / "m.stl")
    (tmp_path / "zero.stl").symlink_to("/dev/zero")
    os.mkfifo(tmp_path / "fifo.stl")
    (tmp_path / "textured.dae").write_text(DAE_TEXTURE.format(f"{UP}etc/hostname"))
    (tmp_path / "pkg").mkdir()
    out = "outside the URDF's folder and its packages; refused"
    return [
        ("etc-shadow", f"{UP}etc/shadow", f"resolves to /etc/shadow, {out}"),
        ("dev-zero", "/dev/zero", f"resolves to /dev/zero, {out}"),
        ("absolute-outside", str(outside / "m.stl"), f"resolves to {outside}/m.stl, {out}"),
        ("file-url-outside", f"file://{outside}/m.stl", f"resolves to {outside}/m.stl, {out}"),
        ("symlink-out", "escape.stl", f"resolves to {outside}/m.stl, {out}"),
        ("symlink-device", "zero.stl", f"resolves to /dev/zero, {out}"),
        ("fifo", "fifo.stl", f"{tmp_path}/fifo.stl is not a regular file; refused"),
        ("folder", "pkg", f"{tmp_path}/pkg is not a regular file; refused"),
        ("missing", "none.stl", f"{tmp_path}/none.stl cannot be read: No such file"),
        ("http", "http://example.com/m.stl", "http:// meshes are not read, only local files"),
        ("unknown-package", "package://nosuchpkg/m.stl", "package 'nosuchpkg' or its file not"),
        ("package-etc", "package://etc/shadow", "package 'etc' or its file not found"),
        ("package-escape", f"package://pkg/{UP}etc/hostname", "resolves to /etc/host"),
        ("package-dotdot", f"package://../{outside.name}/m.stl", "'..' is not a package name"),
        ("package-empty", "package:///etc/hostname", "'' is not a package name"),
        ("texture-outside", "textured.dae", f"texture '{UP}etc/hostname' resolves to /etc"),
        ("damaged", "damaged.stl", "cannot load its visual meshes: Could not load resource"),
        ("empty", "empty.stl", "cannot load its visual meshes: "),
    ]  # fmt: skip


#: Cases that would block or read without end if the check failed: run in a subprocess.
BLOCKING = {"dev-zero", "symlink-device", "fifo"}


def test_view_refuses_meshes_it_must_not_or_cannot_read(
    reproduction, tmp_path, capsys, monkeypatch
) -> None:
    out, _, _ = reproduction
    history = out / "history"
    folder = tmp_path / "robot"
    folder.mkdir()
    cases = hostile(folder)
    big = folder / "big.stl"  # 2 MB of mesh, above a 10 MB budget at 8 bytes a byte
    big.write_bytes(STL + b" " * 2_000_000)
    cases.append(("over-budget", "big.stl", "the visual meshes of "))
    monkeypatch.setenv("ILIC_MEMORY_BUDGET", "10MB")
    page = tmp_path / "view.html"
    for case, filename, message in cases:
        urdf = tt3000_with_mesh(folder, case, filename)
        inputs = [history, urdf, *(p for p in folder.iterdir() if p.is_file())]
        before = {str(p): digest(p) for p in inputs if not p.is_fifo()}
        argv = ["view", str(history), "--robot", str(urdf), "--html", str(page)]
        if case in BLOCKING:
            run = subprocess.run([sys.executable, "-m", "ilic.cli", *argv], capture_output=True,
                                 text=True, cwd=tmp_path, timeout=120)  # fmt: skip
            code, stdout, stderr = run.returncode, run.stdout, run.stderr
        else:
            code = main(argv)
            stdout, stderr = capsys.readouterr()
        assert code == 2, (case, stderr)
        assert stdout == "" and stderr.count("\n") == 1, (case, stderr)
        assert stderr.startswith("error: ") and "Traceback" not in stderr, case
        assert message in stderr, (case, stderr)
        assert {str(p): digest(p) for p in inputs if not p.is_fifo()} == before, case
        assert not page.exists(), case


def test_meshes_inside_the_folder_and_packages_are_read(tmp_path) -> None:
    """A mesh next to the URDF, one in a sub-folder through a symlink that stays inside, and
    one of the URDF's own package (``package://robot/...`` with the URDF in ``robot/urdf``)
    are read and pinned by their real paths; collision geometry is dropped."""
    package = tmp_path / "robot"
    (package / "urdf").mkdir(parents=True)
    (package / "meshes").mkdir()
    (package / "meshes" / "m.stl").write_bytes(STL)
    (package / "urdf" / "near.stl").write_bytes(STL)
    (package / "urdf" / "link.stl").symlink_to(package / "urdf" / "near.stl")
    for name, filename in [("near", "near.stl"), ("link", "link.stl"),
                           ("package", "package://robot/meshes/m.stl")]:  # fmt: skip
        urdf = tt3000_with_mesh(package / "urdf", name, filename)
        robot = ilic.load_robot(urdf)
        paths = [g.meshPath for g in robot.visual_model.geometryObjects if g.meshPath]
        expected = package / ("meshes/m.stl" if name == "package" else "urdf/near.stl")
        assert str(expected) in paths, (name, paths)
        assert "<collision" not in pinned_visual_urdf(urdf, robot.package_dirs)


def test_example_robot_data_meshes_are_read(panda) -> None:
    """The Panda's meshes resolve through its package folder, as before."""
    objects = panda.visual_model.geometryObjects
    meshes = [g for g in objects if g.meshPath]
    assert len(meshes) >= 8 and all(Path(g.meshPath).is_file() for g in meshes)
    assert all(np.asarray(g.geometry.vertices()).size for g in meshes)

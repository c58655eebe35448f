"""The package's layout holds (docs/architecture.md): the import graph of ilic/, built with
ast from every import statement (those inside functions too), has no cycle, never goes up
a layer, and imports no private name from another module."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import ilic

PACKAGE = Path(ilic.__file__).parent

#: docs/architecture.md, lowest layer first: module (or subpackage) → layer.
LAYERS = {
    "ilic.errors": 0, "ilic._validation": 0, "ilic.interruption": 0, "ilic.robots": 0,
    "ilic.signals": 1, "ilic.reference": 1, "ilic.impedance": 1, "ilic.robot": 1,
    "ilic.urdf_check": 1, "ilic.limits": 1,
    "ilic.tasks": 2, "ilic.environments": 2,
    "ilic.sim": 3,
    "ilic.io": 4,
    "ilic.laws": 5,
    "ilic.learning": 6, "ilic.learner": 6,
    "ilic.analysis": 7,
    "ilic.viz": 8,
    "ilic.experiments": 9,
    "ilic.sweep": 10,
    "ilic.cli": 11,
}  # fmt: skip


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
#: Compiled modules (ilic.sim._rollout), which have no Python source to read.
EXTENSIONS = {
    module_name(p.with_name(p.name.split(".")[0] + ".py"))
    for p in [*PACKAGE.rglob("*.so"), *PACKAGE.rglob("*.cpp")]
}


def layer(module: str) -> int:
    for prefix in sorted(LAYERS, key=len, reverse=True):
        if module == prefix or module.startswith(prefix + "."):
            return LAYERS[prefix]
    raise AssertionError(f"{module} has no layer in docs/architecture.md")


def imports(module: str) -> list[tuple[str, list[str], int]]:
    """(imported ilic module, names taken from it, line) for every import in ``module``."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(a.name, [], node.lineno) for a in node.names if a.name.startswith("ilic")]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            if not base.startswith("ilic"):
                continue
            names = [a.name for a in node.names]
            submodules = [n for n in names if f"{base}.{n}" in MODULES.keys() | EXTENSIONS]
            if submodules:  # from ilic import tasks / from ilic.sim import _rollout
                found += [(f"{base}.{n}", [], node.lineno) for n in submodules]
                names = [n for n in names if n not in submodules]
            if names or not submodules:
                found.append((base, names, node.lineno))
    return [(target, names, line) for target, names, line in found if target in MODULES]


def test_compiled_modules_are_seen() -> None:
    assert "ilic.sim._rollout" in EXTENSIONS


GRAPH = {module: imports(module) for module in MODULES}


def test_every_module_has_a_layer() -> None:
    for module in MODULES:
        if module != "ilic":
            layer(module)


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "ilic"))
def test_imports_do_not_go_up_a_layer(module: str) -> None:
    for target, _, line in GRAPH[module]:
        if target == "ilic":
            continue
        assert layer(target) <= layer(module), (
            f"{module} (layer {layer(module)}) imports {target} (layer {layer(target)}) "
            f"at line {line}"
        )


def test_no_private_name_crosses_modules() -> None:
    for module, edges in GRAPH.items():
        for target, names, line in edges:
            private = [n for n in names if n.startswith("_") and target != module]
            assert not private, f"{module}:{line} imports {private} from {target}"


def test_no_import_cycle() -> None:
    """Depth-first search over module → imported module; a back edge is a cycle."""
    edges = {m: sorted({t for t, _, _ in GRAPH[m] if t != m}) for m in MODULES}
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []

    def visit(module: str) -> None:
        state[module] = 1
        stack.append(module)
        for target in edges[module]:
            # a package's __init__ re-exports its members; importing the package from a
            # member is the package's own business, not a cycle between concepts
            if module.startswith(target + "."):
                continue
            if state.get(target) == 1:
                cycle = stack[stack.index(target) :] + [target]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if target not in state:
                visit(target)
        stack.pop()
        state[module] = 2

    for module in sorted(MODULES):
        if module not in state:
            visit(module)


def test_the_graph_is_read_from_every_kind_of_import() -> None:
    """The checker sees absolute, submodule and function-level imports."""
    learning = {t for t, _, _ in GRAPH["ilic.learning"]}
    assert {"ilic.laws.base", "ilic.sim.trial", "ilic.io.history"} <= learning
    assert "ilic._validation" in {t for t, _, _ in GRAPH["ilic.impedance"]}


def test_the_public_api_resolves() -> None:
    """Every name ``ilic`` exports loads from the module the table names, and the table is
    the ``__all__`` list."""
    assert sorted(ilic.__all__) == sorted(ilic._EXPORTS)
    for name in ilic.__all__:
        assert getattr(ilic, name) is getattr(
            __import__(ilic._EXPORTS[name], fromlist=[name]), name
        )
    with pytest.raises(AttributeError, match="module 'ilic' has no attribute 'nothing'"):
        _ = ilic.nothing

"""A Sphinx extension that writes ilic's reference pages when the build starts.

- ``reference/api/<package>.rst``: a package's docstring, its public names (its ``__all__``)
  linked to where they are documented, and its modules;
- ``reference/api/<module>.rst``: every module of the package's, by autodoc (its docstring —
  the design the module implements — and its public classes and functions with theirs);
- ``reference/cli.md``: every command of ``ilic`` and every option, with its default and help,
  from the argparse parsers the command line runs (``ilic.cli.main.build_parser``).

It also escapes the ``|x|`` of the docstrings (absolute values and norms, not reStructuredText
substitutions). The pages are generated, not edited: docs/.gitignore keeps them out of the
repository.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import pkgutil
import re
from pathlib import Path
from typing import Any

#: The API reference's sections: a package (or the top level's own modules) and its line.
PACKAGES = {
    "ilic": "The package's top level: robots, targets, learning runs, the learner, limits.",
    "ilic.laws": "Learning laws (eq. 16 and others), the measurement, surface identification, "
    "the safeguard, the predicted trial and constrained learning.",
    "ilic.sim": "The trial simulator: setup, plant, sensing, the ideal response (eqs. 21–22).",
    "ilic.sim.mujoco_plant": "The plant on MuJoCo.",
    "ilic.tasks": "Task spaces X = h(q) and their Jacobians (eqs. 3–6).",
    "ilic.environments": "Contact environments (eq. 6).",
    "ilic.analysis": "Gain checks: eq. 17 along trajectories, and beyond.",
    "ilic.io": "Histories, logs (CSV, ROS 2 bags) and exports.",
    "ilic.experiments": "Experiments: the bundled ones, experiment files, studies.",
    "ilic.sweep": "Sweeps over an experiment's fields, on Dask.",
    "ilic.viz": "Plots and the Meshcat viewer.",
}
#: Modules not documented: the command line's (the CLI reference has them), private ones, and
#: the one that re-exports Meshcat's and Pinocchio's viewer.
SKIPPED = re.compile(r"(^|\.)_|^ilic\.cli|__main__|^ilic\.viz\.meshcat_api$")


def modules_of(package: str) -> list[str]:
    """The modules a section documents: a package's own (for ``ilic``: the top level's
    modules, not its subpackages)."""
    module = importlib.import_module(package)
    found = []
    for info in pkgutil.iter_modules(module.__path__, package + "."):
        if SKIPPED.search(info.name) or (info.ispkg and info.name in PACKAGES):
            continue
        if info.ispkg:  # a subpackage without a section of its own: its modules, here
            found += [info.name, *modules_of(info.name)]
        else:
            found.append(info.name)
    return found


def canonical(value: Any, name: str, modules: list[str]) -> str:
    """Where a public name is documented: its class's or function's module, or for a constant
    the first of the section's modules that holds it."""
    module, qualified = getattr(value, "__module__", None), getattr(value, "__qualname__", None)
    if module and qualified and (inspect.isclass(value) or inspect.isfunction(value)):
        return f"{module}.{qualified}"
    assigned = re.compile(rf"^{re.escape(name)}\b[^=\n]*=", re.M)
    for candidate in modules:  # the module that assigns it, not one that imports it
        module_object = importlib.import_module(candidate)
        if getattr(module_object, name, object()) is value and assigned.search(
                inspect.getsource(module_object)):  # fmt: skip
            return f"{candidate}.{name}"
    return name


def package_page(folder: Path, package: str, description: str) -> None:
    module = importlib.import_module(package)
    title = f"``{package}``"
    lines = [title, "=" * len(title), "", description, "", f".. automodule:: {package}",
             "   :no-members:", ""]  # fmt: skip
    names = list(getattr(module, "__all__", []))
    modules = modules_of(package)
    if names:
        lines += ["Public names", "------------", ""]
        for name in names:
            target = canonical(getattr(module, name), name, modules)
            lines.append(f"- :py:obj:`{name} <{target}>`")
        lines.append("")
    lines += ["Modules", "-------", "", ".. toctree::", "   :maxdepth: 1", ""]
    lines += [f"   {name}" for name in modules]
    (folder / f"{package}.rst").write_text("\n".join(lines) + "\n")
    for name in modules:
        heading = f"``{name}``"
        text = [heading, "=" * len(heading), "", f".. automodule:: {name}", "   :members:",
                "   :undoc-members:", ""]  # fmt: skip
        (folder / f"{name}.rst").write_text("\n".join(text))


def api_pages(root: Path) -> None:
    folder = root / "reference" / "api"
    folder.mkdir(parents=True, exist_ok=True)
    for stale in folder.glob("*.rst"):
        stale.unlink()
    for package, description in PACKAGES.items():
        package_page(folder, package, description)


def option_row(action: argparse.Action) -> str:
    if action.help == argparse.SUPPRESS:
        return ""
    flags = ", ".join(f"`{flag}`" for flag in action.option_strings) or f"`{action.dest}`"
    if action.choices:
        flags += " {" + ", ".join(str(c) for c in action.choices) + "}"
    default = action.default
    shown = "" if default in (None, False, argparse.SUPPRESS) or not action.option_strings else (
        f"`{default}`")  # fmt: skip
    text = (action.help or "").replace("|", "\\|").replace("\n", " ")
    return f"| {flags} | {shown} | {text} |"


def cli_page(root: Path) -> None:
    """Write reference/cli.md from the parsers."""
    from ilic.cli.main import build_parser

    parser = build_parser()
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    lines = ["# Command-line reference", "",
             "Every command of `ilic` and every option, as `ilic COMMAND --help` prints them "
             "(generated from the parsers).", "", "```text", parser.format_usage().strip(),
             "```", ""]  # fmt: skip
    for name, command in subparsers.choices.items():
        lines += [f"## `ilic {name}`", "", "```text", command.format_usage().strip(), "```", ""]
        description = (command.description or "").strip()
        if description:
            lines += ["```text", description, "```", ""]
        rows = [option_row(a) for a in command._actions if not isinstance(a, argparse._HelpAction)]
        rows = [row for row in rows if row]
        if rows:
            lines += ["| option | default | what it does |", "|---|---|---|", *rows, ""]
    (root / "reference" / "cli.md").write_text("\n".join(lines))


def escape_bars(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    """|x| in a docstring is an absolute value or a norm, not a substitution."""
    for i, line in enumerate(lines):
        lines[i] = line.replace("|", "\\|")


def imported(path: str) -> Any:
    """The object a dotted path names (a module's attribute, a class's member), or None."""
    parts = path.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            value: Any = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        try:
            for part in parts[cut:]:
                value = getattr(value, part)
        except AttributeError:
            return None
        return value
    return None


def resolve_alias(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    """A reference to a public alias (``ilic.learn``, ``ilic.Setup.initial_state``) resolves
    to where the object is documented: its defining module."""
    target = node.get("reftarget", "")
    if node.get("refdomain") != "py" or not target.startswith("ilic"):
        return None
    value = imported(target)
    module, qualified = getattr(value, "__module__", None), getattr(value, "__qualname__", None)
    if value is None or not module or not qualified:
        owner = imported(target.rpartition(".")[0])  # a property or an attribute of a class
        if owner is None or not inspect.isclass(owner):
            return None
        module, qualified = owner.__module__, owner.__qualname__ + "." + target.rpartition(".")[2]
    full = f"{module}.{qualified}"
    if full == target:
        return None
    domain = env.get_domain("py")
    return domain.resolve_xref(env, node["refdoc"], app.builder, "obj", full, node, contnode)


def generate(app: Any) -> None:
    root = Path(app.srcdir)
    api_pages(root)
    cli_page(root)


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", generate)
    app.connect("autodoc-process-docstring", escape_bars)
    app.connect("missing-reference", resolve_alias)
    return {"parallel_read_safe": True, "version": "1"}

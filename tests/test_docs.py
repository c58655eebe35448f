"""The documentation documents everything public: every name of a package's ``__all__`` that
the site's API reference lists has a docstring (docs/_ext/ilic_reference.py), every command and
option of the command line has its help (the CLI reference is generated from it), every page of
the site is Markdown the site builds from, and the README stays one screen and a bit."""

from __future__ import annotations

import argparse
import importlib
import inspect
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs" / "_ext"))
import ilic_reference  # noqa: E402  (docs/_ext: the site's extension)


def public_objects() -> list[tuple[str, object]]:
    found = []
    for package in ilic_reference.PACKAGES:
        module = importlib.import_module(package)
        for name in getattr(module, "__all__", []):
            found.append((f"{package}.{name}", getattr(module, name)))
        for path in ilic_reference.modules_of(package):
            found.append((path, importlib.import_module(path)))
    return found


PUBLIC = public_objects()


@pytest.mark.parametrize(("name", "value"), PUBLIC, ids=[name for name, _ in PUBLIC])
def test_every_public_name_has_a_docstring(name, value) -> None:
    if not (inspect.isclass(value) or inspect.isroutine(value) or inspect.ismodule(value)):
        pytest.skip("a constant: documented by its module's comment")
    assert (inspect.getdoc(value) or "").strip(), f"{name} has no docstring"


def test_every_public_method_of_a_public_class_has_a_docstring() -> None:
    missing = []
    for name, value in public_objects():
        if not inspect.isclass(value) or not value.__module__.startswith("ilic"):
            continue
        for attribute, member in vars(value).items():
            if attribute.startswith("_") or not (inspect.isfunction(member)
                                                 or isinstance(member, property)):  # fmt: skip
                continue
            if not (inspect.getdoc(member) or "").strip():
                missing.append(f"{name}.{attribute}")
    assert not missing, f"public methods without a docstring: {missing}"


def test_every_command_and_option_has_its_help() -> None:
    from ilic.cli.main import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, command in commands.choices.items():
        assert (command.description or "").strip(), f"ilic {name} has no description"
        for action in command._actions:
            if isinstance(action, argparse._HelpAction) or not action.option_strings:
                continue
            assert (action.help or "").strip(), f"ilic {name} {action.option_strings[0]}"


def test_the_cli_reference_has_every_command_and_option(tmp_path) -> None:
    (tmp_path / "reference").mkdir()
    ilic_reference.cli_page(tmp_path)
    page = (tmp_path / "reference" / "cli.md").read_text()
    from ilic.cli.main import build_parser

    commands = next(a for a in build_parser()._actions
                    if isinstance(a, argparse._SubParsersAction))  # fmt: skip
    for name, command in commands.choices.items():
        assert f"## `ilic {name}`" in page
        for action in command._actions:
            for flag in action.option_strings:
                if flag not in ("-h", "--help"):
                    assert f"`{flag}`" in page, (name, flag)


def test_the_readme_is_one_screen_and_a_bit() -> None:
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 200, len(lines)


def test_every_site_page_is_in_a_table_of_contents() -> None:
    docs = ROOT / "docs"
    pages = {
        p.relative_to(docs).with_suffix("").as_posix()
        for p in docs.rglob("*.md")
        if not {"_build", "auto_examples", "reference"} & set(p.relative_to(docs).parts)
    }
    listed = {"index"}
    for page in docs.rglob("*.md"):
        text = page.read_text()
        for block in text.split("```{toctree}")[1:]:
            entries = block.split("```", 1)[0].splitlines()
            folder = page.relative_to(docs).parent
            for entry in entries:
                entry = entry.strip()
                if entry and not entry.startswith(":"):
                    listed.add((folder / entry).as_posix())
    assert pages - listed == set(), f"pages in no table of contents: {sorted(pages - listed)}"

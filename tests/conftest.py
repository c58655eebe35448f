"""Shared fixtures: robots are loaded once per test session (they are read-only here)."""

from __future__ import annotations

import os

import pytest

import ilic

# The tests' subprocesses (``python -m ilic.cli``, ``python -c``) import the installed ilic,
# never the source tree of the working directory: where ilic is installed from a checkout
# (not in editable mode), the tree lacks the compiled loop the installed package has.
os.environ["PYTHONSAFEPATH"] = "1"


@pytest.fixture(scope="session")
def tt3000() -> ilic.RobotModel:
    return ilic.load_robot("tt3000")


@pytest.fixture(scope="session")
def panda() -> ilic.RobotModel:
    return ilic.load_robot("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])


@pytest.fixture(scope="session")
def ur5() -> ilic.RobotModel:
    return ilic.load_robot("ur5")


#: Test modules that share the report's cached runs (ilic.experiments.report and
#: ilic.experiments.limits_study cache them per process): one worker runs them all.
SHARED_RUNS = {"test_readme", "test_limits"}


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Under pytest-xdist (``--dist loadgroup``), keep each test module on one worker (its
    module-scoped fixtures are computed once) and the modules of :data:`SHARED_RUNS`
    together."""
    for item in items:
        module = item.path.stem
        item.add_marker(pytest.mark.xdist_group("report" if module in SHARED_RUNS else module))

"""Shared fixtures: robots are loaded once per test session (they are read-only here)."""

from __future__ import annotations

import pytest

import ilic


@pytest.fixture(scope="session")
def tt3000() -> ilic.RobotModel:
    return ilic.load_robot("tt3000")


@pytest.fixture(scope="session")
def panda() -> ilic.RobotModel:
    return ilic.load_robot("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])


@pytest.fixture(scope="session")
def ur5() -> ilic.RobotModel:
    return ilic.load_robot("ur5")

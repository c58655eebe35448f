"""RobotModel: the TT3000 URDF against the closed form of eq. 58, RNEA/ABA inversion, bad input."""

from __future__ import annotations

import numpy as np
import pytest

import ilic
from ilic.errors import InputError, JointNotFoundError, RobotNotFoundError, UrdfError

# Assumed TT3000 parameters (robots/tt3000/ASSUMPTIONS.md).
M1, M2, M3, A2, A3, G = 15.0, 10.0, 5.0, 0.35, 0.30, 9.81


def eq58_mass_matrix(q: np.ndarray) -> np.ndarray:
    """M(q) of eq. 58, written out by hand."""
    c3 = np.cos(q[2])
    m22 = (M2 + M3) * A2**2 + M3 * A3**2 + 2 * M3 * A2 * A3 * c3
    m23 = M3 * A3**2 + M3 * A2 * A3 * c3
    return np.array([[M1 + M2 + M3, 0, 0], [0, m22, m23], [0, m23, M3 * A3**2]])


def eq58_nonlinear_effects(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """V(q, q̇) of eq. 58, written out by hand."""
    s3 = np.sin(q[2])
    return np.array(
        [
            (M1 + M2 + M3) * G,
            -M3 * A2 * A3 * s3 * (v[2] ** 2 + 2 * v[1] * v[2]),
            M3 * A2 * A3 * s3 * v[1] ** 2,
        ]
    )


def test_tt3000_equals_eq58(tt3000: ilic.RobotModel) -> None:
    rng = np.random.default_rng(58)
    assert tt3000.joint_names == ["joint1", "joint2", "joint3"]
    for _ in range(200):
        q = rng.uniform(tt3000.lower_limits, tt3000.upper_limits)
        v = rng.normal(scale=2.0, size=3)
        np.testing.assert_allclose(
            tt3000.mass_matrix(q), eq58_mass_matrix(q), rtol=1e-9, atol=1e-12
        )
        np.testing.assert_allclose(
            tt3000.nonlinear_effects(q, v), eq58_nonlinear_effects(q, v), rtol=1e-9, atol=1e-9
        )
        np.testing.assert_allclose(tt3000.gravity(q), [(M1 + M2 + M3) * G, 0, 0], rtol=1e-12)


def test_tt3000_limits_contain_paper_reference(tt3000: ilic.RobotModel) -> None:
    lowest = np.array([-0.045, 2.017, 1.385])
    highest = np.array([0.0, 2.617, 1.885])
    assert np.all(tt3000.lower_limits < lowest) and np.all(highest < tt3000.upper_limits)
    for frame in ("force_sensor", "ball_tip"):
        tt3000.frame_id(frame)


@pytest.mark.parametrize("fixture", ["tt3000", "panda", "ur5"])
def test_forward_dynamics_inverts_rnea(fixture: str, request: pytest.FixtureRequest) -> None:
    robot: ilic.RobotModel = request.getfixturevalue(fixture)
    rng = np.random.default_rng(2)
    for _ in range(20):
        q = rng.uniform(-1.0, 1.0, robot.nq)
        v, a, f = rng.normal(size=(3, robot.nv))
        tau = robot.inverse_dynamics(q, v, a)
        np.testing.assert_allclose(robot.forward_dynamics(q, v, tau - f, f_ext=f), a, atol=1e-8)
        mass = robot.mass_matrix(q)
        np.testing.assert_allclose(mass, mass.T)
        np.testing.assert_allclose(mass @ a + robot.nonlinear_effects(q, v), tau, atol=1e-8)


def test_panda_fingers_locked(panda: ilic.RobotModel) -> None:
    assert panda.nq == 7
    assert panda.joint_names == [f"panda_joint{i}" for i in range(1, 8)]


def test_armature_adds_rotor_inertia() -> None:
    plain = ilic.load_robot("tt3000")
    geared = ilic.load_robot("tt3000", armature=[0.0, 0.5, 0.2])
    q = np.array([0.0, 2.0, 1.5])
    np.testing.assert_allclose(
        geared.mass_matrix(q) - plain.mass_matrix(q), np.diag([0.0, 0.5, 0.2]), atol=1e-12
    )
    tau = np.array([1.0, 2.0, 3.0])
    v = np.zeros(3)
    expected = np.linalg.solve(geared.mass_matrix(q), tau - geared.nonlinear_effects(q, v))
    np.testing.assert_allclose(geared.forward_dynamics(q, v, tau), expected, atol=1e-10)


def test_unknown_robot_lists_known_names() -> None:
    with pytest.raises(
        RobotNotFoundError, match=r"unknown robot 'robby'.*known robots: tt3000, .*panda"
    ):
        ilic.load_robot("robby")


def test_missing_file() -> None:
    with pytest.raises(UrdfError, match=r"URDF file not found: .*nothing\.urdf"):
        ilic.load_robot("/tmp/does/not/exist/nothing.urdf")


def test_unknown_locked_joint_lists_joints() -> None:
    with pytest.raises(
        JointNotFoundError,
        match=r"robot 'panda' has no joint 'finger' to lock; joints: panda_joint1",
    ):
        ilic.load_robot("panda", locked_joints=["finger"])


def test_bad_arrays(tt3000: ilic.RobotModel) -> None:
    with pytest.raises(InputError, match=r"q must have shape \(3,\), got \(2,\)"):
        tt3000.mass_matrix([0.0, 1.0])
    with pytest.raises(InputError, match=r"v must be finite, got nan at v\[1\]"):
        tt3000.nonlinear_effects([0.0, 1.0, 1.0], [0.0, np.nan, 0.0])
    with pytest.raises(InputError, match=r"armature must have shape \(3,\), got \(2,\)"):
        ilic.load_robot("tt3000", armature=[1.0, 2.0])


def test_no_movable_joint(tmp_path) -> None:
    path = tmp_path / "static.urdf"
    path.write_text(
        '<robot name="static"><link name="a"/><link name="b"/>'
        '<joint name="j" type="fixed"><parent link="a"/><child link="b"/></joint></robot>'
    )
    with pytest.raises(UrdfError, match="no movable joint"):
        ilic.load_robot(path)

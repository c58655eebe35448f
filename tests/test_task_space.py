"""Task spaces: J against finite differences of h (eq. 4), J̇q̇ against d/dt(J q̇) along a
curve (eq. 25), f = JᵀF (eq. 5), axis selection and bad input."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ilic
from ilic.errors import FrameNotFoundError, InputError

TIP_FRAMES = {"tt3000": "ball_tip", "panda": "panda_hand", "ur5": "tool0"}


def task_spaces(robot: ilic.RobotModel, q0: np.ndarray) -> list[ilic.TaskSpace]:
    frame = TIP_FRAMES[robot.name]
    robot_data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, robot_data, q0)
    rotation = robot_data.oMf[robot.frame_id(frame)].rotation
    tilted = rotation @ pin.exp3(np.array([0.3, -0.2, 0.4]))  # keeps |φ| well below π
    return [
        ilic.JointSpace(robot),
        ilic.FramePosition(robot, frame),
        ilic.FramePose(robot, frame, reference_rotation=tilted),
        ilic.FramePose(robot, frame, axes=["z", "rx"], reference_rotation=tilted),
    ]


def random_state(robot: ilic.RobotModel, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    lower = np.maximum(robot.lower_limits, -2.5)
    upper = np.minimum(robot.upper_limits, 2.5)
    return rng.uniform(lower, upper), rng.normal(size=robot.nv)


@pytest.mark.parametrize("name", ["tt3000", "panda", "ur5"])
def test_jacobian_matches_finite_differences(name: str, request: pytest.FixtureRequest) -> None:
    robot: ilic.RobotModel = request.getfixturevalue(name)
    rng = np.random.default_rng(4)
    eps = 1e-6
    for _ in range(5):
        q, _ = random_state(robot, rng)
        for task in task_spaces(robot, q):
            columns = [
                (task.position(q + eps * e) - task.position(q - eps * e)) / (2 * eps)
                for e in np.eye(robot.nv)
            ]
            np.testing.assert_allclose(task.jacobian(q), np.array(columns).T, atol=1e-8)


@pytest.mark.parametrize("name", ["tt3000", "panda", "ur5"])
def test_jacobian_dot_times_v_matches_curve_derivative(
    name: str, request: pytest.FixtureRequest
) -> None:
    """Along q(t) = q + t q̇ (q̈ = 0): J̇q̇ = d/dt[J(q(t)) q̇] = d²/dt² h(q(t))."""
    robot: ilic.RobotModel = request.getfixturevalue(name)
    rng = np.random.default_rng(25)
    eps = 1e-5
    for _ in range(5):
        q, v = random_state(robot, rng)
        for task in task_spaces(robot, q):
            jdv = task.jacobian_dot_times_v(q, v)
            d_jv = (task.jacobian(q + eps * v) @ v - task.jacobian(q - eps * v) @ v) / (2 * eps)
            np.testing.assert_allclose(jdv, d_jv, atol=1e-6)
            h = 1e-4
            d2_h = (
                task.position(q + h * v) - 2 * task.position(q) + task.position(q - h * v)
            ) / h**2
            np.testing.assert_allclose(jdv, d2_h, atol=2e-5)


def test_kinematics_is_consistent(panda: ilic.RobotModel) -> None:
    rng = np.random.default_rng(3)
    q, v = random_state(panda, rng)
    task = ilic.FramePosition(panda, "panda_hand")
    kin = task.kinematics(q, v)
    np.testing.assert_allclose(kin.position, task.position(q))
    np.testing.assert_allclose(kin.jacobian, task.jacobian(q))
    np.testing.assert_allclose(kin.velocity, task.jacobian(q) @ v)


def test_joint_torque_is_virtual_work(ur5: ilic.RobotModel) -> None:
    """Eq. 5: the power of F on Ẋ equals the power of f = JᵀF on q̇."""
    rng = np.random.default_rng(5)
    q, v = random_state(ur5, rng)
    task = ilic.FramePosition(ur5, "tool0")
    force = rng.normal(size=3)
    assert np.dot(task.joint_torque(q, force), v) == pytest.approx(
        np.dot(force, task.velocity(q, v)), rel=1e-12
    )


def test_joint_space_is_identity(tt3000: ilic.RobotModel) -> None:
    task = ilic.JointSpace(tt3000)
    q = np.array([-0.02, 2.1, 1.7])
    np.testing.assert_array_equal(task.position(q), q)
    np.testing.assert_array_equal(task.jacobian(q), np.eye(3))
    assert task.units == ("m", "rad", "rad")
    assert task.axis_names == ("joint1", "joint2", "joint3")


def test_tt3000_tip_height_follows_joint1(tt3000: ilic.RobotModel) -> None:
    """The ball moves in z exactly with joint 1 (why the paper's contact is 'along joint 1')."""
    z = ilic.FramePosition(tt3000, "ball_tip", axes=["z"])
    base = z.position([0.0, 2.0, 1.5])[0]
    assert z.position([-0.03, 0.4, -1.0])[0] == pytest.approx(base - 0.03, abs=1e-12)


def test_make_task_space(panda: ilic.RobotModel) -> None:
    assert isinstance(ilic.make_task_space(panda, "joint"), ilic.JointSpace)
    task = ilic.make_task_space(panda, "frame:panda_hand@x,z")
    assert isinstance(task, ilic.FramePosition) and task.axis_names == ("x", "z")
    assert isinstance(ilic.make_task_space(panda, "frame:panda_hand:pose"), ilic.FramePose)
    with pytest.raises(InputError, match="task space must be 'joint'"):
        ilic.make_task_space(panda, "cartesian")


def test_bad_input(panda: ilic.RobotModel) -> None:
    with pytest.raises(
        FrameNotFoundError, match=r"robot 'panda' has no frame 'hand'; frames: universe"
    ):
        ilic.FramePosition(panda, "hand")
    with pytest.raises(InputError, match=r"unknown axis 'w'; axes: x, y, z"):
        ilic.FramePosition(panda, "panda_hand", axes=["w"])
    with pytest.raises(InputError, match=r"axes must be a non-empty selection without repeats"):
        ilic.FramePosition(panda, "panda_hand", axes=["x", "x"])
    task = ilic.FramePosition(panda, "panda_hand")
    with pytest.raises(InputError, match=r"force must have shape \(3,\), got \(6,\)"):
        task.joint_torque(np.zeros(7), np.zeros(6))
    with pytest.raises(InputError, match=r"q must be finite"):
        task.position([np.nan] * 7)


def test_pose_jacobian_dot_times_v_near_the_reference_rotation(ur5: ilic.RobotModel) -> None:
    """|φ| → 0 (the frame at its reference orientation): pin.Hlog3 is NaN at φ = 0 and
    inaccurate below ~2e-3 rad (pin 4.1); J̇q̇ must stay finite and equal d²/dt² h(q + t q̇)
    (Richardson-extrapolated second differences; pin.Jlog3 is too noisy there for d/dt(J q̇))."""
    rng = np.random.default_rng(7)
    q0, v = random_state(ur5, rng)
    data = ur5.model.createData()
    pin.framesForwardKinematics(ur5.model, data, q0)
    rotation = data.oMf[ur5.frame_id("tool0")].rotation.copy()
    task = ilic.FramePose(ur5, "tool0", reference_rotation=rotation)

    def second_difference(q: np.ndarray, h: float) -> np.ndarray:
        return (task.position(q + h * v) - 2 * task.position(q) + task.position(q - h * v)) / h**2

    for angle in (0.0, 1e-9, 1e-6, 1e-4, 2e-3, 5e-3):
        q = q0 + angle * rng.normal(size=ur5.nv) / np.sqrt(ur5.nv)
        jdv = task.jacobian_dot_times_v(q, v)
        assert np.all(np.isfinite(jdv))
        curve = (4 * second_difference(q, 5e-4) - second_difference(q, 1e-3)) / 3
        np.testing.assert_allclose(jdv, curve, atol=2e-8)

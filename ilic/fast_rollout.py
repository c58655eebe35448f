"""The trial loop of :func:`ilic.run_trial` without per-stage Python overhead.

Same method as the reference path in :mod:`ilic.simulator` (u held over each sample,
``substeps`` RK4 steps of (q, q̇) inside it, q̈ by Pinocchio's ABA), arranged for speed:

- the state y = (q, q̇) and the four RK4 slopes live in preallocated arrays and every
  stage is two in-place numpy operations plus the ABA call;
- the PD law's reference part K_v q̇_d + K_p q_d + m_k is computed for all samples at once;
- per RK4 stage the environment needs X only: joint space needs no kinematics, a frame
  position needs forward kinematics and the frame placement, and the Jacobian is
  computed only for stages in contact (J is needed for f = JᵀF);
- X, Ẋ, Ẍ and F at the samples are computed after the loop, from the recorded q, q̇, q̈.

It covers free space and unilateral planes without inertia (:class:`FreeSpace`,
:class:`CompliantSurface` with ``mass = 0``) on :class:`JointSpace`, :class:`FramePosition`
and :class:`FramePose` tasks (a pose task's plane must lie in the translation), with exact
sensing (encoders in the loop need the reference path); :func:`supports` says whether a
setup qualifies.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ilic.environment import CompliantSurface, FreeSpace
from ilic.errors import DivergenceError
from ilic.setup import Setup
from ilic.task_space import FramePose, FramePosition, JointSpace

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def supports(setup: Setup, encoders_in_loop: bool) -> bool:
    """Whether :func:`rollout` can run this setup (else use the reference path)."""
    environment, task = setup.environment, setup.task
    if encoders_in_loop:
        return False
    if isinstance(environment, FreeSpace):
        return isinstance(task, JointSpace | FramePosition | FramePose)
    if not isinstance(environment, CompliantSurface) or environment.mass != 0:
        return False
    if isinstance(task, FramePose):  # a plane in the translation (orientation free)
        return _world_normal(task, environment) is not None
    return isinstance(task, JointSpace | FramePosition)


def _world_normal(task: FramePosition | FramePose, plane: CompliantSurface) -> np.ndarray | None:
    """The plane's normal as a world vector on the frame's translation; None if the
    normal has components on orientation axes (φ of a pose task)."""
    normal = np.zeros(6)
    normal[list(task.axes)] = plane.normal
    return None if np.any(normal[3:]) else normal[:3]


DriveTorque = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def _drive_torque(setup: Setup) -> DriveTorque:
    """(q, q̇, u) → u + JᵀF(X, Ẋ), the torque that drives the arm (u itself out of contact).

    Small-array numpy calls cost about a microsecond each, as much as a 3-joint ABA, so
    the plane's penetration is computed on Python floats and the contact torque with
    output buffers."""
    environment, task = setup.environment, setup.task
    if isinstance(environment, FreeSpace):
        return lambda q, v, torque: torque
    assert isinstance(environment, CompliantSurface)
    offset, stiffness, damping = environment.offset, environment.stiffness, environment.damping
    multiply, add = np.multiply, np.add
    buffer = np.empty(setup.robot.nv)

    if isinstance(task, JointSpace):
        direction = np.zeros(setup.robot.nv)  # Jᵀn: X = S q, J = S (selected joints)
        direction[list(task.axes)] = environment.normal
        terms = [(int(j), float(direction[j])) for j in np.flatnonzero(direction)]
        if len(terms) == 1 and not damping:  # a plane across one joint (the TT3000's)
            ((j, c),) = terms

            def one_joint_drive(q: np.ndarray, v: np.ndarray, torque: np.ndarray) -> np.ndarray:
                depth = offset - c * q[j]
                if depth <= 0:
                    return torque
                buffer[:] = torque
                buffer[j] += c * stiffness * depth
                return buffer

            return one_joint_drive

        def joint_drive(q: np.ndarray, v: np.ndarray, torque: np.ndarray) -> np.ndarray:
            depth = offset - sum(c * q[j] for j, c in terms)
            if depth <= 0:
                return torque
            push = stiffness * depth
            if damping:
                push -= damping * sum(c * v[j] for j, c in terms)
                if push <= 0:
                    return torque
            multiply(direction, push, buffer)
            return add(buffer, torque, buffer)

        return joint_drive

    assert isinstance(task, FramePosition | FramePose)
    model, data, frame = setup.robot.model, setup.robot.model.createData(), task.frame_id
    normal = _world_normal(task, environment)  # n in world coordinates (unselected axes: 0)
    assert normal is not None  # checked by supports()
    n0, n1, n2 = normal.tolist()
    forward, update_frame = pin.forwardKinematics, pin.updateFramePlacement
    frame_jacobian, dot = pin.computeFrameJacobian, np.dot
    nonzero = np.flatnonzero(normal)
    axis = int(nonzero[0]) if len(nonzero) == 1 else None  # a plane normal to one world axis
    sign = float(normal[axis]) if axis is not None else 1.0  # nᵀJ = sign · J[axis]

    def frame_drive(q: np.ndarray, v: np.ndarray, torque: np.ndarray) -> np.ndarray:
        forward(model, data, q)
        x0, x1, x2 = update_frame(model, data, frame).translation.tolist()
        depth = offset - (n0 * x0 + n1 * x1 + n2 * x2)
        if depth <= 0:
            return torque
        jac = frame_jacobian(model, data, q, frame, _WORLD_ALIGNED)
        along = jac[axis] if axis is not None else dot(normal, jac[:3])  # nᵀJ / sign
        push = stiffness * depth
        if damping:
            push -= damping * sign * float(dot(along, v))
            if push <= 0:
                return torque
        multiply(along, sign * push, buffer)
        return add(buffer, torque, buffer)

    return frame_drive


def rollout(
    setup: Setup,
    m_k: np.ndarray,
    d_k: np.ndarray | None,
    q0: np.ndarray,
    v0: np.ndarray,
    trial: int,
) -> dict[str, np.ndarray]:
    """q, q̇, q̈, u at every sample (each (N, n)) of one trial from (q0, q̇0)."""
    settings = setup.settings
    n, count = setup.robot.nv, settings.samples
    substeps = settings.substeps
    h = settings.dt / substeps
    model, data = setup.robot.model, setup.robot.model.createData()
    aba, drive = pin.aba, _drive_torque(setup)
    multiply, add, subtract, dot = np.multiply, np.add, np.subtract, np.dot
    kp, kv = setup.gains.stiffness, setup.gains.damping
    joint = setup.joint_samples
    # u_i = K_v(q̇_d − q̇) + K_p(q_d − q) + m_k = reference_part_i − [K_p K_v] y
    reference_part = joint.velocity @ kv.T + joint.position @ kp.T + m_k
    feedback = np.hstack([kp, kv])
    if d_k is not None:
        reference_part = reference_part - d_k  # eq. 45: the torque the arm receives

    states = np.empty((count, 2 * n))
    accelerations = np.empty((count, n))
    applied = np.empty((count, n))  # u
    y = np.concatenate([q0, v0])
    y_q, y_v = y[:n], y[n:]
    scaled, increment = np.empty(2 * n), np.empty(2 * n)
    # One row per RK4 stage s: [q_s, q̇_s, q̈_s]. Row s holds the stage state y_s = (q_s, q̇_s)
    # and, right after it in memory, the slope k_s = (q̇_s, q̈_s): no copies between stages.
    stages = np.empty((4, 3 * n))
    y2, y3, y4 = (row[: 2 * n] for row in stages[1:])
    q2, q3, q4 = (row[:n] for row in stages[1:])
    v1, v2, v3, v4 = (row[n : 2 * n] for row in stages)
    a1, a2, a3, a4 = (row[2 * n :] for row in stages)
    k1, k2, k3 = (row[n:] for row in stages[:3])
    slopes = stages[:, n:]  # (4, 2n) k1..k4
    pd, torque = np.empty(n), np.empty(n)
    half = 0.5 * h
    weights = np.array([1.0, 2.0, 2.0, 1.0]) * (h / 6.0)
    limit2 = settings.runaway_speed**2

    for i in range(count):
        dot(feedback, y, pd)
        subtract(reference_part[i], pd, torque)
        applied[i] = torque if d_k is None else torque + d_k[i]
        states[i] = y
        first = aba(model, data, y_q, y_v, drive(y_q, y_v, torque))
        accelerations[i] = first
        if i == count - 1:
            break
        for step in range(substeps):
            v1[:] = y_v
            a1[:] = first if step == 0 else aba(model, data, y_q, y_v, drive(y_q, y_v, torque))
            add(y, multiply(k1, half, scaled), y2)
            a2[:] = aba(model, data, q2, v2, drive(q2, v2, torque))
            add(y, multiply(k2, half, scaled), y3)
            a3[:] = aba(model, data, q3, v3, drive(q3, v3, torque))
            add(y, multiply(k3, h, scaled), y4)
            a4[:] = aba(model, data, q4, v4, drive(q4, v4, torque))
            add(y, dot(weights, slopes, increment), y)
        if not dot(y_v, y_v) <= limit2:  # NaN, or a joint may be too fast
            _raise_divergence(setup, y, n, i + 1, trial)
    return {
        "q": np.ascontiguousarray(states[:, :n]),
        "v": np.ascontiguousarray(states[:, n:]),
        "a": accelerations,
        "u": applied,
    }


def _raise_divergence(setup: Setup, y: np.ndarray, n: int, sample: int, trial: int) -> None:
    """Raise DivergenceError for a non-finite state or a runaway joint (else return)."""
    settings = setup.settings
    time = settings.time[sample]
    where = f"trial {trial} diverged at t = {time:.4f} s (sample {sample} of {settings.samples})"
    if not np.all(np.isfinite(y)):
        raise DivergenceError(f"{where}: the state is not finite")
    speeds = np.abs(y[n:])
    if speeds.max() > settings.runaway_speed:
        j = int(np.argmax(speeds))
        raise DivergenceError(
            f"{where}: {setup.robot.joint_names[j]} speed {y[n + j]:.4g} exceeds "
            f"runaway_speed {settings.runaway_speed:g}"
        )

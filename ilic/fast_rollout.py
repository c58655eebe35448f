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
:class:`CompliantSurface` with ``mass = 0``) on :class:`JointSpace` and
:class:`FramePosition` tasks, with exact sensing (encoders in the loop need the
reference path); :func:`supports` says whether a setup qualifies.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from ilic.environment import CompliantSurface, FreeSpace
from ilic.errors import DivergenceError
from ilic.setup import Setup
from ilic.task_space import FramePosition, JointSpace

_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def supports(setup: Setup, encoders_in_loop: bool) -> bool:
    """Whether :func:`rollout` can run this setup (else use the reference path)."""
    environment = setup.environment
    plane = isinstance(environment, CompliantSurface) and environment.mass == 0
    return (
        not encoders_in_loop
        and (plane or isinstance(environment, FreeSpace))
        and isinstance(setup.task, JointSpace | FramePosition)
    )


def _contact_torque(setup: Setup) -> Callable[[np.ndarray, np.ndarray], np.ndarray | None]:
    """(q, q̇) → the environment's joint torque JᵀF, or None out of contact."""
    environment, task = setup.environment, setup.task
    if isinstance(environment, FreeSpace):
        return lambda q, v: None
    assert isinstance(environment, CompliantSurface)
    normal, offset = environment.normal, environment.offset
    stiffness, damping = environment.stiffness, environment.damping
    rows = list(task.axes)
    model, data = setup.robot.model, setup.robot.model.createData()

    if isinstance(task, JointSpace):
        nv = setup.robot.nv
        selection = np.eye(nv)[rows]  # X = S q, J = S
        direction = selection.T @ normal  # Jᵀ n, constant
        axes = np.flatnonzero(direction)
        if len(axes) == 1 and not damping:  # a plane across one joint (the TT3000's)
            j, sign = int(axes[0]), float(direction[axes[0]])

            def one_joint_torque(q: np.ndarray, v: np.ndarray) -> np.ndarray | None:
                depth = offset - sign * q[j]
                return direction * (stiffness * depth) if depth > 0 else None

            return one_joint_torque

        def joint_torque(q: np.ndarray, v: np.ndarray) -> np.ndarray | None:
            depth = offset - float(direction @ q)
            if depth <= 0:
                return None
            push = stiffness * depth - (damping * float(direction @ v) if damping else 0.0)
            return direction * push if push > 0 else None

        return joint_torque

    frame = task.frame_id
    forward, update_frame = pin.forwardKinematics, pin.updateFramePlacement
    frame_jacobian = pin.computeFrameJacobian

    def frame_torque(q: np.ndarray, v: np.ndarray) -> np.ndarray | None:
        forward(model, data, q)
        x = update_frame(model, data, frame).translation[rows]
        depth = offset - float(normal @ x)
        if depth <= 0:
            return None
        jac = frame_jacobian(model, data, q, frame, _WORLD_ALIGNED)[:3][rows]
        push = stiffness * depth - (damping * float(normal @ (jac @ v)) if damping else 0.0)
        return jac.T @ (normal * push) if push > 0 else None

    return frame_torque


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
    n, count, dt = setup.robot.nv, settings.samples, settings.dt
    substeps = settings.substeps
    h = dt / substeps
    model, data = setup.robot.model, setup.robot.model.createData()
    aba = pin.aba
    contact_torque = _contact_torque(setup)
    kp, kv = setup.gains.stiffness, setup.gains.damping
    joint = setup.joint_samples
    # u_i = K_v(q̇_d − q̇) + K_p(q_d − q) + m_k = reference_part_i − [K_p K_v] y
    reference_part = joint.velocity @ kv.T + joint.position @ kp.T + m_k
    feedback = np.hstack([kp, kv])
    if d_k is not None:
        reference_part = reference_part - d_k  # eq. 45: the torque the arm receives

    states = np.empty((count, 2 * n))
    accelerations = np.empty((count, n))
    torques_u = np.empty((count, n))
    y = np.concatenate([q0, v0])
    stage = np.empty(2 * n)  # y at an RK4 stage
    slopes = np.empty((4, 2 * n))  # k1..k4 = (q̇, q̈) at the stages
    half, full = 0.5 * h, h
    weights = np.array([1.0, 2.0, 2.0, 1.0]) * (h / 6.0)
    limit2 = settings.runaway_speed**2
    y_q, y_v, stage_q, stage_v = y[:n], y[n:], stage[:n], stage[n:]

    def acceleration(q: np.ndarray, v: np.ndarray, torque: np.ndarray) -> np.ndarray:
        extra = contact_torque(q, v)
        return aba(model, data, q, v, torque if extra is None else torque + extra)

    for i in range(count):
        torque = reference_part[i] - feedback @ y
        # the applied torque u excludes the disturbance: u = torque + d
        torques_u[i] = torque if d_k is None else torque + d_k[i]
        states[i] = y
        first = acceleration(y_q, y_v, torque)
        accelerations[i] = first
        if i == count - 1:
            break
        for step in range(substeps):
            slopes[0, :n] = y_v
            slopes[0, n:] = first if step == 0 else acceleration(y_q, y_v, torque)
            for s, c in ((1, half), (2, half), (3, full)):
                np.multiply(slopes[s - 1], c, out=stage)
                stage += y
                slopes[s, :n] = stage_v
                slopes[s, n:] = acceleration(stage_q, stage_v, torque)
            y += weights @ slopes
        if not float(y_v @ y_v) <= limit2:  # NaN, or a joint may be too fast
            _raise_divergence(setup, y, n, i + 1, trial)
    return {
        "q": np.ascontiguousarray(states[:, :n]),
        "v": np.ascontiguousarray(states[:, n:]),
        "a": accelerations,
        "u": torques_u,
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

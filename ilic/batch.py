"""Many independent trials stepped together: a sweep over gains, seeds or initial errors.

All setups share one robot, grid and integrator; each keeps its own gains, reference,
feedforward, environment and perturbations. Each RK4 stage is one call to Pinocchio's
``abaInParallel`` over the whole batch (a ``ModelPool``, all cores), and the PD law,
contact forces and RK4 arithmetic are numpy operations over the batch — so the per-trial
Python overhead of :func:`ilic.run_trial` is paid once per batch. The batched path covers
X = q tasks with free space or compliant surfaces without inertia and no sensing; any
other setup raises InputError (run it with :func:`ilic.run_trial`). Results equal
:func:`ilic.run_trial` to rounding (tests/test_batch.py).
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from ilic import _validation as check
from ilic.environment import CompliantSurface, FreeSpace
from ilic.errors import DivergenceError, IlicError, InputError
from ilic.learning import UpdateLaw, new_history
from ilic.records import History, TrialRecord
from ilic.setup import Setup
from ilic.task_space import JointSpace


def _check_batch(setups: Sequence[Setup]) -> None:
    if not setups:
        raise InputError("setups must not be empty")
    first = setups[0]
    for b, setup in enumerate(setups):
        where = f"setups[{b}]"
        if setup.robot is not first.robot:
            raise InputError(
                f"{where} uses another RobotModel than setups[0] ({setup.robot.name!r}): a batch "
                "is simulated on one model, so build every setup on the same RobotModel"
            )
        if setup.settings != first.settings:
            raise InputError(f"{where} has settings {setup.settings}, setups[0] {first.settings}")
        if not isinstance(setup.task, JointSpace) or list(setup.task.axes) != list(
            range(setup.robot.nv)
        ):
            raise InputError(f"{where}: the batched path needs X = q on all joints")
        env = setup.environment
        if not isinstance(env, FreeSpace | CompliantSurface) or getattr(env, "mass", 0.0):
            raise InputError(
                f"{where}: the batched path handles free space and compliant surfaces without "
                f"inertia, got {type(env).__name__}"
            )
        if setup.sensing is not None and setup.sensing.active:
            raise InputError(f"{where}: the batched path does not model sensing")


def run_trials(
    setups: Sequence[Setup],
    feedforwards: Sequence[np.ndarray | None] | None = None,
    *,
    trial: int = 0,
    threads: int | None = None,
) -> list[TrialRecord]:
    """One trial of every setup at once; ``feedforwards[b]`` is m_k of setup b (default 0)."""
    _check_batch(setups)
    first = setups[0]
    settings = first.settings
    count, n, dt = settings.samples, first.robot.nv, settings.dt
    batch = len(setups)
    threads = threads or os.cpu_count() or 1
    pool = pin.ModelPool(first.robot.model, batch)
    m_all = np.zeros((batch, count, n))
    if feedforwards is not None:
        if len(feedforwards) != batch:
            raise InputError(
                f"need one feedforward per setup: {batch} setups, {len(feedforwards)} feedforwards"
            )
        for b, m in enumerate(feedforwards):
            if m is not None:
                m_all[b] = check.samples(m, count, n, f"feedforwards[{b}]")
    kp = np.stack([s.gains.stiffness for s in setups])
    kv = np.stack([s.gains.damping for s in setups])
    q_ref = np.stack([s.joint_samples.position for s in setups])
    v_ref = np.stack([s.joint_samples.velocity for s in setups])
    normal = np.zeros((batch, n))
    offset, stiffness, damping = (np.zeros(batch) for _ in range(3))
    for b, s in enumerate(setups):
        if isinstance(s.environment, CompliantSurface):
            env = s.environment
            normal[b], offset[b], stiffness[b], damping[b] = (
                env.normal,
                env.offset,
                env.stiffness,
                env.damping,
            )
    q, v = np.empty((batch, n)), np.empty((batch, n))
    disturbance = np.zeros((batch, count, n))
    noise = [None] * batch
    for b, s in enumerate(setups):
        q[b], v[b] = s.initial_state
        if s.perturbations is not None and s.perturbations.active:
            drawn = s.perturbations.draw(trial, q[b], v[b], count, dt, n)
            q[b], v[b] = drawn.initial_position, drawn.initial_velocity
            if drawn.dynamics is not None:
                disturbance[b] = drawn.dynamics
            noise[b] = drawn.noise

    # u_i = K_v(q̇_d − q̇) + K_p(q_d − q) + m_k = reference_part_i − [K_p K_v] y (as
    # ilic.fast_rollout), with d_k subtracted for the torque the arm receives (eq. 45)
    reference_part = (
        np.einsum("bij,btj->bti", kv, v_ref) + np.einsum("bij,btj->bti", kp, q_ref) + m_all
    )
    driving_part = reference_part - disturbance
    feedback = np.concatenate([kp, kv], axis=2)  # (B, n, 2n)
    spring = stiffness[:, None] * normal  # k n per trial
    damped = bool(np.any(damping))
    multiply, add, subtract, maximum = np.multiply, np.add, np.subtract, np.maximum

    def contact_force(q: np.ndarray, v: np.ndarray, force_out: np.ndarray) -> None:
        """force_out = k_E of each trial's plane (it pushes, never pulls), (B, n)."""
        depth = offset - (q * normal).sum(axis=1)
        if damped:
            push = stiffness * depth - damping * (v * normal).sum(axis=1)
            push = np.where(depth > 0, maximum(push, 0.0), 0.0)
            multiply(push[:, None], normal, force_out)
        else:
            multiply(maximum(depth, 0.0)[:, None], spring, force_out)

    force, drive_torque = np.empty((batch, n)), np.empty((batch, n))

    def acceleration(q: np.ndarray, v: np.ndarray, torque: np.ndarray, out: np.ndarray) -> None:
        contact_force(q, v, force)
        add(torque, force, drive_torque)
        out[:] = pin.abaInParallel(threads, pool, q.T, v.T, drive_torque.T).T

    out = {k: np.empty((batch, count, n)) for k in ("q", "v", "a", "u", "force")}
    h = dt / settings.substeps
    half = 0.5 * h
    weights = np.array([1.0, 2.0, 2.0, 1.0]) * (h / 6.0)
    y = np.concatenate([q, v], axis=1)  # (B, 2n)
    y_q, y_v = y[:, :n], y[:, n:]
    # one block per RK4 stage: [q_s, q̇_s, q̈_s]; y_s = (q_s, q̇_s), slope k_s = (q̇_s, q̈_s)
    stages = np.empty((4, batch, 3 * n))
    y2, y3, y4 = (block[:, : 2 * n] for block in stages[1:])
    q2, q3, q4 = (block[:, :n] for block in stages[1:])
    v1, v2, v3, v4 = (block[:, n : 2 * n] for block in stages)
    a1, a2, a3, a4 = (block[:, 2 * n :] for block in stages)
    k1, k2, k3 = (block[:, n:] for block in stages[:3])
    scaled, torque = np.empty((batch, 2 * n)), np.empty((batch, n))
    limit = settings.runaway_speed
    for i in range(count):
        subtract(driving_part[:, i], np.matmul(feedback, y[:, :, None])[:, :, 0], torque)
        acceleration(y_q, y_v, torque, a1)
        out["q"][:, i], out["v"][:, i], out["a"][:, i] = y_q, y_v, a1
        out["u"][:, i], out["force"][:, i] = torque + disturbance[:, i], force
        if i == count - 1:
            break
        for step in range(settings.substeps):
            v1[:] = y_v
            if step:
                acceleration(y_q, y_v, torque, a1)
            add(y, multiply(k1, half, scaled), y2)
            acceleration(q2, v2, torque, a2)
            add(y, multiply(k2, half, scaled), y3)
            acceleration(q3, v3, torque, a3)
            add(y, multiply(k3, h, scaled), y4)
            acceleration(q4, v4, torque, a4)
            y += np.tensordot(weights, stages[:, :, n:], axes=1)
        speed = np.abs(y_v).max(axis=1)
        bad = ~np.isfinite(speed) | (speed > limit)
        if bad.any():
            b = int(np.argmax(bad))
            raise DivergenceError(
                f"setups[{b}]: trial {trial} diverged at t = {settings.time[i + 1]:.4f} s "
                f"(sample {i + 1} of {count})"
            )
    records = []
    for b, s in enumerate(setups):
        ref = s.task_samples
        x, xd, xdd, force = out["q"][b], out["v"][b], out["a"][b], out["force"][b]
        w = s.impedance.error(x, xd, xdd, force, ref.position, ref.velocity, ref.acceleration,
                              form=s.error_form, desired_force=s.desired_force)  # fmt: skip
        w_measured = w if noise[b] is None else w + noise[b]
        records.append(TrialRecord(
            time=settings.time, q=x, v=xd, a=xdd, x=x.copy(), xd=xd.copy(), xdd=xdd.copy(),
            force=force, u=out["u"][b], m=m_all[b], w=w, w_measured=w_measured,
            contact=np.any(force != 0, axis=1),
        ))  # fmt: skip
    return records


def learn_many(
    setups: Sequence[Setup],
    laws: Sequence[UpdateLaw],
    trials: int,
    *,
    threads: int | None = None,
    progress: bool = False,
) -> list[History]:
    """:func:`ilic.learn` for every (setup, law) pair, all trials stepped together."""
    if len(laws) != len(setups):
        raise InputError(f"need one law per setup: {len(setups)} setups, {len(laws)} laws")
    if not isinstance(trials, int) or trials < 1:
        raise InputError(f"trials must be an integer >= 1, got {trials!r}")
    histories = [new_history(s, law) for s, law in zip(setups, laws, strict=True)]
    feedforwards: list[np.ndarray | None] = [None] * len(setups)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=trials, unit="trial", desc=f"learning x{len(setups)}")
    for k in range(trials):
        try:
            records = run_trials(setups, feedforwards, trial=k, threads=threads)
        except IlicError as e:
            for history in histories:
                history.failure = f"trial {k}: {e}"
            raise
        for b, record in enumerate(records):
            histories[b].append(record)
            feedforwards[b] = laws[b].update(record, setups[b].settings.sampling_rate)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return histories

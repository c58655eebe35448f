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

    def contact_force(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        depth = offset - np.einsum("bn,bn->b", normal, q)
        push = stiffness * depth - damping * np.einsum("bn,bn->b", normal, v)
        push = np.where(depth > 0, np.maximum(push, 0.0), 0.0)
        return push[:, None] * normal

    def acceleration(
        q: np.ndarray, v: np.ndarray, torque: np.ndarray, force: np.ndarray | None = None
    ) -> np.ndarray:
        drive = torque + (contact_force(q, v) if force is None else force)
        return pin.abaInParallel(threads, pool, q.T.copy(), v.T.copy(), drive.T.copy()).T

    out = {k: np.empty((batch, count, n)) for k in ("q", "v", "a", "u", "force")}
    h = dt / settings.substeps
    for i in range(count):
        u = (
            np.einsum("bij,bj->bi", kv, v_ref[:, i] - v)
            + np.einsum("bij,bj->bi", kp, q_ref[:, i] - q)
            + m_all[:, i]
        )
        torque = u - disturbance[:, i]
        force = contact_force(q, v)
        a1 = acceleration(q, v, torque, force)
        out["q"][:, i], out["v"][:, i], out["a"][:, i], out["u"][:, i] = q, v, a1, u
        out["force"][:, i] = force
        if i == count - 1:
            break
        for step in range(settings.substeps):
            if step:
                a1 = acceleration(q, v, torque)
            q2, v2 = q + 0.5 * h * v, v + 0.5 * h * a1
            a2 = acceleration(q2, v2, torque)
            q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * a2
            a3 = acceleration(q3, v3, torque)
            q4, v4 = q + h * v3, v + h * a3
            a4 = acceleration(q4, v4, torque)
            q = q + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
            v = v + h / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        speed = np.abs(v).max(axis=1)
        bad = ~np.isfinite(speed) | (speed > settings.runaway_speed)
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

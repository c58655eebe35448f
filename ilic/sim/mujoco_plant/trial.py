"""One trial on the MuJoCo plant: ilic's controller, MuJoCo's arm and contact.

At each sample t_i = i/f_s the controller computes u_i = K_v(q̇_d − q̇) + K_p(q_d − q) + m_k
(eq. 7; from the encoders' q and the on-line velocity estimate where the setup senses, as
on ilic's engine), and the drives receive u_{i−d} (u_0 before the first command arrives:
the controller's output queue, d the plant's delay), which MuJoCo's motors clamp at their
``ctrlrange`` and hold over the sample while MuJoCo takes its steps (zero-order hold). The
record is the same :class:`~ilic.sim.record.TrialRecord` as ilic's engine writes: the state
and q̈ at the samples (MuJoCo's ``qacc``), X, Ẋ, Ẍ by the task's kinematics, and F the
contact force MuJoCo computed, as a sensor at the task's frame reports it
(:meth:`ilic.tasks.TaskSpace.contact_force`: for X = q the generalised force J_pᵀ f on every
joint, surface friction included); the force sensor and ŵ are the setup's, as on ilic's
engine. Nothing of MuJoCo's state reaches the learner except through that record's log.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ilic.errors import DivergenceError
from ilic.sim.arm_in_contact import ArmInContact
from ilic.sim.mujoco_plant.arm import MujocoArm, set_state
from ilic.sim.record import TrialRecord
from ilic.sim.recording import task_motion, trial_record
from ilic.sim.sensing import OnlineVelocity
from ilic.sim.setup import Setup
from ilic.sim.trial_inputs import TrialInputs


def mujoco_trial(setup: Setup, inputs: TrialInputs, trial: int) -> TrialRecord:
    """The trial of :func:`ilic.run_trial` on the MuJoCo plant (module docstring)."""
    import mujoco

    arm = setup.mujoco_arm
    assert arm is not None  # run_trial sends MuJoCo's plants only
    model = arm.model
    data = mujoco.MjData(model)
    settings = setup.settings
    n, count, dt = setup.robot.nv, settings.samples, settings.dt
    m_k, d_k, sensing = inputs.m_k, inputs.d_k, inputs.sensing
    encoders = None if sensing is None else sensing.encoders
    q, v = inputs.q.copy(), inputs.v.copy()
    set_state(arm, data, q, v)
    if encoders is not None:
        online = OnlineVelocity(
            setup.joint_samples.velocity[0], encoders.measure(q), dt, sensing.velocity_cutoff_hz
        )
    delay = setup.plant_model.delay
    kp, kv = setup.gains.stiffness, setup.gains.damping
    joint = setup.joint_samples
    limit = settings.runaway_speed
    out = {name: np.empty((count, n)) for name in ("q", "v", "a", "u", "applied")}
    out["saturated"] = np.zeros((count, n), dtype=bool)
    force = np.zeros((count, setup.task.dim))
    contact = np.zeros(count, dtype=bool)
    effort = arm.effort_limit
    qpos, dof, actuator = _index(arm.qpos), _index(arm.dof), _index(arm.actuator)
    for i in range(count):
        if encoders is None:
            u = kv @ (joint.velocity[i] - v) + kp @ (joint.position[i] - q) + m_k[i]
        else:  # the controller sees only quantised positions and its velocity estimate
            q_seen = encoders.measure(q)
            v_seen = online.update(q_seen) if i else online.estimate
            u = kv @ (joint.velocity[i] - v_seen) + kp @ (joint.position[i] - q_seen) + m_k[i]
        out["u"][i] = u
        command = out["u"][i - delay if i >= delay else 0]
        data.ctrl[actuator] = command
        if d_k is not None:  # eq. 45: M q̈ + N + d = m + f
            data.qfrc_applied[dof] = -d_k[i]
        mujoco.mj_forward(model, data)
        out["q"][i], out["v"][i], out["a"][i] = q, v, data.qacc[dof]
        out["applied"][i] = data.actuator_force[actuator]
        out["saturated"][i] = np.abs(command) > effort
        if arm.surface_geom is not None and data.ncon:
            force[i] = task_contact_force(arm, setup, data, q)
            contact[i] = bool(np.any(force[i] != 0))
        if i == count - 1:
            break
        mujoco.mj_step(model, data, nstep=arm.substeps)
        q, v = data.qpos[qpos].copy(), data.qvel[dof].copy()
        _check_state(setup, data, q, v, trial, i + 1, limit)
    task_out = task_motion(ArmInContact(setup), out, count)
    task_out["force"] = force
    return trial_record(setup, sensing, inputs.noise, trial, m_k, out, task_out, contact)


def _index(addresses: np.ndarray) -> slice | np.ndarray:
    """A slice where MuJoCo's addresses of ilic's joints are contiguous (the usual case:
    views instead of copies in the loop), else the addresses."""
    start = int(addresses[0])
    if np.array_equal(addresses, np.arange(start, start + len(addresses))):
        return slice(start, start + len(addresses))
    return addresses


def task_contact_force(arm: MujocoArm, setup: Setup, data: Any, q: np.ndarray) -> np.ndarray:
    """F (m,): the contacts between the contact geoms and the surface, each the force on the
    robot at its contact point (MuJoCo's ``mj_contactForce``, the contact frame turned into
    the world's axes), mapped into the task's coordinates."""
    import mujoco

    total = np.zeros(setup.task.dim)
    wrench = np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        geoms = contact.geom
        if arm.surface_geom not in geoms:
            continue
        mujoco.mj_contactForce(arm.model, data, i, wrench)
        frame = contact.frame.reshape(3, 3)  # rows: normal (geom1 → geom2), tangents
        on_second = frame.T @ wrench[:3]  # the force on geom2, world axes
        on_robot = on_second if geoms[1] != arm.surface_geom else -on_second
        total += setup.task.contact_force(q, arm.contact_frame_id, contact.pos, on_robot)
    return total


def _check_state(
    setup: Setup, data: Any, q: np.ndarray, v: np.ndarray, trial: int, i: int, limit: float
) -> None:
    """DivergenceError where the state is not finite, a joint runs away or MuJoCo warned of a
    bad acceleration (it then resets the state)."""
    import mujoco

    fastest = float(np.abs(v).max())
    finite = np.isfinite(q.sum())
    warned = data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
    if fastest <= limit and finite and not warned:
        return
    count = setup.settings.samples
    where = (f"trial {trial} diverged at t = {i / setup.settings.sampling_rate:.4f} s (sample "
             f"{i} of {count})")  # fmt: skip
    if warned or not finite or not np.isfinite(fastest):
        raise DivergenceError(f"{where}: the state is not finite (MuJoCo)")
    j = int(np.argmax(np.abs(v)))
    raise DivergenceError(
        f"{where}: {setup.robot.joint_names[j]} speed {v[j]:.4g} exceeds runaway_speed "
        f"{limit:g} (MuJoCo)"
    )

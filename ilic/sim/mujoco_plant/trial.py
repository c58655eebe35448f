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
from ilic.tasks.joint_space import JointSpace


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
    set_state(arm, data, inputs.q, inputs.v)
    if encoders is not None:
        online = OnlineVelocity(
            setup.joint_samples.velocity[0], encoders.measure(inputs.q), dt,
            sensing.velocity_cutoff_hz,
        )  # fmt: skip
    delay = setup.plant_model.delay
    kp, kv = setup.gains.stiffness, setup.gains.damping
    joint = setup.joint_samples
    # u_i = K_v(q̇_d − q̇) + K_p(q_d − q) + m_k = feed_i − K_v q̇ − K_p q (eq. 7)
    feed = joint.velocity @ kv.T + joint.position @ kp.T + m_k
    limit = settings.runaway_speed
    out = {name: np.empty((count, n)) for name in ("q", "v", "a", "u", "applied")}
    force = np.zeros((count, setup.task.dim))
    qs, vs, accelerations, commands = out["q"], out["v"], out["a"], out["u"]
    qpos, dof, actuator = _index(arm.qpos), _index(arm.dof), _index(arm.actuator)
    contact_force = ContactForce(arm, setup)
    disturbance = None if d_k is None else -d_k
    for i in range(count):
        q, v = qs[i], vs[i]
        q[:], v[:] = data.qpos[qpos], data.qvel[dof]
        if encoders is None:
            u = feed[i] - kv @ v - kp @ q
        else:  # the controller sees only quantised positions and its velocity estimate
            q_seen = encoders.quantize(q)
            v_seen = online.update(q_seen) if i else online.estimate
            u = feed[i] - kv @ v_seen - kp @ q_seen
        commands[i] = u
        data.ctrl[actuator] = commands[i - delay] if i >= delay else commands[0]
        if disturbance is not None:  # eq. 45: M q̈ + N + d = m + f
            data.qfrc_applied[dof] = disturbance[i]
        mujoco.mj_forward(model, data)
        accelerations[i] = data.qacc[dof]
        out["applied"][i] = data.actuator_force[actuator]
        if data.ncon:
            force[i] = contact_force(data, q)
        if i == count - 1:
            break
        mujoco.mj_step(model, data, nstep=arm.substeps)
        if not np.abs(data.qvel).max() <= limit:
            _diverged(setup, data, trial, i + 1, limit, arm)
    _check_warnings(setup, data, trial)
    delayed = np.vstack([np.repeat(commands[:1], min(delay, count), axis=0),
                         commands[: count - delay]])  # fmt: skip
    out["saturated"] = np.abs(delayed) > arm.effort_limit
    contact = np.any(force != 0, axis=1)
    task_out = task_motion(ArmInContact(setup), out, count)
    task_out["force"] = force
    return trial_record(setup, sensing, inputs.noise, trial, m_k, out, task_out, contact)


class ContactForce:
    """F (m,) at one sample: the contacts between the contact geoms and the surface, each
    the force on the robot at its contact point (MuJoCo's ``mj_contactForce``, the contact
    frame turned into the world's axes), in the task's coordinates: for X = q the generalised
    force J_pᵀ f with J_p MuJoCo's Jacobian of the contact point (``mj_jac``), else
    :meth:`ilic.tasks.TaskSpace.contact_force`."""

    def __init__(self, arm: MujocoArm, setup: Setup) -> None:
        self.arm, self.task = arm, setup.task
        self.surface = arm.surface_geom
        self.wrench = np.zeros(6)
        self.jacobian = np.zeros((3, arm.model.nv))
        self.body = int(arm.model.geom_bodyid[arm.contact_geoms[0]]) if arm.contact_geoms else 0
        self.joint_space = isinstance(setup.task, JointSpace)
        rows = arm.dof[list(setup.task.axes)] if self.joint_space else np.zeros(0, int)
        contiguous = len(rows) and np.array_equal(rows, np.arange(rows[0], rows[0] + len(rows)))
        self.rows = slice(int(rows[0]), int(rows[0]) + len(rows)) if contiguous else rows
        self.dim = setup.task.dim

    def __call__(self, data: Any, q: np.ndarray) -> np.ndarray:
        import mujoco

        total = np.zeros(self.dim)
        contacts = data.contact
        pairs, frames, points = contacts.geom, contacts.frame, contacts.pos
        for i in range(data.ncon):
            first, second = pairs[i]
            if self.surface != first and self.surface != second:
                continue
            mujoco.mj_contactForce(self.arm.model, data, i, self.wrench)
            frame = frames[i].reshape(3, 3)  # rows: normal (geom1 → geom2), tangents
            on_robot = frame.T @ self.wrench[:3]  # the force on geom2, world axes
            if second == self.surface:
                on_robot = -on_robot
            point = points[i]
            if self.joint_space:
                mujoco.mj_jac(self.arm.model, data, self.jacobian, None, point, self.body)
                total += self.jacobian[:, self.rows].T @ on_robot
            else:
                total += self.task.contact_force(q, self.arm.contact_frame_id, point, on_robot)
        return total


def _index(addresses: np.ndarray) -> slice | np.ndarray:
    """A slice where MuJoCo's addresses of ilic's joints are contiguous (the usual case:
    views instead of copies in the loop), else the addresses."""
    start = int(addresses[0])
    if np.array_equal(addresses, np.arange(start, start + len(addresses))):
        return slice(start, start + len(addresses))
    return addresses


def _diverged(setup: Setup, data: Any, trial: int, i: int, limit: float, arm: MujocoArm) -> None:
    """Raise DivergenceError: the state is not finite or a joint runs away at sample i."""
    where = (f"trial {trial} diverged at t = {i / setup.settings.sampling_rate:.4f} s (sample "
             f"{i} of {setup.settings.samples})")  # fmt: skip
    v = np.array(data.qvel[arm.dof])
    if not np.all(np.isfinite(v)) or not np.all(np.isfinite(data.qpos)):
        raise DivergenceError(f"{where}: the state is not finite (MuJoCo)")
    j = int(np.argmax(np.abs(v)))
    raise DivergenceError(
        f"{where}: {setup.robot.joint_names[j]} speed {v[j]:.4g} exceeds runaway_speed "
        f"{limit:g} (MuJoCo)"
    )


def _check_warnings(setup: Setup, data: Any, trial: int) -> None:
    """DivergenceError where MuJoCo met a bad acceleration during the trial (it then resets
    the state to its reference pose, which would pass for a trial)."""
    import mujoco

    warning = data.warning[mujoco.mjtWarning.mjWARN_BADQACC]
    if warning.number:
        raise DivergenceError(
            f"trial {trial} diverged: MuJoCo's acceleration was not finite at t = "
            f"{data.time:.4f} s and it reset the state ({warning.number} times)"
        )

"""One trial of eqs. 2 and 7 with the environment of eq. 6, sampled like a real controller.

The controller computes u_i = K_v(q̇_d − q̇) + K_p(q_d − q) + m_k at t_i = i/f_s and
holds it until t_{i+1} (zero-order hold). Inside a sample the arm and the environment are
integrated together with ``substeps`` RK4 steps of (q, q̇) (:mod:`ilic.sim.arm_in_contact`);
:func:`run_trial` runs the compiled loop (:mod:`ilic.sim.compiled`) where it applies and the
plain Python loop (:func:`reference_trial`) elsewhere.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from ilic.errors import DivergenceError, InputError
from ilic.sim import compiled
from ilic.sim.arm_in_contact import ArmInContact
from ilic.sim.record import TrialRecord
from ilic.sim.recording import task_signals, trial_record
from ilic.sim.sensing import OnlineVelocity
from ilic.sim.setup import Setup
from ilic.sim.trial_inputs import TrialInputs, trial_inputs


def compiled_trial(setup: Setup, inputs: TrialInputs, trial: int) -> compiled.CompiledTrial:
    """The compiled loop's job for this trial (check :func:`ilic.sim.compiled.supports`)."""
    sensing = inputs.sensing
    encoders = None if sensing is None else sensing.encoders
    cutoff = None if sensing is None else sensing.velocity_cutoff_hz
    return compiled.prepare(
        setup, inputs.m_k, inputs.d_k, inputs.q, inputs.v, trial, encoders, cutoff
    )


def finish_compiled_trial(
    setup: Setup, inputs: TrialInputs, trial: int, out: dict[str, np.ndarray]
) -> TrialRecord:
    """The record of a trial the compiled loop ran: task signals at the samples, w, ŵ."""
    task_out, contact = task_signals(ArmInContact(setup), out, setup.settings.time)
    return trial_record(
        setup, inputs.sensing, inputs.noise, trial, inputs.m_k, out, task_out, contact
    )


def run_trial(
    setup: Setup,
    feedforward: ArrayLike | None = None,
    *,
    trial: int = 0,
    initial_state: tuple[ArrayLike, ArrayLike] | None = None,
    disturbance: ArrayLike | None = None,
    implementation: Literal["fast", "reference"] = "fast",
) -> TrialRecord:
    """Simulate one trial with feedforward m_k (N, n) (default 0) and return its record.

    ``initial_state`` overrides (q_k(0), q̇_k(0)) (A'6); ``disturbance`` d_k(t) (N, n)
    enters the dynamics as in eq. 45, M q̈ + N + d = m + f, held over each sample.
    Raises DivergenceError naming the trial and time if the state becomes non-finite
    or a joint speed exceeds ``settings.runaway_speed``. ``implementation="fast"`` runs
    the compiled loop of :mod:`ilic.sim.compiled` where it applies (same method, same
    records to rounding); ``"reference"`` always runs the plain Python loop below.
    """
    if implementation not in ("fast", "reference"):
        raise InputError(f"implementation must be 'fast' or 'reference', got {implementation!r}")
    inputs = trial_inputs(
        setup, feedforward, trial=trial, initial_state=initial_state, disturbance=disturbance
    )
    if setup.plant_model.mujoco is not None:
        return engine_trial(setup, inputs, trial)
    if implementation == "fast" and compiled.supports(setup, inputs.encoders_in_loop):
        out = compiled_trial(setup, inputs, trial).run()
        return finish_compiled_trial(setup, inputs, trial, out)
    return reference_trial(setup, inputs, trial)


def engine_trial(setup: Setup, inputs: TrialInputs, trial: int) -> TrialRecord:
    """The trial on the setup's engine without the compiled loop: MuJoCo's for a plant on
    MuJoCo, else the reference loop."""
    if setup.plant_model.mujoco is not None:
        from ilic.sim.mujoco_plant.trial import mujoco_trial

        return mujoco_trial(setup, inputs, trial)
    return reference_trial(setup, inputs, trial)


def reference_trial(setup: Setup, inputs: TrialInputs, trial: int) -> TrialRecord:
    """The plain loop: u_i, the environment and RK4 in Python, one sample at a time."""
    settings = setup.settings
    n, count, dt = setup.robot.nv, settings.samples, settings.dt
    m_k, d_k, q, v = inputs.m_k, inputs.d_k, inputs.q, inputs.v
    sensing, noise = inputs.sensing, inputs.noise
    encoders = None if sensing is None else sensing.encoders
    if encoders is not None:
        online = OnlineVelocity(
            setup.joint_samples.velocity[0], encoders.measure(q), dt, sensing.velocity_cutoff_hz
        )
    plant = setup.plant_model
    arm = ArmInContact(setup, plant)
    time = settings.time
    kp, kv = setup.gains.stiffness, setup.gains.damping
    joint = setup.joint_samples
    m_dim = setup.task.dim
    out = {name: np.empty((count, n)) for name in ("q", "v", "a", "u", "applied")}
    out["saturated"] = np.zeros((count, n), dtype=bool)
    task_out = {name: np.empty((count, m_dim)) for name in ("x", "xd", "xdd", "force")}
    contact = np.zeros(count, dtype=bool)
    h = dt / settings.substeps
    limit = settings.runaway_speed

    for i in range(count):
        t = time[i]
        if encoders is None:
            u = kv @ (joint.velocity[i] - v) + kp @ (joint.position[i] - q) + m_k[i]
        else:  # the controller sees only quantised positions and its velocity estimate
            q_seen = encoders.quantize(q)
            v_seen = online.update(q_seen) if i else online.estimate
            u = kv @ (joint.velocity[i] - v_seen) + kp @ (joint.position[i] - q_seen) + m_k[i]
        out["u"][i] = u
        # the actuators: τ_i = sat(u_{i−d}) (ilic.sim.plant); eq. 45's d_k acts on the arm
        applied, out["saturated"][i] = plant.actuate(out["u"], i)
        out["applied"][i] = applied
        torque = applied if d_k is None else applied - d_k[i]
        qdd, x, xd, xdd, force, touching = arm.acceleration(q, v, torque, t)
        out["q"][i], out["v"][i], out["a"][i] = q, v, qdd
        task_out["x"][i], task_out["xd"][i], task_out["xdd"][i] = x, xd, xdd
        task_out["force"][i], contact[i] = force, touching
        if i == count - 1:
            break
        q, v = arm.hold(q, v, torque, t, qdd, h, settings.substeps)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise DivergenceError(
                f"trial {trial} diverged at t = {time[i + 1]:.4f} s (sample {i + 1} of {count}): "
                "the state is not finite"
            )
        if np.abs(v).max() > limit:
            j = int(np.argmax(np.abs(v)))
            raise DivergenceError(
                f"trial {trial} diverged at t = {time[i + 1]:.4f} s (sample {i + 1} of {count}): "
                f"{setup.robot.joint_names[j]} speed {v[j]:.4g} exceeds runaway_speed {limit:g}"
            )
    return trial_record(setup, sensing, noise, trial, m_k, out, task_out, contact)

"""What a trial leaves, from the arrays an engine recorded at the samples: the task's motion
X, Ẋ, Ẍ by the task's kinematics, the environment's force where the engine applies the
formula of eq. 6, w (eq. 13 or 44), and the sensors' readings, as a
:class:`~ilic.sim.record.TrialRecord`."""

from __future__ import annotations

import numpy as np

from ilic.environments.compliant_surface import CompliantSurface
from ilic.errors import DivergenceError
from ilic.sim import compiled
from ilic.sim.arm_in_contact import ArmInContact
from ilic.sim.record import TrialRecord
from ilic.sim.sensing import Sensing
from ilic.sim.setup import Setup
from ilic.tasks.frame_position import FramePosition


def task_motion(arm: ArmInContact, out: dict[str, np.ndarray], count: int) -> dict[str, np.ndarray]:
    """X, Ẋ, Ẍ (N, m) at the samples from the recorded q, q̇, q̈ (kinematics only, the same
    for the plant and the model)."""
    m_dim = len(arm.rows)
    task_out = {name: np.empty((count, m_dim)) for name in ("x", "xd", "xdd")}
    if arm.identity:
        task_out["x"][:], task_out["xd"][:], task_out["xdd"][:] = out["q"], out["v"], out["a"]
    elif isinstance(arm.task, FramePosition) and compiled.UNAVAILABLE is None:
        signals = compiled.frame_position_signals(arm.task, out["q"], out["v"], out["a"])
        task_out["x"][:], task_out["xd"][:], task_out["xdd"][:] = signals
    else:
        for i in range(count):
            q, v = out["q"][i], out["v"][i]
            x, jac, jdv = arm.kinematics(q, v)
            task_out["x"][i], task_out["xd"][i] = x, jac @ v
            task_out["xdd"][i] = jac @ out["a"][i] + jdv
    return task_out


def task_signals(
    arm: ArmInContact, out: dict[str, np.ndarray], time: np.ndarray
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """X, Ẋ, Ẍ, F and the contact flag at the samples from the recorded q, q̇, q̈
    (environments without inertia; kinematics only, the same for the plant and the model)."""
    count = len(time)
    task_out = task_motion(arm, out, count)
    task_out["force"] = np.empty((count, len(arm.rows)))
    env = arm.environment
    if isinstance(env, CompliantSurface):
        task_out["force"][:] = env.forces(task_out["x"], task_out["xd"])
    else:
        for i in range(count):
            task_out["force"][i] = env.force(task_out["x"][i], task_out["xd"][i], time[i])
    contact = np.any(task_out["force"] != 0, axis=1)
    return task_out, contact


def trial_record(
    setup: Setup,
    sensing: Sensing | None,
    noise: np.ndarray | None,
    trial: int,
    m_k: np.ndarray,
    out: dict[str, np.ndarray],
    task_out: dict[str, np.ndarray],
    contact: np.ndarray,
) -> TrialRecord:
    """The trial's record: the true state with w (eq. 13 or 44), finiteness checked, and
    what the sensors read (:func:`sensed_signals`); ŵ is left to the learner (NaN)."""
    time, count = setup.settings.time, setup.settings.samples
    ref = setup.task_samples
    w = setup.impedance.error(
        task_out["x"], task_out["xd"], task_out["xdd"], task_out["force"],
        ref.position, ref.velocity, ref.acceleration,
        form=setup.error_form, desired_force=setup.desired_force,
    )  # fmt: skip
    for name, values in (*task_out.items(), ("w", w)):
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.argwhere(bad)[0, 0])
            raise DivergenceError(
                f"trial {trial} diverged at t = {time[i]:.4f} s (sample {i} of {count}): "
                f"{name} is not finite"
            )
    q_measured, force_measured = sensed_signals(sensing, noise, out["q"], task_out, trial)
    return TrialRecord(
        time=time, m=m_k, w=w, w_measured=np.full_like(w, np.nan), contact=contact,
        q_measured=q_measured, force_measured=force_measured, **out, **task_out,
    )  # fmt: skip


def sensed_signals(
    sensing: Sensing | None,
    noise: np.ndarray | None,
    q: np.ndarray,
    task_out: dict[str, np.ndarray],
    trial: int,
) -> tuple[np.ndarray, np.ndarray]:
    """(q, F) as the controller logs them: q after the encoders, F after the force sensor,
    plus Section 4's measurement noise n_k (eq. 46), which enters ŵ through F̂ with unit
    weight (eqs. 13 and 44 are affine in F). Velocities and accelerations are not sensed:
    the learner estimates them off-line from the logged q (Remark 3)."""
    force = task_out["force"]
    if sensing is None:
        q_measured, force_measured = q.copy(), force.copy()
    else:
        q_measured, force_measured = sensing.readings(q, force, trial)
    if noise is not None:  # eq. 46: ŵ_k = w_k + n_k
        force_measured = force_measured + noise
    return q_measured, force_measured

"""The ideal response X_e, F_e: the target impedance (eq. 9) coupled to a known
environment (eqs. 21–22), the motion and force that learning should converge to.

(M_m + M_E(X)) Ẍ = k_E(X, Ẋ, t) − C_m(Ẋ − Ẋ_d) − K_m(X − X_d),  F_e = −M_E Ẍ_e + k_E,
(for the eq. 44 form of Remark 5 the right side gains M_m Ẍ_d − F_d), against the environment
the plant realises (:attr:`Setup.realised_environment`: on MuJoCo, the surface its probe measured),
integrated from X_e(0) = X_d(0), Ẋ_e(0) = Ẋ_d(0) by scipy's DOP853 (an integrator
independent of the trial simulator's RK4), evaluated at the sample times.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ilic import _validation as check
from ilic.errors import IlicError, InputError
from ilic.sim.setup import Setup

#: The integrator's budget of right-hand-side evaluations: this many per sample, and at
#: least MIN_EVALUATIONS (the bundled experiments need 1 to 6 per sample; a stiffer coupling
#: makes the explicit DOP853 take ever smaller steps, for minutes on end).
EVALUATIONS_PER_SAMPLE = 20
MIN_EVALUATIONS = 100_000


class _OverBudget(Exception):
    """Raised inside the integration once it has used its budget."""


@dataclass(frozen=True)
class IdealResponse:
    """X_e, Ẋ_e, Ẍ_e and F_e at the sample times, each (N, m)."""

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    force: np.ndarray


def ideal_response(
    setup: Setup, rtol: float = 1e-10, atol: float = 1e-12, max_step: float | None = None
) -> IdealResponse:
    """Integrate eqs. 21–22 for the setup's impedance, environment and task reference."""
    if not isinstance(setup, Setup):
        raise InputError(f"setup must be an ilic.Setup, got {type(setup).__name__} {setup!r}")
    rtol, atol = check.positive(rtol, "rtol"), check.positive(atol, "atol")
    if max_step is not None:
        max_step = check.positive(max_step, "max_step", "s")
    impedance, env = setup.impedance, setup.realised_environment
    m = impedance.dim
    time = setup.settings.time
    x0, v0, _ = setup.task_reference_at(time[:1])

    eq44 = setup.error_form == "eq44"
    desired = setup.desired_force

    def coupled(t: float, state: np.ndarray, ref_x, ref_v, ref_a):
        """Ẍ of eqs. 21–22 at (t, X, Ẋ) given X_d, Ẋ_d, Ẍ_d at t; and M_E there."""
        x, xd = state[:m], state[m:]
        env_inertia = env.inertia(x, t)
        total = impedance.inertia if env_inertia is None else impedance.inertia + env_inertia
        rhs = (
            env.force(x, xd, t)
            - impedance.damping @ (xd - ref_v)
            - impedance.stiffness @ (x - ref_x)
        )
        if eq44:  # Remark 5: M_m(Ẍ_d − Ẍ) + C_m(Ẋ_d − Ẋ) + K_m(X_d − X) = F_d − F
            rhs = rhs + impedance.inertia @ ref_a
            if desired is not None:
                rhs = rhs - np.array([np.interp(t, time, desired[:, j]) for j in range(m)])
        return np.linalg.solve(total, rhs), env_inertia

    budget = max(MIN_EVALUATIONS, EVALUATIONS_PER_SAMPLE * time.size)
    evaluations = 0

    def derivative(t: float, state: np.ndarray) -> np.ndarray:
        nonlocal evaluations
        evaluations += 1
        if evaluations > budget:
            raise _OverBudget
        ref_x, ref_v, ref_a = setup.task_reference_at(np.array([t]))
        return np.concatenate([state[m:], coupled(t, state, ref_x[0], ref_v[0], ref_a[0])[0]])

    from scipy.integrate import solve_ivp

    try:
        solution = solve_ivp(
            derivative,
            (time[0], time[-1]),
            np.concatenate([x0[0], v0[0]]),
            method="DOP853",
            t_eval=time,
            rtol=rtol,
            atol=atol,
            max_step=max_step if max_step is not None else np.inf,
        )
    except _OverBudget:
        raise InputError(
            f"the ideal response (eqs. 21-22) needs more than {budget} evaluations over the "
            f"trial's {time[-1] - time[0]:g} s: the target impedance coupled to the environment "
            "is far too stiff, or starts far from its equilibrium (check the target's and the "
            "surface's stiffness and the surface's offset)"
        ) from None
    if not solution.success:
        raise IlicError(f"ideal response integration failed: {solution.message}")
    states = solution.y.T
    position, velocity = states[:, :m], states[:, m:]
    acceleration = np.empty_like(position)
    force = np.empty_like(position)
    reference = setup.task_samples  # X_d, Ẋ_d, Ẍ_d on the trial grid, evaluated at once
    for i, t in enumerate(time):
        acc, env_inertia = coupled(
            t, states[i], reference.position[i], reference.velocity[i], reference.acceleration[i]
        )
        acceleration[i] = acc
        force[i] = env.force(position[i], velocity[i], t)
        if env_inertia is not None:
            force[i] -= env_inertia @ acc
    return IdealResponse(time, position, velocity, acceleration, force)

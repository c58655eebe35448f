"""Trajectory-tracking ILC of the Arimoto P/D type: the conventional scheme of Remark 1.

The conventional learning controller learns a feedforward so that X_k → X_d (eq. 14): here
on the tracking error e_k = X_d − X̂_k of the measured trial, with constant gains,

    m_{k+1}(t) = m_k(t) + Q[Γ_p J⁺(q̂_k) e_k(t) + Γ_d J⁺(q̂_k) ė_k(t)],

J⁺ the nominal task Jacobian's Moore–Penrose inverse (the identity for X = q), so that Γ_p
and Γ_d act on the joint-space error (units of K_p and K_v). With Γ_p = K_p and Γ_d = K_v it
adds the PD loop's feedback of trial k to the feedforward of trial k + 1; on a linearised
joint M s² + K_v s + K_p that multiplies the error by M s² / (M s² + K_v s + K_p) per trial,
whose magnitude stays below 1 at every frequency when the loop is at least critically damped.

It never reads the force: in contact it drives X_k into the surface towards X_d, and the
force grows with the surface's stiffness, where eq. 16 learns the target impedance and
settles on X_e, F_e (eqs. 21–22). That contrast is Remark 1's argument for learning an
impedance (docs/compare.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ilic import _validation as check
from ilic.errors import InputError
from ilic.laws.base import apply_lead, check_delay, check_setup
from ilic.laws.lifted_loop import jacobians_along
from ilic.laws.measurement import MeasuredTrial
from ilic.laws.q_filter import QFilter
from ilic.sim.setup import Setup
from ilic.tasks.base import TaskSpace


@dataclass(frozen=True)
class TrackingLaw:
    """m_{k+1} = m_k + Q[Γ_p J⁺ e_k + Γ_d J⁺ ė_k] with e_k = X_d − X̂_k (module docstring).

    ``proportional`` Γ_p and ``derivative`` Γ_d are constant (n, n) joint-space gains
    [N m/rad or N/m, N m s/rad or N s/m] (a vector is a diagonal, a number a multiple of the
    identity); ``task`` supplies the nominal J⁺; ``q_filter`` optionally low-passes the
    update (zero phase); ``delay_samples`` is the control delay it leads by
    (:func:`ilic.laws.base.apply_lead`). X_d, Ẋ_d are the learner's reference, carried by
    the measured trial.
    """

    proportional: np.ndarray
    derivative: np.ndarray
    task: TaskSpace
    q_filter: QFilter | None = None
    delay_samples: int = 0

    def __post_init__(self) -> None:
        check.instance(self.task, TaskSpace, "task", "an ilic.TaskSpace (e.g. ilic.JointSpace)")
        if self.q_filter is not None:
            check.instance(self.q_filter, QFilter, "q_filter", "an ilic.QFilter or None")
        n = self.task.robot.nv
        object.__setattr__(self, "delay_samples", check_delay(self.delay_samples))
        for name, label in (("proportional", "Γ_p"), ("derivative", "Γ_d")):
            gain = check.square_matrix(getattr(self, name), n, f"{name} ({label})")
            object.__setattr__(self, name, gain)
        if not (np.any(self.proportional) or np.any(self.derivative)):
            raise InputError("proportional (Γ_p) and derivative (Γ_d) are both zero: no learning")

    @classmethod
    def for_setup(
        cls,
        setup: Setup,
        rate: float = 1.0,
        *,
        q_filter: QFilter | None = None,
        delay_samples: int = 0,
    ) -> TrackingLaw:
        """Γ_p = ``rate`` K_p and Γ_d = ``rate`` K_v of the setup's PD loop, ``rate`` in (0, 1]."""
        check_setup(setup)
        rate = check.positive(rate, "rate")
        if rate > 1:
            raise InputError(f"rate must be in (0, 1] (a share of the PD gains), got {rate}")
        gains = setup.gains
        return cls(
            rate * gains.stiffness, rate * gains.damping, setup.task, q_filter, delay_samples
        )

    def step(
        self,
        q: np.ndarray,
        error: np.ndarray,
        error_rate: np.ndarray,
        m: np.ndarray,
        sampling_rate: float,
    ) -> np.ndarray:
        """m_{k+1} from sampled q (N, n), e (N, m), ė (N, m) and m_k (N, n)."""
        _, pseudo_inverses = jacobians_along(self.task, q)
        e_q = np.einsum("inm,im->in", pseudo_inverses, error)
        ed_q = np.einsum("inm,im->in", pseudo_inverses, error_rate)
        update = e_q @ self.proportional.T + ed_q @ self.derivative.T
        if self.q_filter is not None:
            update = self.q_filter.apply(update, sampling_rate)
        return m + apply_lead(update, self.delay_samples)

    def update(self, trial: MeasuredTrial) -> np.ndarray:
        """m_{k+1} from the measured trial: e = X_d − X̂, ė = Ẋ_d − Ẋ̂ at the measured q."""
        reference = trial.reference
        if reference is None:
            raise InputError(
                "the tracking law needs the reference X_d of the measured trial "
                "(MeasuredTrial.reference), which this trial does not carry"
            )
        error = reference.position - trial.x
        error_rate = reference.velocity - trial.xd
        return self.step(trial.q, error, error_rate, trial.m, trial.sampling_rate)

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for a history's metadata."""
        return {
            "kind": "tracking",
            "proportional": self.proportional.tolist(),
            "derivative": self.derivative.tolist(),
            "q_filter": None if self.q_filter is None else vars(self.q_filter),
            "delay_samples": self.delay_samples,
        }

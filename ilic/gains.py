"""The learning-gain condition of Theorem 1 (eq. 17), evaluated along a trajectory.

p(t) = ‖I − L(q)(M_m + M_E(X)) J(q) (M(q) + Jᵀ M_E J)⁻¹‖ at every sample; eq. 17
asks for p(t) ≤ p < 1 everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ilic.learning import LearningLaw
from ilic.setup import Setup


@dataclass(frozen=True)
class ContractionProfile:
    """p(t) of eq. 17 along a trajectory, and where it is worst."""

    time: np.ndarray  # (N,) [s]
    norm: np.ndarray  # (N,) p(t)
    contact: np.ndarray  # (N,) whether M_E was active

    @property
    def worst(self) -> int:
        """Index of the sample with the largest p."""
        return int(np.argmax(self.norm))

    @property
    def max(self) -> float:
        return float(self.norm[self.worst])

    @property
    def holds(self) -> bool:
        """Eq. 17: max p < 1."""
        return self.max < 1.0


def eq17_profile(
    setup: Setup, law: LearningLaw, q: np.ndarray | None = None, order: float | str = 2
) -> ContractionProfile:
    """Eq. 17 at each sample of joint positions ``q`` (default: the reference q_d).

    ``order`` is the induced matrix norm (numpy ``ord``: 2 spectral, 1, inf, 'fro').
    """
    robot, task, env = setup.robot, setup.task, setup.environment
    q = setup.joint_samples.position if q is None else np.asarray(q, dtype=float)
    n, m = robot.nv, task.dim
    values = np.empty(len(q))
    contact = np.zeros(len(q), dtype=bool)
    time = setup.settings.time[: len(q)]
    for i, qi in enumerate(q):
        mass = robot.mass_matrix(qi)
        jac = task.jacobian(qi)
        x = task.position(qi)
        env_inertia = env.inertia(x, float(time[i]))
        target = setup.impedance.inertia
        if env_inertia is not None:
            contact[i] = True
            target = target + env_inertia
            mass = mass + jac.T @ env_inertia @ jac
        gain = law.gain_at(qi, n, m)
        matrix = np.eye(n) - gain @ target @ jac @ np.linalg.inv(mass)
        values[i] = np.linalg.norm(matrix, ord=order)
    return ContractionProfile(time, values, contact)

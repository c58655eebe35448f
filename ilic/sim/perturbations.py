"""The bounded perturbations of Section 4 (Theorem 2), drawn afresh for every trial:

- (A'6) initial-state error ‖[q_d(0) − q_k(0); q̇_d(0) − q̇_k(0)]‖ ≤ b_q0;
- (A'7) a fluctuation of the dynamics d_k(t), ‖d_k(t)‖ ≤ b_d (eq. 45);
- (A'8) noise on the impedance error, ŵ_k = w_k + n_k, ‖n_k(t)‖ ≤ b_n (eq. 46).

Trial k draws from ``numpy.random.default_rng([seed, k, stream])``, so runs repeat.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ilic import _validation as check
from ilic.errors import InputError


@dataclass(frozen=True)
class TrialPerturbation:
    """What one trial gets: initial state, d_k (N, n) or None, n_k (N, m) or None."""

    initial_position: np.ndarray
    initial_velocity: np.ndarray
    dynamics: np.ndarray | None
    noise: np.ndarray | None


@dataclass(frozen=True)
class Perturbations:
    """Bounds b_q0 [rad|m, rad/s|m/s], b_d [N m|N], b_n [units of w] of Theorem 2.

    d_k(t) is white noise low-passed at ``dynamics_cutoff_hz`` and scaled so that its
    largest norm over the trial is b_d; n_k(t) is uniform in the ball of radius b_n,
    independent per sample; the initial-state error is uniform in the ball of radius b_q0.
    """

    initial_state: float = 0.0
    dynamics: float = 0.0
    noise: float = 0.0
    dynamics_cutoff_hz: float = 2.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("initial_state", "dynamics", "noise"):
            value = check.scalar(getattr(self, name), name)
            if value < 0:
                raise InputError(f"{name} bound must be >= 0, got {value}")
            object.__setattr__(self, name, value)
        check.positive(self.dynamics_cutoff_hz, "dynamics_cutoff_hz", "Hz")
        # numpy's SeedSequence takes an integer >= 0 (drawn with the trial: run_trial)
        object.__setattr__(self, "seed", check.integer(self.seed, "seed", 0))

    @property
    def active(self) -> bool:
        """Whether any perturbation is on."""
        return self.initial_state > 0 or self.dynamics > 0 or self.noise > 0

    def draw(
        self, trial: int, q0: np.ndarray, v0: np.ndarray, samples: int, dt: float, m: int
    ) -> TrialPerturbation:
        """The perturbation of trial ``trial`` around the initial state (q0, v0)."""
        n = q0.size
        q, v, dyn, noise = q0.copy(), v0.copy(), None, None
        if self.initial_state > 0:
            offset = _in_ball(np.random.default_rng([self.seed, trial, 0]), 2 * n, 1)[0]
            q, v = q0 + self.initial_state * offset[:n], v0 + self.initial_state * offset[n:]
        if self.dynamics > 0:
            rng = np.random.default_rng([self.seed, trial, 1])
            white = rng.standard_normal((samples, n))
            cutoff = min(self.dynamics_cutoff_hz, 0.45 / dt)
            from scipy import signal

            sos = signal.butter(2, cutoff, fs=1.0 / dt, output="sos")
            smooth = signal.sosfiltfilt(sos, white, axis=0)
            dyn = self.dynamics * smooth / np.linalg.norm(smooth, axis=1).max()
        if self.noise > 0:
            rng = np.random.default_rng([self.seed, trial, 2])
            noise = self.noise * _in_ball(rng, m, samples)
        return TrialPerturbation(q, v, dyn, noise)


def _in_ball(rng: np.random.Generator, dim: int, count: int) -> np.ndarray:
    """``count`` points uniform in the unit ball of R^dim."""
    direction = rng.standard_normal((count, dim))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    radius = rng.uniform(size=(count, 1)) ** (1.0 / dim)
    return direction * radius

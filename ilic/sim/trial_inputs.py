"""What one trial is given: the feedforward m_k, eq. 45's disturbance d_k, the initial state,
and Section 4's perturbations drawn for that trial, validated once for every engine."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic.errors import InputError
from ilic.sim.sensing import Sensing
from ilic.sim.setup import Setup


@dataclass(frozen=True)
class TrialInputs:
    """One trial's validated inputs: m_k, d_k (eq. 45), the initial state, ŵ's noise and
    the sensing (perturbations drawn for this trial)."""

    m_k: np.ndarray
    d_k: np.ndarray | None
    q: np.ndarray
    v: np.ndarray
    noise: np.ndarray | None
    sensing: Sensing | None

    @property
    def encoders_in_loop(self) -> bool:
        return self.sensing is not None and self.sensing.encoders is not None


def trial_inputs(
    setup: Setup,
    feedforward: ArrayLike | None = None,
    *,
    trial: int = 0,
    initial_state: tuple[ArrayLike, ArrayLike] | None = None,
    disturbance: ArrayLike | None = None,
) -> TrialInputs:
    """Validate :func:`run_trial`'s arguments and draw the trial's perturbations."""
    check.instance(setup, Setup, "setup", "an ilic.Setup")
    trial = check.integer(trial, "trial", 0)
    settings = setup.settings
    n, count, dt = setup.robot.nv, settings.samples, settings.dt
    m_k = (
        np.zeros((count, n))
        if feedforward is None
        else check.samples(feedforward, count, n, "feedforward")
    )
    d_k = None if disturbance is None else check.samples(disturbance, count, n, "disturbance")
    if initial_state is None:
        q, v = setup.initial_state
    else:
        if (
            isinstance(initial_state, str | bytes)
            or not isinstance(initial_state, Sequence)
            or (len(initial_state) != 2)
        ):
            raise InputError(f"initial_state must be a pair (q, v), got "
                             f"{type(initial_state).__name__} {initial_state!r}")  # fmt: skip
        q = check.vector(initial_state[0], n, "initial_state[0] (q)")
        v = check.vector(initial_state[1], n, "initial_state[1] (v)")
    q, v = q.copy(), v.copy()
    noise = None
    perturbations = setup.perturbations
    if perturbations is not None and perturbations.active:
        drawn = perturbations.draw(trial, q, v, count, dt, setup.task.dim)
        if initial_state is None:
            q, v = drawn.initial_position, drawn.initial_velocity
        if drawn.dynamics is not None:
            d_k = drawn.dynamics if d_k is None else d_k + drawn.dynamics
        noise = drawn.noise
    sensing = setup.sensing if setup.sensing is not None and setup.sensing.active else None
    return TrialInputs(m_k, d_k, q, v, noise, sensing)

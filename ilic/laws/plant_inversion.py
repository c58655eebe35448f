"""A frequency-shaped learning law: eq. 16 with L an operator that inverts the nominal loop.

Eq. 16 with a constant or configuration-dependent L converges monotonically only where
‖I + H(jω) L‖ < 1 at every frequency, H being the map m → w of the closed loop
(:mod:`ilic.analysis.monotonic`). When the PD loop is much stiffer than the target (a heavy axis
under gravity), H swings from −K_m K_p⁻¹ at DC to −M_m M⁻¹ at high frequency through a
phase excursion of about 90°, and no constant L works without a Q-filter that then leaves
the fast parts of w unlearned. This law replaces L by the operator that inverts the linearised loop:

1. w_k is passed through the target admittance coupled to the environment,
   M_m ë + C_m ė + (K_m + K̂_E) e = w_k, with K̂_E only while in contact: e(t) is the task
   correction δX that would cancel w_k, because linearising eq. 13 gives
   δw = −(M_m s² + C_m s + K_m + K_E) δX;
2. it is mapped to joint space, e_q = J⁺ e (and likewise ė_q, ë_q, neglecting J̇);
3. the feedforward that makes the nominal loop move by that correction is added,
   m_{k+1} = m_k + γ [M̂(q_k) ë_q + K_v ė_q + K_p e_q + Jᵀ K̂_E e],
   since the PD loop of eq. 7 with the environment linearises to
   (M s² + K_v s + K_p + Jᵀ K_E J) δq = δm.

With M̂ = M and K̂_E = K_E the linearised update is w_{k+1} = (1 − γ) w_k at every
frequency; its instantaneous part, L_∞ = γ M̂ J⁺ M_m⁻¹, is the L that eq. 17 sees, so
p = |1 − γ| there (:func:`ilic.analysis.eq17.eq17_gain`). Gravity and Coriolis
terms are not inverted (their linearisation is a small part of the loop); the ZOH
sampling makes the inversion approximate at the highest frequencies.

The model it needs is the one eq. 17 already needs: a nominal inertia M̂ (by default the
URDF model's M(q)). The environment stiffness K̂_E is what the learner identified from each
trial's measured force and position in contact (the trial's ``surface``,
:mod:`ilic.laws.surface_identification`), so no environment model is given. Like every law
it reads the measured trial only
(:class:`ilic.laws.measurement.MeasuredTrial`): the estimated X̂, the measured F̂, and contact
where |F̂| exceeds the measurement's threshold.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic.errors import InputError
from ilic.impedance import TargetImpedance
from ilic.laws.base import apply_lead, check_delay, check_parts, check_setup, loop_differences
from ilic.laws.measurement import MeasuredTrial
from ilic.laws.q_filter import QFilter
from ilic.laws.surface_identification import SurfaceIdentification
from ilic.sim.setup import FeedbackGains, Setup
from ilic.tasks.base import TaskSpace
from ilic.tasks.joint_space import JointSpace

InertiaModel = np.ndarray | Callable[[np.ndarray], ArrayLike]


@dataclass(frozen=True)
class _Mode:
    """Exact first-order-hold discretisation of one admittance mode (free or in contact)."""

    stiffness: np.ndarray  # K_m (+ K̂_E)
    transition: np.ndarray  # Φ (2m, 2m)
    from_current: np.ndarray  # Γ₀ − Γ₁: weight of w_i
    from_next: np.ndarray  # Γ₁: weight of w_{i+1}


def _admittance_mode(impedance: TargetImpedance, stiffness: np.ndarray, dt: float) -> _Mode:
    """s = (e, ė), ṡ = A s + B w with w linear between samples (first-order hold)."""
    m = impedance.dim
    inverse_inertia = np.linalg.inv(impedance.inertia)
    a = np.block(
        [
            [np.zeros((m, m)), np.eye(m)],
            [-inverse_inertia @ stiffness, -inverse_inertia @ impedance.damping],
        ]
    )
    b = np.vstack([np.zeros((m, m)), inverse_inertia])
    augmented = np.zeros((4 * m, 4 * m))
    augmented[: 2 * m, : 2 * m] = a
    augmented[: 2 * m, 2 * m : 3 * m] = b
    augmented[2 * m : 3 * m, 3 * m :] = np.eye(m) / dt
    import scipy.linalg

    exponential = scipy.linalg.expm(augmented * dt)
    transition = exponential[: 2 * m, : 2 * m]
    gamma0 = exponential[: 2 * m, 2 * m : 3 * m]
    gamma1 = exponential[: 2 * m, 3 * m :]
    return _Mode(stiffness, transition, gamma0 - gamma1, gamma1)


def admittance_correction(
    impedance: TargetImpedance,
    w: np.ndarray,
    contact: np.ndarray,
    contact_stiffness: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(e, ė, ë) at the samples, each (N, m): M_m ë + C_m ė + (K_m + K̂_E χ(t)) e = w with
    e(0) = ė(0) = 0, χ the contact indicator; exact for w linear between samples."""
    count, m = w.shape
    contact = np.asarray(contact, dtype=bool)
    free = _admittance_mode(impedance, impedance.stiffness, dt)
    touching = _admittance_mode(impedance, impedance.stiffness + contact_stiffness, dt)
    # s_{i+1} = Φ_i s_i + b_i with the input part b_i for all samples at once
    following = np.vstack([w[1:], w[-1:]])
    inputs = np.where(
        contact[:, None],
        w @ touching.from_current.T + following @ touching.from_next.T,
        w @ free.from_current.T + following @ free.from_next.T,
    )
    states = np.empty((count, 2 * m))
    state = np.zeros(2 * m)
    for i in range(count):
        states[i] = state
        state = (touching if contact[i] else free).transition @ state + inputs[i]
    e, ed = states[:, :m], states[:, m:]
    stiffness = np.where(contact[:, None, None], touching.stiffness, free.stiffness)
    restoring = ed @ impedance.damping.T + np.einsum("inm,im->in", stiffness, e)
    edd = (w - restoring) @ np.linalg.inv(impedance.inertia).T
    return e, ed, edd


def identified_stiffness(task: TaskSpace, trial: MeasuredTrial) -> np.ndarray:
    """K̂_E (m, m) of a measured trial: the surface the learner identified from its log, or,
    for a trial no learner measured, the identification's default on it alone."""
    surface = trial.surface
    if surface is None:
        surface = SurfaceIdentification().identify(
            task, trial.x, trial.xd, trial.force, trial.contact
        )
    return surface.matrix()


class ModelInertia:
    """q → M(q) of a Pinocchio model (CRBA, symmetrised), for trusted configurations."""

    def __init__(self, model: pin.Model) -> None:
        self.model, self.data = model, model.createData()
        self.upper = np.triu(np.ones((model.nv, model.nv), dtype=bool))  # what CRBA fills

    def __call__(self, q: np.ndarray) -> np.ndarray:
        return self.along(q[None])[0]

    def along(self, qs: np.ndarray) -> np.ndarray:
        """M(q_i) for every row of qs, shape (N, n, n)."""
        raw = np.stack([pin.crba(self.model, self.data, q) for q in qs])
        return np.where(self.upper, raw, raw.transpose(0, 2, 1))


@dataclass(frozen=True)
class PlantInversionLaw:
    """m_{k+1} = m_k + Q[γ D̂(s) (Z(s) + K̂_E)⁻¹ w_k], a shaped eq. 16 (module docstring):
    Z(s) = M_m s² + C_m s + K_m is the target impedance, D̂(s) = M̂ s² + K_v s + K_p + JᵀK̂_E J
    the nominal PD loop with the environment, J⁺ mapping task corrections to joints.

    It inverts the loop of the gains it is built with (``for_setup`` copies a setup's);
    the environment's damping and inertia are not modelled (K̂_E is a stiffness).
    ``inertia`` is the nominal joint-space M̂ (n, n) or a function q → M̂(q);
    ``rate`` γ ∈ (0, 2) is the per-trial contraction 1 − γ of the linearised update;
    ``contact_stiffness`` is K̂_E (m, m), or ``"estimate"`` for what the learner identified
    from each trial (:func:`identified_stiffness`), or ``None`` to ignore the environment;
    ``delay_samples`` is the control delay d it is told: it applies its update d samples
    earlier (:func:`ilic.laws.base.apply_lead`).
    """

    impedance: TargetImpedance
    gains: FeedbackGains
    task: TaskSpace
    inertia: InertiaModel
    rate: float = 0.5
    contact_stiffness: np.ndarray | Literal["estimate"] | None = "estimate"
    q_filter: QFilter | None = None
    delay_samples: int = 0

    def __post_init__(self) -> None:
        check_parts(self)
        object.__setattr__(self, "delay_samples", check_delay(self.delay_samples))
        rate = check.positive(self.rate, "rate (γ)", "")
        if rate >= 2:
            raise InputError(f"rate (γ) must be in (0, 2) for 1 − γ to contract, got {rate}")
        object.__setattr__(self, "rate", rate)
        m, n = self.task.dim, self.task.robot.nv
        if self.impedance.dim != m:
            raise InputError(f"impedance has {self.impedance.dim} axes, the task space {m}")
        if self.gains.dim != n:
            raise InputError(f"gains are for {self.gains.dim} joints, the robot has {n}")
        if not callable(self.inertia):
            inertia = check.symmetric_positive_definite(self.inertia, n, "inertia (M̂)")
            object.__setattr__(self, "inertia", inertia)
        stiffness = self.contact_stiffness
        if stiffness is not None and not (isinstance(stiffness, str) and stiffness == "estimate"):
            if isinstance(stiffness, str):
                raise InputError(
                    f"contact_stiffness must be a matrix, 'estimate' or None, got {stiffness!r}"
                )
            matrix = check.square_matrix(stiffness, m, "contact_stiffness")
            if not np.allclose(matrix, matrix.T) or np.linalg.eigvalsh(matrix).min() < -1e-12:
                raise InputError(
                    "contact_stiffness must be symmetric positive semi-definite (a surface that "
                    "pushes back); else the admittance M_m s² + C_m s + K_m + K̂_E may be unstable"
                )
            object.__setattr__(self, "contact_stiffness", matrix)

    @classmethod
    def for_setup(
        cls,
        setup: Setup,
        rate: float = 0.5,
        *,
        inertia: InertiaModel | None = None,
        contact_stiffness: np.ndarray | Literal["estimate"] | None = "estimate",
        q_filter: QFilter | None = None,
        delay_samples: int = 0,
    ) -> PlantInversionLaw:
        """The law for a setup's target, gains and task; M̂ defaults to the URDF model's M(q)."""
        check_setup(setup)
        return cls(
            setup.impedance,
            setup.gains,
            setup.task,
            ModelInertia(setup.robot.model) if inertia is None else inertia,
            rate,
            contact_stiffness,
            q_filter,
            delay_samples,
        )

    def mismatch(self, setup: Setup) -> str | None:
        """How ``setup`` differs from what this law inverts (None: it does not): another
        target impedance, PD gains or task make the update a wrong inverse, which may then
        converge slowly or not at all."""
        differences = loop_differences(setup, self)
        if not differences:
            return None
        return (
            f"the plant-inversion law was built for other {', '.join(differences)} than the "
            "setup's (build it with PlantInversionLaw.for_setup(setup))"
        )

    # -- the update ----------------------------------------------------------------------
    def inertia_at(self, q: np.ndarray) -> np.ndarray:
        """M̂(q), checked to be (n, n) and finite."""
        n = self.task.robot.nv
        if not callable(self.inertia):
            return self.inertia
        if isinstance(self.inertia, ModelInertia):
            return self.inertia(q)
        value = check.finite_array(self.inertia(q), "inertia (M̂)")
        if value.shape != (n, n):
            raise InputError(f"inertia (M̂) must be ({n}, {n}), got shape {value.shape}")
        return value

    def inertia_along(self, q: np.ndarray) -> np.ndarray:
        """M̂(q_i) at every sample, shape (N, n, n)."""
        if isinstance(self.inertia, ModelInertia):
            return self.inertia.along(q)
        return np.stack([self.inertia_at(qi) for qi in q])

    def _jacobians_along(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """J(q_i) (N, m, n) and J⁺(q_i) (N, n, m); the identity for X = q in joint order."""
        n = self.task.robot.nv
        if isinstance(self.task, JointSpace) and list(self.task.axes) == list(range(n)):
            identity = np.broadcast_to(np.eye(n), (len(q), n, n))
            return identity, identity
        jacobians = np.stack([self.task.jacobian(qi) for qi in q])
        return jacobians, np.linalg.pinv(jacobians)

    def stiffness_for(self, trial: MeasuredTrial) -> np.ndarray:
        """K̂_E used for one trial (m, m): given, none, or what the learner identified."""
        m = self.task.dim
        if self.contact_stiffness is None:
            return np.zeros((m, m))
        if isinstance(self.contact_stiffness, str):
            return identified_stiffness(self.task, trial)
        return self.contact_stiffness

    def step(
        self,
        q: np.ndarray,
        contact: np.ndarray,
        stiffness: np.ndarray,
        w: np.ndarray,
        m: np.ndarray,
        sampling_rate: float,
    ) -> np.ndarray:
        """m_{k+1} from sampled q (N, n), contact (N,), K̂_E (m, m), w (N, m), m_k (N, n)."""
        dt = 1.0 / sampling_rate
        contact = np.asarray(contact, dtype=bool)
        e, ed, edd = admittance_correction(self.impedance, w, contact, stiffness, dt)
        kp, kv = self.gains.stiffness, self.gains.damping
        environment = contact[:, None] * (e @ stiffness.T)  # K̂_E e, in contact only
        jacobians, pseudo_inverses = self._jacobians_along(q)
        e_q, ed_q, edd_q = (np.einsum("inm,im->in", pseudo_inverses, a) for a in (e, ed, edd))
        update = np.einsum("inm,im->in", self.inertia_along(q), edd_q)
        update += ed_q @ kv.T + e_q @ kp.T + np.einsum("imn,im->in", jacobians, environment)
        update *= self.rate
        if self.q_filter is not None:
            update = self.q_filter.apply(update, sampling_rate)
        return m + apply_lead(update, self.delay_samples)

    def update(self, trial: MeasuredTrial) -> np.ndarray:
        """m_{k+1} from the measured trial: q̂, contact from |F̂|, the identified K̂_E, ŵ, the
        applied m_k."""
        return self.step(
            trial.q, trial.contact, self.stiffness_for(trial), trial.w, trial.m,
            trial.sampling_rate,
        )  # fmt: skip

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for a history's metadata."""
        stiffness = self.contact_stiffness
        return {
            "kind": "plant_inversion",
            "rate": self.rate,
            "inertia": "function of q" if callable(self.inertia) else self.inertia.tolist(),
            "contact_stiffness": (
                stiffness if stiffness is None or isinstance(stiffness, str) else stiffness.tolist()
            ),
            "q_filter": None if self.q_filter is None else vars(self.q_filter),
            "delay_samples": self.delay_samples,
        }

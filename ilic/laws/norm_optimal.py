"""Norm-optimal ILC on the impedance error: the next feedforward minimises a quadratic cost of
the predicted impedance error and of the feedforward's change.

    m_{k+1} = argmin ‖w_{k+1}‖²_Q + ‖m_{k+1} − m_k‖²_R + ‖m_{k+1}‖²_S,

summed over the trial's samples, with w_{k+1} predicted from the measured ŵ_k by the
trial-to-trial map linearised along trial k on the NOMINAL model:
w_{k+1} ≈ ŵ_k + G_k (m_{k+1} − m_k) (:mod:`ilic.laws.lifted_loop`: the arm of eq. 2 under the
PD loop of eq. 7 and the impedance error of eq. 13, linearised at the measured q̂_k with
Pinocchio's analytic derivatives, lifted over the samples, solved by a Riccati recursion). It
is eq. 16 with L replaced by the operator (G_kᵀ Q G_k + R + S)⁻¹ G_kᵀ Q (Amann, Owens and
Rogers' norm-optimal ILC, here on w rather than on a tracking error).

The surface is not given: it takes K̂_E = k n nᵀ the learner identified from each trial's
measured force and position in contact (:mod:`ilic.laws.surface_identification`), identifies
the Coulomb friction the normal force drags along (:func:`estimate_contact_friction`), and
treats the samples where |F̂| exceeds the learner's threshold as in contact. With an exact
model (the plant is the model, the linearisation holds) and S = 0 the cost of trial k + 1 is at
most that of keeping m_k, so ‖ŵ_{k+1}‖_Q ≤ ‖ŵ_k‖_Q: the error decreases monotonically
(tests/test_laws_norm_optimal.py shows it on the ideal TT3000). R sets how far one trial
moves: where G is small (the stiff PD loop's low frequencies on the TT3000's joint 1, where
δw ≈ −K_m K_p⁻¹ δm) a larger R slows learning; R → 0 approaches the inverse of the model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ilic import _validation as check
from ilic.errors import InputError
from ilic.impedance import TargetImpedance
from ilic.laws.base import apply_lead, check_delay, check_parts, check_setup, loop_differences
from ilic.laws.lifted_loop import (
    LiftedLoop,
    jacobians_along,
    linearize_along,
    norm_optimal_update,
)
from ilic.laws.measurement import MeasuredTrial
from ilic.laws.plant_inversion import identified_stiffness
from ilic.laws.q_filter import QFilter
from ilic.signals import fft_derivatives
from ilic.sim.setup import FeedbackGains, Setup
from ilic.tasks.base import TaskSpace
from ilic.tasks.joint_space import JointSpace

#: ρ of the default R = ρ diag(Ĝ_∞ᵀ Q Ĝ_∞), relative to the instantaneous gain
#: (:meth:`NormOptimalLaw.for_setup`).
REGULARIZATION = 1e-5
#: ν of the default R: the weight of a change of m that moves only the null space.
NULL_SPACE_WEIGHT = 1.0
#: Tangential speed [m/s or rad/s] above which a contact sample counts as sliding, for the
#: friction the law identifies (:func:`estimate_contact_friction`).
SLIDING_SPEED = 0.01
#: Off-line cutoff [Hz] for the joint velocities and accelerations the linearisation is taken
#: at, on a task other than X = q (there the learner's own Ẋ̂, Ẍ̂ are the joints').
LINEARIZATION_CUTOFF_HZ = 10.0


@dataclass(frozen=True)
class NormOptimalLaw:
    """m_{k+1} = m_k + Δm with Δm the minimiser of the module docstring's cost.

    ``impedance``, ``gains`` and ``task`` are the nominal target (eq. 9), the PD loop's gains
    (eq. 7) and task, on ``task.robot`` (the nominal model: never the plant).
    ``error_weight`` Q (m, m) positive semi-definite and not zero, ``change_weight`` R (n, n)
    positive definite, ``size_weight`` S (n, n) positive semi-definite (a vector is a diagonal,
    a number a multiple of the identity). ``contact_stiffness`` is K̂_E (m, m), ``"estimate"``
    (identified from each trial) or None (no surface in the model). ``substeps`` RK4 steps per
    sample discretise the linearised loop; ``linearization_cutoff_hz`` [Hz] smooths the joint
    velocities and accelerations it is taken at (a task other than X = q). ``q_filter``
    low-passes Δm (zero phase); ``delay_samples`` is the control delay it leads by
    (:func:`ilic.laws.base.apply_lead`). ``implementation`` ``"fast"`` runs the linearisation
    and the Riccati recursion compiled where built, ``"numpy"`` in numpy. With
    ``contact_stiffness="estimate"`` the surface's Coulomb friction is identified too, on the
    samples sliding faster than ``sliding_speed`` [m/s or rad/s, the task's units]
    (:func:`estimate_contact_friction`).
    """

    impedance: TargetImpedance
    gains: FeedbackGains
    task: TaskSpace
    error_weight: np.ndarray
    change_weight: np.ndarray
    size_weight: np.ndarray | float = 0.0
    contact_stiffness: np.ndarray | Literal["estimate"] | None = "estimate"
    substeps: int = 2
    linearization_cutoff_hz: float = LINEARIZATION_CUTOFF_HZ
    q_filter: QFilter | None = None
    delay_samples: int = 0
    implementation: Literal["fast", "numpy"] = "fast"
    sliding_speed: float = SLIDING_SPEED

    def __post_init__(self) -> None:
        check_parts(self)
        m, n = self.task.dim, self.task.robot.nv
        object.__setattr__(self, "delay_samples", check_delay(self.delay_samples))
        if self.impedance.dim != m:
            raise InputError(f"impedance has {self.impedance.dim} axes, the task space {m}")
        if self.gains.dim != n:
            raise InputError(f"gains are for {self.gains.dim} joints, the robot has {n}")
        q_weight = check.symmetric_positive_definite(
            self.error_weight, m, "error_weight (Q)", semidefinite=True
        )
        if not np.any(q_weight):
            raise InputError("error_weight (Q) must not be zero: the cost would ignore w")
        object.__setattr__(self, "error_weight", q_weight)
        r_weight = check.symmetric_positive_definite(self.change_weight, n, "change_weight (R)")
        object.__setattr__(self, "change_weight", r_weight)
        s_weight = check.symmetric_positive_definite(
            self.size_weight, n, "size_weight (S)", semidefinite=True
        )
        object.__setattr__(self, "size_weight", s_weight)
        stiffness = self.contact_stiffness
        if isinstance(stiffness, str):
            if stiffness != "estimate":
                raise InputError(
                    f"contact_stiffness must be a matrix, 'estimate' or None, got {stiffness!r}"
                )
        elif stiffness is not None:
            matrix = check.symmetric_positive_definite(
                stiffness, m, "contact_stiffness (K̂_E)", semidefinite=True
            )
            object.__setattr__(self, "contact_stiffness", matrix)
        if not isinstance(self.substeps, int) or self.substeps < 1:
            raise InputError(f"substeps must be an integer >= 1, got {self.substeps!r}")
        cutoff = check.positive(self.linearization_cutoff_hz, "linearization_cutoff_hz", "Hz")
        object.__setattr__(self, "linearization_cutoff_hz", cutoff)
        object.__setattr__(
            self, "sliding_speed", check.positive(self.sliding_speed, "sliding_speed", "m/s")
        )
        if self.implementation not in ("fast", "numpy"):
            raise InputError(
                f"implementation must be 'fast' or 'numpy', got {self.implementation!r}"
            )

    @classmethod
    def for_setup(
        cls,
        setup: Setup,
        regularization: float = REGULARIZATION,
        *,
        null_space_weight: float = NULL_SPACE_WEIGHT,
        error_weight: np.ndarray | float | None = None,
        size_weight: np.ndarray | float = 0.0,
        contact_stiffness: np.ndarray | Literal["estimate"] | None = "estimate",
        q_filter: QFilter | None = None,
        delay_samples: int = 0,
    ) -> NormOptimalLaw:
        """The law on a setup's nominal robot, target, gains and task, with Q =
        ``error_weight`` (default I) and R from :func:`default_change_weight` (ρ =
        ``regularization``, ν = ``null_space_weight``)."""
        check_setup(setup)
        m = setup.task.dim
        q_weight = check.symmetric_positive_definite(
            np.eye(m) if error_weight is None else error_weight, m, "error_weight (Q)",
            semidefinite=True,
        )  # fmt: skip
        change_weight = default_change_weight(setup, q_weight, regularization, null_space_weight)
        return cls(
            setup.impedance, setup.gains, setup.task, q_weight, change_weight,
            size_weight, contact_stiffness, setup.settings.substeps,
            q_filter=q_filter, delay_samples=delay_samples,
        )  # fmt: skip

    def mismatch(self, setup: Setup) -> str | None:
        """How ``setup`` differs from the loop this law linearises (None: it does not)."""
        differences = loop_differences(setup, self)
        if not differences:
            return None
        return (
            f"the norm-optimal law was built for other {', '.join(differences)} than the "
            "setup's (build it with NormOptimalLaw.for_setup(setup))"
        )

    # -- the update ----------------------------------------------------------------------
    def joint_motion(self, trial: MeasuredTrial) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q̂, v̂, â) the loop is linearised at: for X = q on every joint the learner's own
        X̂, Ẋ̂, Ẍ̂; otherwise the measured q with v̂, â by the FFT filter at
        ``linearization_cutoff_hz`` (capped at the Nyquist frequency)."""
        n = self.task.robot.nv
        if isinstance(self.task, JointSpace) and list(self.task.axes) == list(range(n)):
            return trial.q, trial.xd, trial.xdd
        rate = trial.sampling_rate
        lowest = rate / trial.samples
        cutoff = min(max(self.linearization_cutoff_hz, lowest), rate / 2)
        _, v, a = fft_derivatives(trial.q, trial.dt, cutoff)
        return trial.q, v, a

    def stiffness_for(self, trial: MeasuredTrial) -> np.ndarray:
        """K̂_E (m, m) used for one trial: given, none, or what the learner identified
        (:func:`ilic.laws.plant_inversion.identified_stiffness`)."""
        m = self.task.dim
        if self.contact_stiffness is None:
            return np.zeros((m, m))
        if isinstance(self.contact_stiffness, str):
            return identified_stiffness(self.task, trial)
        return self.contact_stiffness

    def surface_along(self, trial: MeasuredTrial) -> np.ndarray:
        """K̂_i (N, m, m) per sample: K̂_E, and where the trial slides along an identified
        surface with friction μ̂, k (n − μ̂ u_i) nᵀ (:func:`estimate_contact_friction`)."""
        stiffness = self.stiffness_for(trial)
        along = np.broadcast_to(stiffness, (trial.samples, *stiffness.shape)).copy()
        if isinstance(self.contact_stiffness, str):
            friction, directions, normal = estimate_contact_friction(
                trial.xd, trial.force, trial.contact, stiffness, self.sliding_speed
            )
            if friction > 0:
                k = _rank_one(stiffness)[0]
                sliding = np.any(directions != 0, axis=1)
                coupled = k * (normal[None] - friction * directions)[:, :, None] * normal
                along[sliding] = coupled[sliding]
        return along

    def linearize(self, trial: MeasuredTrial) -> LiftedLoop:
        """The nominal loop linearised along the measured trial (:mod:`ilic.laws.lifted_loop`)."""
        q, v, a = self.joint_motion(trial)
        return linearize_along(
            self.task, self.impedance, self.gains, q, v, a, trial.contact,
            self.surface_along(trial), trial.dt, self.substeps,
            implementation=self.implementation,
        )  # fmt: skip

    def update(self, trial: MeasuredTrial) -> np.ndarray:
        """m_{k+1} from the measured trial: ŵ_k, the applied m_k, q̂_k, F̂_k and contact."""
        loop = self.linearize(trial)
        # with a delay d the m_k(t_i) commanded at t_i acts at t_{i+d}: the cost's ‖m‖_S is
        # on the feedforward as it acts, and the change is applied d samples earlier
        acting = _delayed(trial.m, self.delay_samples)
        change = norm_optimal_update(
            loop, trial.w, acting, self.error_weight, self.change_weight, self.size_weight,
            implementation=self.implementation,
        )  # fmt: skip
        if self.q_filter is not None:
            change = self.q_filter.apply(change, trial.sampling_rate)
        return trial.m + apply_lead(change, self.delay_samples)

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for a history's metadata."""
        stiffness = self.contact_stiffness
        return {
            "kind": "norm_optimal",
            "Q": self.error_weight.tolist(),
            "R": self.change_weight.tolist(),
            "S": np.asarray(self.size_weight).tolist(),
            "contact_stiffness": (
                stiffness if stiffness is None or isinstance(stiffness, str) else stiffness.tolist()
            ),
            "substeps": self.substeps,
            "linearization_cutoff_hz": self.linearization_cutoff_hz,
            "sliding_speed": self.sliding_speed,
            "q_filter": None if self.q_filter is None else vars(self.q_filter),
            "delay_samples": self.delay_samples,
        }


def _rank_one(stiffness: np.ndarray) -> tuple[float, np.ndarray]:
    """(k, n) of K̂_E = k n nᵀ (its largest eigenvalue and eigenvector)."""
    values, vectors = np.linalg.eigh(0.5 * (stiffness + stiffness.T))
    return float(values[-1]), vectors[:, -1]


def estimate_contact_friction(
    velocity: np.ndarray,
    force: np.ndarray,
    contact: np.ndarray,
    stiffness: np.ndarray,
    sliding_speed: float = SLIDING_SPEED,
) -> tuple[float, np.ndarray, np.ndarray]:
    """(μ̂, u, n) of a surface K̂_E = k n nᵀ from a trial, n oriented along the force the
    surface exerts (mean n·F > 0 in contact): on the contact samples sliding faster
    than ``sliding_speed`` (tangential Ẋ_t = Ẋ − (n·Ẋ) n), u_i = Ẋ_t / |Ẋ_t| and μ̂ >= 0 the
    least-squares slope of −F_t·u ≈ μ F_n (F_n = n·F, F_t = F − F_n n): Coulomb friction that
    opposes sliding with μ times the normal force. u is zero on the other samples; μ̂ = 0 with
    fewer than 3 sliding samples or no surface. A change of the normal force then drags the
    tangential force along, δF_t = −μ̂ u δF_n, which is what k (n − μ̂ u) nᵀ adds to K̂_E."""
    count, m = force.shape
    directions = np.zeros((count, m))
    k, normal = _rank_one(stiffness)
    rows = np.asarray(contact, dtype=bool)
    if k <= 0 or not rows.any():
        return 0.0, directions, normal
    if (force[rows] @ normal).mean() < 0:
        normal = -normal
    normal_force = force @ normal
    tangential_force = force - normal_force[:, None] * normal
    tangential_velocity = velocity - (velocity @ normal)[:, None] * normal
    speed = np.linalg.norm(tangential_velocity, axis=1)
    sliding = rows & (speed > sliding_speed) & (normal_force > 0)
    if sliding.sum() < 3:
        return 0.0, directions, normal
    directions[sliding] = tangential_velocity[sliding] / speed[sliding, None]
    resisting = -np.einsum("im,im->i", tangential_force[sliding], directions[sliding])
    friction = float(
        resisting @ normal_force[sliding] / (normal_force[sliding] @ normal_force[sliding])
    )
    if friction <= 0:
        return 0.0, np.zeros((count, m)), normal
    return friction, directions, normal


def default_change_weight(
    setup: Setup,
    error_weight: np.ndarray,
    regularization: float = REGULARIZATION,
    null_space_weight: float = NULL_SPACE_WEIGHT,
) -> np.ndarray:
    """R = ρ Ĝᵀ Q Ĝ + ν s² M̂⁻¹ N M̂⁻¹ at q_d(0): Ĝ = M_m J M̂⁻¹ is the instantaneous gain of
    m on w (eq. 17's), so that ρ is dimensionless (where the loop's gain is Ĝ, one trial
    leaves ρ / (1 + ρ) of the error); N = (I − J⁺J)ᵀ(I − J⁺J) projects on the joint
    accelerations the task does not see (zero unless the arm is redundant), and
    s = ‖Ĝ‖ / ‖J M̂⁻¹‖ gives them the impedance error's scale, so that a change of m that
    only moves the null space costs ν times what the impedance error it would cancel costs.
    Without it the minimiser drives large null-space motions whose small, delayed effect on w
    the linearisation does not hold (on the Panda: 0.6 rad of elbow motion in one trial)."""
    rho = check.positive(regularization, "regularization (ρ)")
    nu = check.non_negative(null_space_weight, "null_space_weight (ν)")
    q0 = setup.joint_samples.position[0]
    jacobian = jacobians_along(setup.task, q0[None])[0][0]
    inverse_mass = np.linalg.inv(setup.robot.mass_matrix(q0))
    instantaneous = setup.impedance.inertia @ jacobian @ inverse_mass
    weight = rho * instantaneous.T @ error_weight @ instantaneous
    projector = np.eye(setup.robot.nv) - np.linalg.pinv(jacobian) @ jacobian
    if np.abs(projector).max() > 1e-9:
        scale = np.linalg.norm(instantaneous) / np.linalg.norm(jacobian @ inverse_mass)
        null = projector @ inverse_mass
        weight = weight + nu * scale**2 * null.T @ null
    weight = 0.5 * (weight + weight.T)
    if np.linalg.eigvalsh(weight).min() <= 1e-12 * np.abs(weight).max():
        raise InputError(
            "the default change_weight (R) is singular at q_d(0): the weighted impedance error "
            "does not see every joint (a zero in error_weight, or null_space_weight = 0 on a "
            "redundant arm); give change_weight (R) explicitly"
        )
    return weight


def _delayed(m: np.ndarray, delay_samples: int) -> np.ndarray:
    """m(t_{i−d}) at every sample, m(t_0) held over the first d samples."""
    if delay_samples == 0:
        return m
    out = np.empty_like(m)
    out[delay_samples:] = m[:-delay_samples]
    out[:delay_samples] = m[0]
    return out

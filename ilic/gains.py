"""The learning-gain condition of Theorem 1 (eq. 17) along a trajectory, and gain design.

p(t) = ‖I_n − L(q)(M_m + M_E(X)) J(q) R(q)⁻¹‖, R = M + JᵀM_E J, at every sample; eq. 17
asks for p(t) ≤ p < 1. For a redundant arm (task dimension m < n) the n×n matrix has a
rank-deficient L(·)J part and its norm cannot fall below 1; what governs w is the
task-space contraction p_w(t) = ‖I_m − (M_m + M_E) J R⁻¹ L‖. It makes the impedance
error contract; it says nothing about the null-space motion, which the joint PD loop
(eq. 7) must keep bounded.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin
from scipy import optimize

from ilic.errors import InputError
from ilic.learning import LearningLaw
from ilic.records import TrialRecord
from ilic.robot import RobotModel
from ilic.setup import FeedbackGains, Setup


@dataclass(frozen=True)
class ContractionProfile:
    """p(t) of eq. 17 (and the task-space p_w(t)) along a trajectory."""

    time: np.ndarray  # (N,) [s]
    q: np.ndarray  # (N, n) configurations
    norm: np.ndarray  # (N,) p(t), n×n matrix of eq. 17
    task_norm: np.ndarray  # (N,) p_w(t), m×m task-space contraction
    contact: np.ndarray  # (N,) M_E active or environment touching
    redundant: bool  # task dimension m < n

    @property
    def governing(self) -> np.ndarray:
        """The profile that governs w: p for m = n, p_w for a redundant arm."""
        return self.task_norm if self.redundant else self.norm

    @property
    def worst(self) -> int:
        """Index of the sample with the largest governing norm."""
        return int(np.argmax(self.governing))

    @property
    def max(self) -> float:
        return float(self.governing[self.worst])

    @property
    def holds(self) -> bool:
        """Eq. 17 (task-space form for redundant arms): max p < 1."""
        return self.max < 1.0


def _samples_of(setup: Setup, trajectory: TrialRecord | np.ndarray | None) -> np.ndarray:
    if trajectory is None:
        return setup.joint_samples.position
    q = trajectory.q if isinstance(trajectory, TrialRecord) else np.asarray(trajectory, float)
    if q.ndim != 2 or q.shape[1] != setup.robot.nv:
        raise InputError(f"trajectory must have shape (N, {setup.robot.nv}), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InputError(
            f"trajectory is not finite at sample {int(np.argwhere(~np.isfinite(q))[0, 0])}"
        )
    return q


@dataclass(frozen=True)
class PlantTerms:
    """At every sample: R = M + JᵀM_E J (N, n, n), J (N, m, n), M_m + M_E (N, m, m), and
    whether the arm touches the environment (N,)."""

    mass: np.ndarray
    jacobian: np.ndarray
    target: np.ndarray
    contact: np.ndarray


def plant_terms_along(
    setup: Setup, q_all: np.ndarray, times: np.ndarray, robot: RobotModel | None = None
) -> PlantTerms:
    """Eq. 17's plant terms at every sample: Pinocchio and the environment are called per
    sample, the rest is batched. ``robot`` supplies M(q); kinematics come from the setup."""
    task, env = setup.task, setup.environment
    robot = robot or setup.robot
    rows = list(task.axes)
    count, n, m = len(q_all), setup.robot.nv, task.dim
    masses, jacobians = np.empty((count, n, n)), np.empty((count, m, n))
    contact = np.zeros(count, dtype=bool)
    env_inertias: dict[int, np.ndarray] = {}
    for i, q in enumerate(q_all):
        masses[i] = pin.crba(robot.model, robot.data, q)
        x, jac, _ = task._full(q, None)  # trusted: q comes validated
        x, jacobians[i] = x[rows], jac[rows]
        contact[i] = env.in_contact(x, float(times[i]))
        env_inertia = env.inertia(x, float(times[i]))
        if env_inertia is not None:
            env_inertias[i] = env_inertia
    masses = np.triu(masses) + np.swapaxes(np.triu(masses, 1), 1, 2)  # CRBA fills the upper part
    targets = np.repeat(setup.impedance.inertia[None], count, axis=0)
    for i, env_inertia in env_inertias.items():
        targets[i] += env_inertia
        masses[i] += jacobians[i].T @ env_inertia @ jacobians[i]
        contact[i] = True
    return PlantTerms(masses, jacobians, targets, contact)


def plant_matrices_along(
    setup: Setup, q_all: np.ndarray, times: np.ndarray, robot: RobotModel | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 17's plant at every sample: A = (M_m + M_E) J R⁻¹ (N, m, n), R = M + JᵀM_E J
    (N, n, n) and the contact flags (N,). ``robot`` supplies M(q) (e.g. a perturbed model);
    kinematics come from the setup."""
    terms = plant_terms_along(setup, q_all, times, robot)
    right = np.swapaxes(terms.target @ terms.jacobian, 1, 2)  # ((M_m + M_E) J)ᵀ, (N, n, m)
    try:
        plants = np.swapaxes(np.linalg.solve(np.swapaxes(terms.mass, 1, 2), right), 1, 2)
    except np.linalg.LinAlgError:
        n = terms.mass.shape[1]
        i = next(i for i in range(len(q_all)) if np.linalg.matrix_rank(terms.mass[i]) < n)
        where = f"sample {i} (t = {times[i]:.4f} s): " if len(q_all) > 1 else ""
        raise InputError(
            f"{where}R = M + JᵀM_E J is singular at q = {np.round(q_all[i], 4).tolist()}"
        ) from None
    return plants, terms.mass, terms.contact


def eq17_profile(
    setup: Setup,
    law: LearningLaw,
    trajectory: TrialRecord | np.ndarray | None = None,
    order: float | str = 2,
    robot: RobotModel | None = None,
) -> ContractionProfile:
    """Eq. 17 at every sample of ``trajectory`` (a record, an (N, n) array of q, or the
    reference q_d). ``order`` is the induced norm (numpy ``ord``: 2, 1, inf, 'fro').
    ``robot`` evaluates M(q) on another model (e.g. with mass errors) than L was built on."""
    q_all = _samples_of(setup, trajectory)
    n, m = setup.robot.nv, setup.task.dim
    time = np.arange(len(q_all)) / setup.settings.sampling_rate
    plants, _, contact = plant_matrices_along(setup, q_all, time, robot)
    gains = law.gains_along(q_all, m)  # (N, n, m)
    norms = np.linalg.norm(np.eye(n) - gains @ plants, ord=order, axis=(1, 2))
    task_norms = np.linalg.norm(np.eye(m) - plants @ gains, ord=order, axis=(1, 2))
    return ContractionProfile(time, q_all, norms, task_norms, contact, redundant=m < n)


# -- design ------------------------------------------------------------------------
@dataclass(frozen=True)
class ModelBasedGain:
    """L(q) = γ R(q) J⁺(q) (M_m + M_E)⁻¹ on the setup's nominal model (design b): a
    function of q, with :meth:`along` for every sample of a trajectory at once."""

    setup: Setup
    gamma: float

    def __call__(self, q: np.ndarray) -> np.ndarray:
        return self.along(np.asarray(q, dtype=float)[None])[0]

    def along(self, q_all: np.ndarray) -> np.ndarray:
        """L(q_i) at every sample, (N, n, m)."""
        terms = plant_terms_along(self.setup, q_all, np.zeros(len(q_all)))
        pseudo_inverse = np.linalg.pinv(terms.jacobian)  # (N, n, m)
        return self.gamma * terms.mass @ pseudo_inverse @ np.linalg.inv(terms.target)


def model_based_gain(setup: Setup, gamma: float = 0.5) -> ModelBasedGain:
    """L(q) = γ R(q) J⁺(q) (M_m + M_E)⁻¹ (design b, J⁺ Moore–Penrose): on the nominal model
    (M_m + M_E) J R⁻¹ L = γ I_m, so the task-space contraction is |1 − γ| everywhere. On a
    redundant arm R J⁺ keeps the update out of the null space's way (the alternative
    γ pinv((M_m + M_E) J R⁻¹) also gives γ I_m but drove the Panda's null space 2.4 rad)."""
    if not 0 < gamma < 2:
        raise InputError(f"gamma must be in (0, 2) for |1 - gamma| < 1, got {gamma}")
    return ModelBasedGain(setup, gamma)


def design_constant_gain(
    setup: Setup,
    trajectory: TrialRecord | np.ndarray | None = None,
    *,
    diagonal: bool = True,
    samples: int = 120,
) -> tuple[np.ndarray, float]:
    """A constant L (design a) that minimises max p of eq. 17 (task-space p_w for a
    redundant arm) over the trajectory; returns (L, achieved max). Diagonal L needs m = n."""
    q_all = _samples_of(setup, trajectory)
    n, m = setup.robot.nv, setup.task.dim
    if diagonal and m != n:
        raise InputError(f"a diagonal L needs a square task (m = n), got m = {m}, n = {n}")
    pick = np.linspace(0, len(q_all) - 1, min(samples, len(q_all))).round().astype(int)
    plants = plant_matrices_along(setup, q_all[pick], np.zeros(len(pick)))[0]
    start = np.linalg.pinv(plants.mean(axis=0))
    redundant = m < n

    def unpack(x: np.ndarray) -> np.ndarray:
        return np.diag(x) if diagonal else x.reshape(n, m)

    def worst(x: np.ndarray) -> float:
        gain = unpack(x)
        loops = plants @ gain if redundant else gain @ plants
        return float(
            np.linalg.norm(np.eye(m if redundant else n) - loops, ord=2, axis=(1, 2)).max()
        )

    x0 = np.diag(start).copy() if diagonal else start.ravel()
    options = {"maxiter": 4000 * x0.size, "xatol": 1e-10, "fatol": 1e-12}
    result = optimize.minimize(worst, x0, method="Nelder-Mead", options=options)
    best = result.x if result.fun < worst(x0) else x0
    gain = unpack(best)
    law = LearningLaw(gain)
    return gain, eq17_profile(setup, law, q_all).max


def scaled_mass_robot(robot: RobotModel, scales: np.ndarray) -> RobotModel:
    """A copy of the robot whose link inertias (mass, first and second moments) are scaled
    per joint body by ``scales`` (one per movable joint) — a model error for robustness."""
    model = robot.model.copy()
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        s = float(scales[j - 1])
        model.inertias[j] = pin.Inertia(s * inertia.mass, inertia.lever, s * inertia.inertia)
    copy = RobotModel(model, name=f"{robot.name} (masses scaled)")
    return copy


def robustness(
    setup: Setup,
    law: LearningLaw,
    error: float = 0.2,
    draws: int = 20,
    seed: int = 0,
    stride: int = 10,
) -> dict[str, float]:
    """Max p of eq. 17 when the true link masses differ by up to ±``error`` (uniform
    ±error on all links, and ``draws`` random per-link scalings in [1 − error, 1 + error]),
    on every ``stride``-th sample of the reference."""
    if not 0 < error < 1:
        raise InputError(f"error must be in (0, 1) (a fraction of each mass), got {error}")
    rng = np.random.default_rng(seed)
    n = setup.robot.nv
    cases = [np.full(n, 1 - error), np.full(n, 1 + error)]
    cases += [rng.uniform(1 - error, 1 + error, n) for _ in range(draws)]
    q = setup.joint_samples.position[::stride]
    worst = [
        eq17_profile(setup, law, q, robot=scaled_mass_robot(setup.robot, s)).max for s in cases
    ]
    return {"error": error, "max_p_lighter": worst[0], "max_p_heavier": worst[1],
            "max_p_random": float(max(worst[2:])), "max_p": float(max(worst))}  # fmt: skip


def matched_pd_gains(setup: Setup, q: np.ndarray | None = None) -> FeedbackGains:
    """PD gains matched to the target impedance (remedy c), at q̄ (default mid-reference).

    With K_m = r_k M_m and C_m = r_c M_m (scalar ratios): K_p = r_k M̄, K_v = r_c M̄, so the
    PD loop has the target's dynamics in every joint direction, null space included.
    Otherwise K_p = M̄ J̄⁺M_m⁻¹K_m J̄ and K_v = M̄ J̄⁺M_m⁻¹C_m J̄, symmetrised (for X = q:
    M̄ M_m⁻¹K_m), with, for a redundant arm, a null-space stiffness of the mean diagonal.
    Either way m → w is then ≈ −M_m M⁻¹ (J = I), a constant (design note 2)."""
    ref = setup.joint_samples.position
    q_bar = ref[len(ref) // 2] if q is None else np.asarray(q, dtype=float)
    mass = setup.robot.mass_matrix(q_bar)
    inverse_target = np.linalg.inv(setup.impedance.inertia)
    ratio_k = setup.impedance.stiffness @ inverse_target
    ratio_c = setup.impedance.damping @ inverse_target
    eye = np.eye(setup.task.dim)
    r_k, r_c = float(ratio_k[0, 0]), float(ratio_c[0, 0])
    if np.allclose(ratio_k, r_k * eye) and np.allclose(ratio_c, r_c * eye):
        return FeedbackGains(r_k * mass, r_c * mass)
    jac = setup.task.jacobian(q_bar)
    pinv = np.linalg.pinv(jac)

    def matched(target_gain: np.ndarray) -> np.ndarray:
        gain = mass @ pinv @ inverse_target @ target_gain @ jac
        gain = 0.5 * (gain + gain.T)
        if jac.shape[0] < jac.shape[1]:  # keep the null space stiff enough to be PD
            projector = np.eye(jac.shape[1]) - pinv @ jac
            gain = gain + np.trace(gain) / jac.shape[1] * projector.T @ projector
        return gain

    return FeedbackGains(matched(setup.impedance.stiffness), matched(setup.impedance.damping))


def with_gains(setup: Setup, gains: FeedbackGains) -> Setup:
    """The setup with other PD gains."""
    return replace(setup, gains=gains)

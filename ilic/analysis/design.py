"""Designing gains: a constant L that minimises eq. 17's norm, PD gains matched to the
target or stiff enough for gravity, the trial-0 gravity sag of PD gains, robustness to mass
errors, and the proposals of ``ilic design-gains``.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin

from ilic import _validation as check
from ilic.analysis.eq17 import (
    check_analysis,
    eq17_profile,
    plant_matrices_along,
    trajectory_samples,
)
from ilic.analysis.monotonic import monotonic_convergence
from ilic.errors import InputError
from ilic.io.text import format_matrix
from ilic.laws.eq16 import LearningLaw, ModelBasedGain
from ilic.laws.q_filter import QFilter
from ilic.robot import RobotModel
from ilic.sim.record import TrialRecord
from ilic.sim.setup import FeedbackGains, Setup


def design_constant_gain(
    setup: Setup,
    trajectory: TrialRecord | np.ndarray | None = None,
    *,
    diagonal: bool = True,
    samples: int = 120,
) -> tuple[np.ndarray, float]:
    """A constant L (design a) that minimises max p of eq. 17 (task-space p_w for a
    redundant arm) over the trajectory; returns (L, achieved max). Diagonal L needs m = n."""
    check_analysis(setup)
    check.instance(diagonal, bool, "diagonal", "True or False")
    samples = check.integer(samples, "samples", 1)
    q_all = trajectory_samples(setup, trajectory)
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
    from scipy import optimize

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


@dataclass(frozen=True)
class MassRobustness:
    """Max p of eq. 17 when the arm's link masses differ from the model's by up to ±error."""

    error: float  # fraction of each link's mass
    max_p_lighter: float  # every link (1 − error) times the model's
    max_p_heavier: float  # every link (1 + error) times
    max_p_random: float  # worst of the random per-link scalings
    max_p: float  # worst of all

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


def robustness(
    setup: Setup,
    law: LearningLaw,
    error: float = 0.2,
    draws: int = 20,
    seed: int = 0,
    stride: int = 10,
) -> MassRobustness:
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
    return MassRobustness(error, worst[0], worst[1], float(max(worst[2:])), float(max(worst)))


def matched_pd_gains(setup: Setup, q: np.ndarray | None = None) -> FeedbackGains:
    """PD gains matched to the target impedance (remedy c), at q̄ (default mid-reference).

    With K_m = r_k M_m and C_m = r_c M_m (scalar ratios): K_p = r_k M̄, K_v = r_c M̄, so the
    PD loop has the target's dynamics in every joint direction, null space included.
    Otherwise K_p = M̄ J̄⁺M_m⁻¹K_m J̄ and K_v = M̄ J̄⁺M_m⁻¹C_m J̄, symmetrised (for X = q:
    M̄ M_m⁻¹K_m), with, for a redundant arm, a null-space stiffness of the mean diagonal.
    Either way m → w is then ≈ −M_m M⁻¹ (J = I), a constant (docs/eq17_long_trials.md)."""
    check_analysis(setup)
    ref = setup.joint_samples.position
    q_bar = ref[len(ref) // 2] if q is None else check.vector(q, setup.robot.nv, "q")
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


@dataclass(frozen=True)
class GravitySag:
    """Where gravity alone puts the arm in trial 0 (m_0 = 0) under PD gains (eq. 7).

    At rest, eq. 2 with u of eq. 7 gives K_p (q_d − q) = g(q), so the arm sags by
    δq = K_p⁻¹ g(q_d) (to first order) below the reference: it leaves a joint's limits where
    q_d − δq does (at any sample, quasi-statically), and gravity alone pushes it into the
    environment where, with the reference at rest and free of the surface, h(q_d − δq)
    penetrates it (there the static sag is the arm's true deflection).
    """

    time: np.ndarray  # (N,) [s]
    sag: np.ndarray  # (N, n) δq [rad | m]
    beyond_limits: tuple[str, ...]  # joints whose q_d − δq leaves [lower, upper]
    penetration: float  # deepest penetration of h(q_d − δq) where X_d rests free [task units]
    penetration_time: float | None  # [s], None when it never penetrates
    penetration_unit: str = ""  # unit of the surface's normal axis

    @property
    def ok(self) -> bool:
        return not self.beyond_limits and self.penetration_time is None

    def problems(self, joint_names: list[str]) -> str:
        """One sentence: what gravity alone does under these gains ('' when nothing)."""
        worst = np.abs(self.sag).max(axis=0)
        j = int(np.argmax(worst))
        parts = []
        if self.beyond_limits:
            parts.append(f"beyond the limits of {', '.join(self.beyond_limits)}")
        if self.penetration_time is not None:
            unit = f" {self.penetration_unit}" if self.penetration_unit else ""
            parts.append(
                f"{self.penetration:.3g}{unit} into the surface at t = "
                f"{self.penetration_time:.3f} s where the reference rests clear of it"
            )
        if not parts:
            return ""
        return (
            f"gravity alone would push the arm {' and '.join(parts)} in trial 0 (largest sag "
            f"K_p^-1 g(q_d): {worst[j]:.3g} on {joint_names[j]})"
        )


def gravity_sag(setup: Setup, gains: FeedbackGains | None = None, stride: int = 1) -> GravitySag:
    """The trial-0 sag δq = K_p⁻¹ g(q_d) along the reference under ``gains`` (default the
    setup's), and whether it crosses a joint limit or the environment (:class:`GravitySag`)."""
    gains = setup.gains if gains is None else gains
    robot = setup.robot
    time = setup.settings.time[::stride]
    q_ref = setup.joint_samples.position[::stride]
    gravity = np.array([robot.gravity(q) for q in q_ref])
    sag = np.linalg.solve(gains.stiffness, gravity.T).T
    sagged = q_ref - sag
    outside = (sagged < robot.lower_limits) | (sagged > robot.upper_limits)
    beyond = tuple(robot.joint_names[j] for j in np.flatnonzero(outside.any(axis=0)))
    environment = setup.environment
    penetration, when, unit = 0.0, None, ""
    depth_of = getattr(environment, "penetration", None)
    if depth_of is not None:
        x_ref = setup.task_samples.position[::stride]
        speed = np.abs(setup.joint_samples.velocity[::stride]).max(axis=1)
        free = np.array([depth_of(x) <= 0 for x in x_ref]) & (speed < 1e-9)
        depth = np.array([
            depth_of(setup.task.position(q)) if f else 0.0
            for q, f in zip(sagged, free, strict=True)
        ])  # fmt: skip
        if depth.max() > 0:
            i = int(np.argmax(depth))
            penetration, when = float(depth[i]), float(time[i])
            unit = setup.task.units[int(np.argmax(np.abs(environment.normal)))]
    return GravitySag(time, sag, beyond, penetration, when, unit)


def gravity_gains(
    setup: Setup, max_sag: float | np.ndarray, gains: FeedbackGains | None = None
) -> FeedbackGains:
    """PD gains stiff enough for gravity: ``gains`` (default: matched to the target,
    :func:`matched_pd_gains`) with joint j stiffened, K_p → S K_p S and K_v → S^½ K_v S^½
    (S = diag(s), s_j ≥ 1: the joint's damping ratio kept), until the trial-0 sag
    |K_p⁻¹ g(q_d)|_j stays below ``max_sag`` [rad | m, one value or one per joint] along the
    reference."""
    base = matched_pd_gains(setup) if gains is None else gains
    n = setup.robot.nv
    values = check.finite_array(max_sag, "max_sag")
    if values.ndim > 1 or values.size not in (1, n):
        raise InputError(f"max_sag must be one value or one per joint ({n}), got shape "
                         f"{values.shape}")  # fmt: skip
    bound = np.broadcast_to(values.reshape(-1), (n,)).copy()
    if np.any(bound <= 0):
        raise InputError(f"max_sag must be > 0 (rad | m), got {values.tolist()}")
    q_ref = setup.joint_samples.position[:: max(1, setup.settings.samples // 200)]
    gravity = np.array([setup.robot.gravity(q) for q in q_ref])
    scale = np.ones(n)
    kp, kv = base.stiffness, base.damping
    for _ in range(60):
        stiff = scale[:, None] * base.stiffness * scale[None, :]
        sag = np.abs(np.linalg.solve(stiff, gravity.T)).max(axis=1)
        ratio = sag / bound
        if np.all(ratio <= 1.0 + 1e-9):
            break
        scale = scale * np.sqrt(np.maximum(ratio, 1.0))
    root = np.sqrt(scale)
    kp = scale[:, None] * base.stiffness * scale[None, :]
    kv = root[:, None] * base.damping * root[None, :]
    return FeedbackGains(0.5 * (kp + kp.T), 0.5 * (kv + kv.T))


def with_gains(setup: Setup, gains: FeedbackGains) -> Setup:
    """The setup with other PD gains."""
    return replace(setup, gains=gains)


@dataclass(frozen=True)
class Proposal:
    """One set of gains that :func:`design_gains` proposes, with what the checks predict.

    ``gains`` holds the proposal in the command line's text (``--L``, ``--Kp``, ...) or its
    parameters (γ, a Q-filter's cutoff and order)."""

    name: str
    gains: dict[str, Any]
    monotonic_factor: float  # predicted worst per-trial factor (ilic.analysis.monotonic)
    monotonic: bool | None = None  # no growth predicted (None: not evaluated)
    max_p: float | None = None  # eq. 17 (None: not evaluated)
    growth_band_hz: tuple[float, float] | None = None
    slowest_learned_factor: float | None = None
    robustness: MassRobustness | None = None
    note: str = ""
    rejected: str = ""  # why the proposal cannot be used (e.g. gravity alone crosses a limit)

    def to_dict(self) -> dict[str, Any]:
        """The gains and every figure that was evaluated (JSON-serialisable)."""
        out: dict[str, Any] = dict(self.gains)
        for key in ("max_p", "monotonic_factor", "monotonic", "growth_band_hz",
                    "slowest_learned_factor"):  # fmt: skip
            value = getattr(self, key)
            if value is not None:
                out[key] = list(value) if isinstance(value, tuple) else value
        if self.robustness is not None:
            out["robustness"] = self.robustness.to_dict()
        if self.note:
            out["note"] = self.note
        if self.rejected:
            out["rejected"] = self.rejected
        return out


@dataclass(frozen=True)
class GainDesign:
    """The proposals of :func:`design_gains`: a constant L (design a) and the model-based
    L(q) (design b); where the constant L is not monotonic, remedies (design c)."""

    proposals: tuple[Proposal, ...]
    remedies: tuple[Proposal, ...]
    monotonic: bool  # the constant L converges monotonically as it is

    def proposal(self, name: str) -> Proposal:
        """A proposal or remedy by name (InputError listing the names)."""
        for item in (*self.proposals, *self.remedies):
            if item.name == name:
                return item
        names = ", ".join(p.name for p in (*self.proposals, *self.remedies))
        raise InputError(f"no proposal {name!r}; proposals: {names}")

    def to_dict(self) -> dict[str, Any]:
        return {
            "proposals": {p.name: p.to_dict() for p in self.proposals},
            "remedies": {r.name: r.to_dict() for r in self.remedies},
            "monotonic": self.monotonic,
        }


def design_gains(setup: Setup, *, gamma: float = 0.5) -> GainDesign:
    """Proposals (design a, b, c) with their eq. 17 norms and predicted monotonic factors."""
    check_analysis(setup)
    n, m = setup.robot.nv, setup.task.dim
    constant, p_constant = design_constant_gain(setup, diagonal=m == n)
    mono = monotonic_convergence(setup, LearningLaw(constant))
    model_gain = ModelBasedGain.for_setup(setup, gamma)
    model_law = LearningLaw(model_gain)
    proposals = (
        Proposal(
            "constant_L", {"L": format_matrix(constant)}, mono.worst_factor, mono.holds,
            p_constant, mono.bad_band_hz(),
        ),
        Proposal(
            "model_based_L", {"gamma": gamma, "formula": "L(q) = γ R(q) J⁺(q) (M_m + M_E)⁻¹"},
            monotonic_convergence(setup, model_law).worst_factor,
            max_p=eq17_profile(setup, model_law).max, robustness=robustness(setup, model_law),
            note=model_gain.assumption,
        ),
    )  # fmt: skip
    remedies: list[Proposal] = []
    if not mono.holds:
        matched = matched_pd_gains(setup)
        matched_setup = with_gains(setup, matched)
        matched_constant, matched_p = design_constant_gain(matched_setup, diagonal=False)
        matched_mono = monotonic_convergence(matched_setup, LearningLaw(matched_constant))
        sag = gravity_sag(setup, matched, stride=max(1, setup.settings.samples // 400))
        remedies.append(Proposal(
            "matched_pd",
            {"Kp": format_matrix(matched.stiffness), "Kv": format_matrix(matched.damping),
             "L": format_matrix(matched_constant)},
            matched_mono.worst_factor, matched_mono.holds, matched_p,
            note="PD loop with the target's dynamics; gravity sag in trial 0 is K_p^-1 g(q_d) "
            f"(largest {np.abs(sag.sag).max():.3g})",
            rejected=sag.problems(setup.robot.joint_names),
        ))  # fmt: skip
        band = mono.bad_band_hz()
        if band is not None and band[0] > 1.0 / setup.settings.duration:
            cutoff = 0.5 * band[0]
            filtered = monotonic_convergence(setup, LearningLaw(constant, QFilter(cutoff, 8)))
            remedies.append(Proposal(
                "q_filter", {"cutoff_hz": cutoff, "order": 8},
                filtered.worst_factor, filtered.holds,
                note="content of w above the cutoff is no longer learned",
            ))  # fmt: skip
        for scale in (0.5, 0.2, 0.05):
            smaller = monotonic_convergence(setup, LearningLaw(scale * constant))
            remedies.append(Proposal(
                f"L_times_{scale:g}", {"L": format_matrix(scale * constant)},
                smaller.worst_factor, smaller.holds,
                slowest_learned_factor=smaller.slowest_learned_factor(),
            ))  # fmt: skip
    return GainDesign(proposals, tuple(remedies), mono.holds)

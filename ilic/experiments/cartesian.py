"""Cartesian impedance learning on common arms: a hand pressing on a table and sliding on it.

Two bundled experiment files (``ilic/experiments/files/``), built by
:func:`ilic.experiments.contact_task`: :func:`panda_table` (Panda, fingers
locked, 7 joints, X = translation of ``panda_hand``: a 3-D task on a redundant arm) and
:func:`ur5_table` (UR5, X = full pose of ``tool0``: 6-D, square J). In every trial the
hand starts 4 cm above a compliant table, goes down through its surface to a reference
1.5 cm below it, slides 15 cm along it, lifts off and comes to rest: free motion →
contact → sliding → free motion.

Design (the target impedance is ours, not the paper's):

- **Target** (eq. 9) with scalar ratios on every axis: M_m = diag(μ), μ = 2 kg on the
  translations (0.05 kg m² on the UR5's orientation axes), K_m = ω² M_m, C_m = 2ζω M_m,
  ω² = 1000 s⁻² (5 Hz), ζ = 0.9. The trial-0 gravity sag (m_0 = 0) is then
  |J M⁻¹ g|/ω² ≈ 1 cm, well above the table.
- **PD gains matched to the target** (eq. 7): K_p = ω² M(q̄), K_v = 2ζω M(q̄), q̄ the
  configuration at mid-slide. With M(q) ≈ M(q̄) the loop obeys
  ë + 2ζω ė + ω² e = M⁻¹(m + JᵀF − V) (e = q − q_d) on *every* joint direction, and eq. 13
  reads w ≈ −M_m J M⁻¹ m + (I − M_m Λ⁻¹) F + (terms that do not depend on m),
  Λ = (J M⁻¹ Jᵀ)⁻¹: in free motion the m → w map is static — it does not change sign
  over frequency as with a stiff PD loop and a soft target (docs/eq17_long_trials.md) — so a
  model-based gain inverts it.
- **Learning gain** (eq. 16, n × m): L(q) = γ M(q) J⁺(q) M_m⁻¹, J⁺ the Moore–Penrose
  pseudo-inverse, γ = 0.5. Then M_m J M⁻¹ L = γ I_m: eq. 17's task-space contraction
  (``ilic.analysis.eq17.eq17_profile(...).task_norm``) is |1 − γ| = ½ at every sample. The
  learned acceleration M⁻¹ m = γ J⁺ M_m⁻¹ w lies in range(Jᵀ), Euclidean-orthogonal to
  null(J), and the loop above is isotropic in joint space, so on the redundant Panda
  learning never drives the null space; the joint PD on q_d (the posture term, at the PD's
  stiffness) keeps the null-space motion bounded (:func:`null_space_deviation`).
- **Contact**: a unilateral plane z = table height, k_E = 10⁴ N/m, no damping (a damped
  surface makes F jump at impact). F_e settles at K_m k_E/(K_m + k_E) · 1.5 cm ≈ 25 N
  (peak 27 N). In contact the m → w map gains (I − M_m Λ⁻¹) k_E P(s), a resonance at
  √(ω² + k_E/Λ) that keeps the real part of the loop gain positive for these numbers.
- **Reference**: task-space quintic blends (eq. 61's s(τ)) turned into q_d(t) by
  Gauss–Newton inverse kinematics on a 250 Hz grid (null-space pull to the start posture
  on the Panda), interpolated by a quintic spline; X_d = h(q_d) exactly (Setup's default).
- **Sampling**: f_s = 500 Hz, 2 RK4 substeps; K_v dt M⁻¹ = 2ζω dt ≈ 0.11 on every joint.
  The sampled loop makes w vanish at the samples only: X_k settles O(dt) away from the
  continuous-time X_e (about 6·10⁻⁵ m at 500 Hz, half that at 1 kHz).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ilic import _validation as check
from ilic.experiments.contact import (
    DAMPING_RATIO,
    NATURAL_FREQUENCY,
    TableTask,
    joint_reference,
    target_impedance,
)
from ilic.experiments.experiment import Experiment
from ilic.experiments.experiment_file import bundled_experiment, load_experiment
from ilic.experiments.summary import experiment_summary, null_space_deviation
from ilic.io.history import History
from ilic.sim.ideal_response import IdealResponse
from ilic.sim.setup import Setup

__all__ = [
    "CONTACT_AXIS",
    "TABLE_STIFFNESS",
    "TableTask",
    "joint_reference",
    "null_space_deviation",
    "panda_table",
    "pd_mismatch",
    "summarise",
    "target_impedance",
    "ur5_table",
]

CONTACT_AXIS = 2  # z, the table normal
TABLE_STIFFNESS = 1.0e4  # k_E [N/m] of the bundled files' tables (tests/test_experiment_files.py)


def pd_mismatch(setup: Setup, stride: int = 10) -> tuple[float, float]:
    """Range of the generalised eigenvalues of (M(q̄), M(q_d(t))) over the reference: how
    far the constant matched PD gains K_p = ω² M(q̄) are from the arm's inertia along the
    trial, mode by mode (1 = exactly matched)."""
    from scipy import linalg

    mass_bar = setup.gains.stiffness / NATURAL_FREQUENCY**2  # K_p = ω² M(q̄)
    values = np.concatenate([
        linalg.eigh(mass_bar, setup.robot.mass_matrix(q), eigvals_only=True)
        for q in setup.joint_samples.position[::stride]
    ])  # fmt: skip
    return float(values.min()), float(values.max())


def summarise(experiment: Experiment, history: History, ideal: IdealResponse) -> dict[str, Any]:
    """:func:`ilic.experiments.summary.experiment_summary` (per trial sup|w|, sup|X_d − X_k|,
    sup|X_e − X_k|, the force on the normal, the null-space deviation, eq. 17) with the
    matched PD gains' mismatch along the trial and the sampled damping."""
    setup = experiment.setup
    return {
        **experiment_summary(experiment, history, ideal),
        "pd_mismatch": list(pd_mismatch(setup)),
        "sampled_damping": 2 * DAMPING_RATIO * NATURAL_FREQUENCY / setup.settings.sampling_rate,
    }


def _table(
    name: str, sampling_rate: float, time_scale: float, substeps: int, learning_rate: float
) -> Experiment:
    return load_experiment(
        bundled_experiment(name),
        trial__sampling_rate=check.positive(sampling_rate, "sampling_rate", "Hz"),
        trial__substeps=check.integer(substeps, "substeps", 1),
        reference__time_scale=check.positive(time_scale, "time_scale"),
        law__gamma=check.positive(learning_rate, "learning_rate"),
    )


def panda_table(
    *,
    sampling_rate: float = 500.0,
    time_scale: float = 1.0,
    substeps: int = 2,
    learning_rate: float = 0.5,
) -> Experiment:
    """The bundled ``panda_table.toml``: Panda (fingers locked, 7 joints), X = translation
    of ``panda_hand`` (3-D: redundant), pressing on a table and sliding along y;
    ``time_scale`` stretches the 3 s timeline, ``learning_rate`` is γ."""
    return _table("panda_table", sampling_rate, time_scale, substeps, learning_rate)


def ur5_table(
    *,
    sampling_rate: float = 500.0,
    time_scale: float = 1.0,
    substeps: int = 2,
    learning_rate: float = 0.5,
) -> Experiment:
    """The bundled ``ur5_table.toml``: UR5, X = full pose of ``tool0`` (6-D, square J; φ
    relative to the tool pointing down), pressing on a table and sliding along y."""
    return _table("ur5_table", sampling_rate, time_scale, substeps, learning_rate)


#: The experiments of this module by robot name.
CARTESIAN_EXPERIMENTS: dict[str, Callable[..., Experiment]] = {
    "panda": panda_table,
    "ur5": ur5_table,
}

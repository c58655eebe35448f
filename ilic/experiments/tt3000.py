"""Section 5 of the paper on the bundled TT3000 model: target impedance of eq. 60,
reference of eq. 61 at f_s = 244 Hz over T = 3600/f_s, a compliant plane along joint 1.

The paper's gains of eq. 63 (K_p = diag(10, 10, 250), K_v = diag(12, 12, 100),
L = diag(2, 2, 60)) are in the controller's units, not SI: on the SI model they
violate eq. 17 by about four orders of magnitude (:func:`paper_gains_setup`). The gains
used here are designed for the SI model:

- joints 2 and 3 (no gravity): PD gains matched to the target, K_p = M̄ M_m⁻¹K_m,
  K_v = M̄ M_m⁻¹C_m with M̄ the joint 2–3 block of M at mid-trajectory, so the PD
  loop itself has the target's dynamics and the m → w map is nearly the constant
  −M_m M⁻¹; L = ½ M̄ M_m⁻¹ then gives eq. 17's p ≈ ½ and a near-geometric decay.
- joint 1 (carries gravity, m11 g ≈ 294 N): a matched PD gain would be
  K_m m11/M_m = 480 N/m and sag 0.6 m in trial 0, so K_p is stiff (sag 1.8 cm, above
  the plane) with K_v = K_p C_m/K_m. Then H(s), the m → w map, spans K_m/K_p ≈ 0.05
  at DC to M_m/M ≈ 1.7 at high frequency and changes sign between √(K_m/M_m) and
  √(K_p/M) (design note 2), so no constant L converges fast and monotonically: the
  update is Q-filtered (order-8 zero-phase Butterworth at 0.75 Hz) with L = 4. Eq. 17
  alone then reads |1 − L M_m/M| = 5.7 on joint 1 — it does not cover the Q-filter;
  the choice K_v = K_p C_m/K_m makes H flat at DC, so the first sample (the gravity
  step, w(0) = −M_m/M (m(0) − m11 g)) learns at the interior's rate. What is left
  unlearned is the part of the contact-onset kink above the Q passband: X_e − X_k
  stalls near 0.5 mm on joint 1.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ilic.environment import CompliantSurface
from ilic.ideal_response import IdealResponse, ideal_response
from ilic.impedance import TargetImpedance
from ilic.learning import LearningLaw, QFilter
from ilic.reference import paper_reference
from ilic.robot import RobotModel, load_robot
from ilic.setup import FeedbackGains, Setup, TrialSettings
from ilic.task_space import JointSpace

SAMPLING_RATE = 244.0  # f_s [Hz] (Section 5.2)
SAMPLES = 3600  # T = 3600 / f_s
#: eq. 60, M_m [N s²/m, N m s²/rad], C_m [N s/m, N m s/rad], K_m [N/m, N m/rad]
PAPER_IMPEDANCE = TargetImpedance(
    [50.0, 40.0, 40.0], [200.0, 200.0, 200.0], [800.0, 1000.0, 1000.0]
)
#: eq. 63, in the paper's controller units
PAPER_KP = np.diag([10.0, 10.0, 250.0])
PAPER_KV = np.diag([12.0, 12.0, 100.0])
PAPER_L = np.diag([2.0, 2.0, 60.0])

#: Contact plane along joint 1 (assumed): z1 = PLANE_Z1, stiffness, damping.
PLANE_Z1 = -0.02  # [m]
PLANE_STIFFNESS = 3000.0  # [N/m]
PLANE_DAMPING = 0.0  # [N s/m]

JOINT1_KP = 16000.0  # [N/m] (trial-0 gravity sag 294 N / K_p = 1.8 cm, above the plane)
JOINT1_KV = 4000.0  # [N s/m] = K_p C_m / K_m: H(s) = m → w map flat at DC
JOINT1_L = 4.0  # [-]: N of feedforward per N of impedance error
JOINT1_Q_CUTOFF = 0.75  # [Hz]
JOINT1_Q_ORDER = 8  # Butterworth order (run forwards and backwards)
MIDPOINT = np.array([-0.0225, 2.317, 1.635])  # mid-trajectory configuration for M̄


@dataclass(frozen=True)
class Experiment:
    """A ready setup and learning law, with the ideal response it should converge to."""

    name: str
    setup: Setup
    law: LearningLaw
    notes: str

    def ideal(self) -> IdealResponse:
        """X_e, F_e of eqs. 21–22 for this setup."""
        return ideal_response(self.setup)


def designed_gains(robot: RobotModel) -> tuple[FeedbackGains, LearningLaw]:
    """The PD and learning gains of the reproduction (see the module docstring)."""
    mass = robot.mass_matrix(MIDPOINT)
    ratio_k = PAPER_IMPEDANCE.stiffness[1, 1] / PAPER_IMPEDANCE.inertia[1, 1]
    ratio_c = PAPER_IMPEDANCE.damping[1, 1] / PAPER_IMPEDANCE.inertia[1, 1]
    kp = np.zeros((3, 3))
    kv = np.zeros((3, 3))
    gain = np.zeros((3, 3))
    kp[0, 0], kv[0, 0], gain[0, 0] = JOINT1_KP, JOINT1_KV, JOINT1_L
    kp[1:, 1:] = ratio_k * mass[1:, 1:]
    kv[1:, 1:] = ratio_c * mass[1:, 1:]
    gain[1:, 1:] = 0.5 * mass[1:, 1:] / PAPER_IMPEDANCE.inertia[1, 1]
    law = LearningLaw(gain, QFilter((JOINT1_Q_CUTOFF, None, None), order=JOINT1_Q_ORDER))
    return FeedbackGains(kp, kv), law


def tt3000_paper(*, substeps: int = 2, plane_z1: float = PLANE_Z1) -> Experiment:
    """The Section 5 experiment on the TT3000 model, ready for :func:`ilic.learn`."""
    robot = load_robot("tt3000")
    gains, law = designed_gains(robot)
    plane = CompliantSurface([1.0, 0.0, 0.0], plane_z1, PLANE_STIFFNESS, PLANE_DAMPING)
    setup = Setup(
        robot=robot,
        task=JointSpace(robot),
        impedance=PAPER_IMPEDANCE,
        gains=gains,
        joint_reference=paper_reference(SAMPLING_RATE),
        settings=TrialSettings(SAMPLING_RATE, SAMPLES, substeps=substeps),
        environment=plane,
    )
    notes = (
        "TT3000 model (robots/tt3000/ASSUMPTIONS.md), X = q (eq. 59), target impedance eq. 60, "
        f"reference eq. 61 at f_s = {SAMPLING_RATE:g} Hz, T = {SAMPLES}/f_s; compliant plane "
        f"z1 = {plane_z1:g} m, k = {PLANE_STIFFNESS:g} N/m; gains designed for the SI model "
        "(the paper's eq. 63 gains are in controller units)."
    )
    return Experiment("tt3000", setup, law, notes)


def paper_gains_setup(experiment: Experiment) -> tuple[Setup, LearningLaw]:
    """The same experiment with the paper's own gains of eq. 63 (controller units)."""
    setup = replace(experiment.setup, gains=FeedbackGains(PAPER_KP, PAPER_KV))
    return setup, LearningLaw(PAPER_L)

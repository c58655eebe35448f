"""Section 5 of the paper on the bundled TT3000 model: target impedance of eq. 60,
reference of eq. 61 at f_s = 244 Hz over T = 3600/f_s, a compliant plane along joint 1.

The paper's gains of eq. 63 (K_p = diag(10, 10, 250), K_v = diag(12, 12, 100),
L = diag(2, 2, 60)) are in the controller's units, not SI: on the SI model they
violate eq. 17 by about four orders of magnitude (:func:`paper_gains_setup`). Two
designs for the SI model are provided.

``law="plant_inversion"`` (the default):

- PD gains chosen for the arm, not for the target: joint 1 (it carries gravity,
  m11 g ≈ 294 N) stiff enough that the trial-0 sag 294 N / K_p = 1.8 cm stays above
  the plane, critically damped; joints 2 and 3 critically damped at 5 Hz on the
  mid-trajectory inertia. The PD loop alone tracks X_d closely, so learning has the
  whole of the target's lag X_d − X_e to learn (Remark 4).
- the learning law is eq. 16 with L the operator that inverts the nominal loop
  (:class:`ilic.laws.plant_inversion.PlantInversionLaw`, γ = ½, M̂ the URDF model's M(q), the
  plane's stiffness identified from each trial's force): w contracts by about ½ per
  trial at every frequency, the contact-onset kink included.

``law="eq16"``, eq. 16 with a constant L:

- joints 2 and 3: PD gains matched to the target, K_p = M̄ M_m⁻¹K_m,
  K_v = M̄ M_m⁻¹C_m, so the PD loop has the target's dynamics and the m → w map is
  nearly the constant −M_m M⁻¹; L = ½ M̄ M_m⁻¹ gives eq. 17's p ≈ ½.
- joint 1: a matched gain (K_m m11/M_m = 480 N/m) would sag 0.6 m, so K_p is stiff
  with K_v = K_p C_m/K_m. H(s), the m → w map, then spans −K_m/K_p ≈ −0.05 at DC to
  −M_m/M ≈ −1.7 at high frequency with a phase excursion near 90° between √(K_m/M_m) and
  √(K_p/M) (docs/eq17_long_trials.md), so no constant L converges monotonically unfiltered: the
  update is Q-filtered (order-8 zero-phase Butterworth at 0.75 Hz) with L = 4, and
  the contact-onset kink above the Q passband is never learned (X_e − X_k stalls
  near 0.5 mm on joint 1, the force within 1.5 N of F_e).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ilic import _validation as check
from ilic.environments.compliant_surface import CompliantSurface
from ilic.errors import InputError
from ilic.experiments.experiment import Experiment
from ilic.impedance import TargetImpedance
from ilic.laws.eq16 import LearningLaw
from ilic.laws.plant_inversion import PlantInversionLaw
from ilic.laws.q_filter import QFilter
from ilic.reference import paper_reference
from ilic.robot import RobotModel, load_robot
from ilic.sim.setup import FeedbackGains, Setup, TrialSettings
from ilic.tasks.joint_space import JointSpace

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
MIDPOINT = np.array([-0.0225, 2.317, 1.635])  # mid-trajectory configuration for M̄

#: law="plant_inversion": joint 1 critically damped on m11 = 30 kg; joints 2–3 at 5 Hz
PD_FREQUENCY_HZ = 5.0  # natural frequency of the joint 2–3 PD loops
INVERSION_RATE = 0.5  # γ: the linearised w contracts by 1 − γ per trial

#: law="eq16": joint 1 K_v = K_p C_m / K_m (H(s) flat at DC), L = 4, Q-filtered
JOINT1_KV = 4000.0  # [N s/m]
JOINT1_L = 4.0  # [-]: N of feedforward per N of impedance error
JOINT1_Q_CUTOFF = 0.75  # [Hz]
JOINT1_Q_ORDER = 8  # Butterworth order (run forwards and backwards)

LAWS = ("plant_inversion", "eq16")


def inversion_gains(robot: RobotModel) -> FeedbackGains:
    """PD gains of ``law="plant_inversion"``: chosen for the arm, not matched to the target."""
    mass = robot.mass_matrix(MIDPOINT)
    omega = 2 * np.pi * PD_FREQUENCY_HZ
    kp = np.diag([JOINT1_KP, omega**2 * mass[1, 1], omega**2 * mass[2, 2]])
    kv = np.diag([
        2 * np.sqrt(JOINT1_KP * mass[0, 0]), 2 * omega * mass[1, 1], 2 * omega * mass[2, 2]
    ])  # fmt: skip
    return FeedbackGains(kp, kv)


def eq16_design(robot: RobotModel) -> tuple[FeedbackGains, LearningLaw]:
    """PD gains and constant-L law of ``law="eq16"`` (see the module docstring)."""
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


def tt3000_paper(
    *, law: str = "plant_inversion", substeps: int = 2, plane_z1: float = PLANE_Z1
) -> Experiment:
    """The Section 5 experiment on the TT3000 model, ready for :func:`ilic.learn`;
    ``law`` is ``"plant_inversion"`` (default) or ``"eq16"`` (module docstring)."""
    if law not in LAWS:
        raise InputError(f"law must be one of {', '.join(LAWS)}, got {law!r}")
    plane_z1 = check.scalar(plane_z1, "plane_z1", "m")
    substeps = check.integer(substeps, "substeps", 1)
    robot = load_robot("tt3000")
    plane = CompliantSurface([1.0, 0.0, 0.0], plane_z1, PLANE_STIFFNESS, PLANE_DAMPING)
    if law == "eq16":
        gains, eq16_law = eq16_design(robot)
    else:
        gains = inversion_gains(robot)
    setup = Setup(
        robot=robot,
        task=JointSpace(robot),
        impedance=PAPER_IMPEDANCE,
        gains=gains,
        joint_reference=paper_reference(SAMPLING_RATE),
        settings=TrialSettings(SAMPLING_RATE, SAMPLES, substeps=substeps),
        environment=plane,
    )
    learning = eq16_law if law == "eq16" else PlantInversionLaw.for_setup(setup, INVERSION_RATE)
    description = (
        "eq. 16 with a constant L, Q-filtered on joint 1"
        if law == "eq16"
        else f"eq. 16 with L inverting the nominal loop (plant inversion, γ = {INVERSION_RATE:g})"
    )
    notes = (
        "TT3000 model (robots/tt3000/ASSUMPTIONS.md), X = q (eq. 59), target impedance eq. 60, "
        f"reference eq. 61 at f_s = {SAMPLING_RATE:g} Hz, T = {SAMPLES}/f_s; compliant plane "
        f"z1 = {plane_z1:g} m, k = {PLANE_STIFFNESS:g} N/m; gains designed for the SI model "
        f"(the paper's eq. 63 gains are in controller units); learning: {description}."
    )
    return Experiment("tt3000", setup, learning, notes)


def paper_gains_setup(experiment: Experiment) -> tuple[Setup, LearningLaw]:
    """The same experiment with the paper's own gains of eq. 63 (controller units)."""
    setup = replace(experiment.setup, gains=FeedbackGains(PAPER_KP, PAPER_KV))
    return setup, LearningLaw(PAPER_L)

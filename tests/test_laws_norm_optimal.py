"""Norm-optimal ILC on the impedance error (ilic.laws.norm_optimal, ilic.laws.lifted_loop):
the Riccati recursion against the dense normal equations, the compiled linearisation against
numpy, the linearisation against the simulator (finite differences of a trial), monotonic
decrease with an exact model, and bad weights."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import ilic
from ilic.errors import InputError
from ilic.experiments import panda_table, tt3000_paper
from ilic.experiments.scenarios import with_scenario
from ilic.io.logs import TrialLog
from ilic.laws import lifted_loop
from ilic.laws.lifted_loop import LiftedLoop, linearize_along, norm_optimal_update
from ilic.laws.norm_optimal import NormOptimalLaw
from ilic.learner import Learner
from ilic.sim import compiled


@pytest.fixture(scope="module")
def tt3000():
    return tt3000_paper()


@pytest.fixture(scope="module")
def realistic_trial(tt3000):
    """The realistic TT3000's trial 0 as the learner measures it, and the law."""
    experiment = with_scenario(tt3000, "realistic")
    law = NormOptimalLaw.for_setup(experiment.setup, delay_samples=1)
    learner = Learner.for_setup(experiment.setup, law, experiment.measurement)
    record = ilic.run_trial(experiment.setup)
    return experiment, law, learner.measure(TrialLog.from_record(record))


def short_loop(loop: LiftedLoop, count: int) -> LiftedLoop:
    return LiftedLoop(*(getattr(loop, name)[:count] for name in
                        ("transition", "input", "output", "feedthrough")))  # fmt: skip


def test_riccati_equals_the_dense_normal_equations(realistic_trial):
    """On the first 60 samples (3 joints: a 180 x 180 system) the recursion's Δm solves
    (GᵀQG + R + S) Δm = −GᵀQ ŵ − S m, G the lifted map built column by column."""
    _, law, trial = realistic_trial
    count = 60
    loop = short_loop(law.linearize(trial), count)
    w, m = trial.w[:count], trial.m[:count] + np.linspace(0, 1, count)[:, None]  # m ≠ 0
    q_w, r_w, s_w = law.error_weight, law.change_weight, 0.3 * law.change_weight
    lifted = loop.matrix()
    big_q = np.kron(np.eye(count), q_w)
    big_r, big_s = np.kron(np.eye(count), r_w), np.kron(np.eye(count), s_w)
    hessian = lifted.T @ big_q @ lifted + big_r + big_s
    dense = np.linalg.solve(hessian, -lifted.T @ big_q @ w.ravel() - big_s @ m.ravel())
    for implementation in ("fast", "numpy"):
        change = norm_optimal_update(loop, w, m, q_w, r_w, s_w, implementation=implementation)
        scale = np.abs(dense).max()
        assert np.abs(change.ravel() - dense).max() < 1e-8 * scale, implementation


def test_lifted_map_is_lower_triangular_with_the_feedthrough_on_its_diagonal(realistic_trial):
    """G is causal: δw_i depends on δm_j, j <= i only, and its diagonal blocks are D_i."""
    _, law, trial = realistic_trial
    loop = short_loop(law.linearize(trial), 12)
    lifted = loop.matrix()
    m, n = loop.feedthrough.shape[1:]
    for i in range(12):
        assert np.allclose(lifted[i * m : (i + 1) * m, i * n : (i + 1) * n], loop.feedthrough[i])
        assert not np.any(lifted[i * m : (i + 1) * m, (i + 1) * n :])


@pytest.mark.skipif(compiled.UNAVAILABLE is not None, reason="compiled module not built")
@pytest.mark.parametrize("robot", ["tt3000", "panda"])
def test_compiled_linearization_and_riccati_equal_numpy(tt3000, robot):
    """The C++ linearisation (joint space; a frame position's Jacobian computed in C++) and
    the C++ Riccati recursion give numpy's results, on the realistic plants' trial 0."""
    assert compiled.lifted_available(), "rebuild: pip install -e ."
    experiment = with_scenario(tt3000 if robot == "tt3000" else panda_table(), "realistic")
    setup = experiment.setup
    law = NormOptimalLaw.for_setup(setup)
    learner = Learner.for_setup(setup, law, experiment.measurement)
    trial = learner.measure(TrialLog.from_record(ilic.run_trial(setup)))
    q, v, a = law.joint_motion(trial)
    stiffness = law.stiffness_for(trial)
    args = (setup.task, setup.impedance, setup.gains, q, v, a, trial.contact, stiffness,
            trial.dt, setup.settings.substeps)  # fmt: skip
    fast = linearize_along(*args)
    slow = linearize_along(*args, implementation="numpy")
    for name in ("transition", "input", "output", "feedthrough"):
        ours, theirs = getattr(fast, name), getattr(slow, name)
        assert np.abs(ours - theirs).max() <= 1e-11 * np.abs(theirs).max(), name
    weights = (law.error_weight, law.change_weight, 0.1 * law.change_weight)
    change = norm_optimal_update(fast, trial.w, trial.m + 1.0, *weights)
    reference = norm_optimal_update(fast, trial.w, trial.m + 1.0, *weights, implementation="numpy")
    assert np.abs(change - reference).max() <= 1e-8 * np.abs(reference).max()


def test_linearization_predicts_the_simulated_change_of_w(tt3000):
    """Free motion (the plane out of reach), ideal plant: a small smooth change δm of the
    feedforward changes the simulator's w (Ẍ at t_i⁺, as the model's output) by G δm to
    within 0.1 % (finite differences of two trials around m = 0; measured 3·10⁻⁶ on joints 2
    and 3, 10⁻¹¹ on joint 1)."""
    setup = replace(tt3000.setup, environment=None)
    base = ilic.run_trial(setup)
    time = setup.settings.time
    bump = np.exp(-(((time - 5.0) / 1.0) ** 2))
    change = np.column_stack([2.0 * bump, 0.05 * bump, 0.02 * bump])
    plus = ilic.run_trial(setup, change)
    minus = ilic.run_trial(setup, -change)
    simulated = (plus.w - minus.w) / 2
    loop = linearize_along(setup.task, setup.impedance, setup.gains, base.q, base.v, base.a,
                           np.zeros(len(time), bool), np.zeros((3, 3)), setup.settings.dt,
                           setup.settings.substeps)  # fmt: skip
    predicted = loop.response(change)
    for j in range(3):
        scale = np.abs(simulated[:, j]).max()
        assert np.abs(predicted[:, j] - simulated[:, j]).max() < 1e-3 * scale, j


def test_exact_model_decreases_rms_w_on_every_trial(tt3000):
    """Ideal plant (the model itself, exact sensing): RMS ŵ falls on every trial and axis;
    in 8 trials by more than 10⁵ on joints 2 and 3 (measured 10⁶, 5·10⁵) and by more than 30
    on joint 1 (measured 62: its contact onset moves trial by trial, and the linearisation
    keeps the last trial's contact samples)."""
    setup = tt3000.setup
    history = ilic.learn(setup, NormOptimalLaw.for_setup(setup), 8, progress=False)
    rms = history.error_norms("w_measured", "rms")
    assert np.all(rms[1:] < rms[:-1]), rms
    reduction = rms[0] / rms[-1]
    assert reduction[0] > 30 and np.all(reduction[1:] > 1e5), reduction


def test_default_change_weight_is_relative_to_the_instantaneous_gain(tt3000):
    """X = q (no null space): R = ρ Ĝᵀ Ĝ, Ĝ = M_m M(q_d(0))⁻¹, with Q = I."""
    setup = tt3000.setup
    law = NormOptimalLaw.for_setup(setup, 1e-3)
    gain = setup.impedance.inertia @ np.linalg.inv(
        setup.robot.mass_matrix(setup.joint_samples.position[0])
    )
    assert np.allclose(law.change_weight, 1e-3 * gain.T @ gain, rtol=1e-12)
    assert np.array_equal(law.error_weight, np.eye(3))
    assert not np.any(law.size_weight)


def test_default_change_weight_weighs_the_null_space_on_a_redundant_arm():
    """Panda hand position (7 joints, 3 axes): R = ρ ĜᵀĜ + ν s² M̂⁻¹ N M̂⁻¹; a change of m
    that only accelerates the null space costs ν s² |N M̂⁻¹ Δm|², one the task sees ρ |Ĝ Δm|²."""
    setup = panda_table().setup
    q0 = setup.joint_samples.position[0]
    jacobian = setup.task.jacobian(q0)
    inverse_mass = np.linalg.inv(setup.robot.mass_matrix(q0))
    projector = np.eye(7) - np.linalg.pinv(jacobian) @ jacobian
    null_change = setup.robot.mass_matrix(q0) @ projector @ np.arange(1.0, 8.0)
    law = NormOptimalLaw.for_setup(setup, 1e-4, null_space_weight=2.0)
    gain = setup.impedance.inertia @ jacobian @ inverse_mass
    scale = np.linalg.norm(gain) / np.linalg.norm(jacobian @ inverse_mass)
    expected = 2.0 * scale**2 * np.sum((projector @ inverse_mass @ null_change) ** 2)
    assert np.isclose(null_change @ law.change_weight @ null_change, expected, rtol=1e-9)
    assert np.abs(gain @ null_change).max() < 1e-9 * np.abs(null_change).max()
    with pytest.raises(InputError) as error:
        NormOptimalLaw.for_setup(setup, 1e-4, null_space_weight=0.0)
    assert str(error.value).startswith("the default change_weight (R) is singular at q_d(0)")


def test_size_weight_pulls_the_feedforward_towards_zero(realistic_trial):
    """With S the update shrinks m: ‖m + Δm‖ falls as S grows (Q, R fixed)."""
    _, law, trial = realistic_trial
    m = trial.m + 5.0
    sizes = []
    for s in (0.0, 1.0, 100.0):
        following = replace(law, size_weight=s * law.change_weight).update(replace(trial, m=m))
        sizes.append(np.linalg.norm(following))
    assert sizes[0] > sizes[1] > sizes[2]


def test_lead_applies_the_change_earlier(realistic_trial):
    """With delay_samples d the change is the undelayed one shifted d samples earlier; the
    last d samples hold its last value (no step of m at the trial's end)."""
    _, law, trial = realistic_trial
    led = replace(law, delay_samples=3).update(trial) - trial.m
    plain = replace(law, delay_samples=0).update(trial) - trial.m
    assert np.allclose(led[:-3], plain[3:])
    assert np.allclose(led[-3:], plain[-1])


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("error_weight", np.diag([1.0, -1.0, 1.0]),
         "error_weight (Q) must be positive semi-definite, its smallest eigenvalue is -1"),
        ("error_weight", np.zeros((3, 3)),
         "error_weight (Q) must not be zero: the cost would ignore w"),
        ("error_weight", [[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
         "error_weight (Q) must be symmetric, got [[1.0, 2.0, 0.0], [0.0, 1.0, 0.0], "
         "[0.0, 0.0, 1.0]]"),
        ("change_weight", np.diag([1.0, 0.0, 1.0]),
         "change_weight (R) must be positive definite, its smallest eigenvalue is 0"),
        ("size_weight", -1.0,
         "size_weight (S) must be positive semi-definite, its smallest eigenvalue is -1"),
        ("contact_stiffness", np.diag([-5.0, 0.0, 0.0]),
         "contact_stiffness (K̂_E) must be positive semi-definite, its smallest eigenvalue is -5"),
        ("contact_stiffness", "guess",
         "contact_stiffness must be a matrix, 'estimate' or None, got 'guess'"),
        ("substeps", 0, "substeps must be an integer >= 1, got 0"),
        ("implementation", "gpu", "implementation must be 'fast' or 'numpy', got 'gpu'"),
    ],
)  # fmt: skip
def test_bad_weights_are_refused(tt3000, field, value, message):
    law = NormOptimalLaw.for_setup(tt3000.setup)
    with pytest.raises(InputError) as error:
        replace(law, **{field: value})
    assert str(error.value) == message


def test_regularization_must_be_positive(tt3000):
    with pytest.raises(InputError) as error:
        NormOptimalLaw.for_setup(tt3000.setup, 0.0)
    assert str(error.value) == "regularization (ρ) must be > 0, got 0.0"


def test_a_law_for_other_gains_is_reported(tt3000):
    law = NormOptimalLaw.for_setup(tt3000.setup)
    other = replace(tt3000.setup, gains=ilic.FeedbackGains(np.eye(3) * 1e4, np.eye(3) * 100))
    assert law.mismatch(tt3000.setup) is None
    assert law.mismatch(other) == (
        "the norm-optimal law was built for other K_p, K_v than the setup's (build it with "
        "NormOptimalLaw.for_setup(setup))"
    )


def test_jacobians_along_a_joint_subset_select_the_joints(tt3000):
    task = ilic.JointSpace(tt3000.setup.robot, ["joint1", "joint3"])
    jacobians, inverses = lifted_loop.jacobians_along(task, np.zeros((4, 3)))
    assert np.array_equal(jacobians[0], [[1, 0, 0], [0, 0, 1]])
    assert np.array_equal(inverses[0], jacobians[0].T)


def sliding_contact(friction: float = 0.2, stiffness: float = 1e4, samples: int = 200):
    """A hand sliding along x on the plane z = 0 (normal +z), pressed in by 1–3 mm, with
    Coulomb friction μ F_n against the sliding: (X, Ẋ, F, contact)."""
    t = np.linspace(0.0, 1.0, samples)
    depth = 1e-3 * (2.0 + np.sin(2 * np.pi * t))
    x = np.column_stack([0.1 * t, 0.02 * np.sin(np.pi * t), -depth])
    xd = np.gradient(x, t, axis=0)
    normal_force = stiffness * depth
    tangential = xd[:, :2] / np.linalg.norm(xd[:, :2], axis=1, keepdims=True)
    force = np.column_stack([-friction * normal_force[:, None] * tangential, normal_force])
    return x, xd, force, np.ones(samples, bool)


def test_the_friction_a_sliding_contact_drags_along_is_identified(panda):
    """On the surface the learner identified (ilic.laws.surface_identification), μ of the
    Coulomb friction to 15 % and the sliding directions of unit length."""
    from ilic.laws.norm_optimal import estimate_contact_friction
    from ilic.laws.surface_identification import SurfaceIdentification
    from ilic.tasks import FramePosition

    x, xd, force, contact = sliding_contact()
    task = FramePosition(panda, "panda_hand")
    surface = SurfaceIdentification().identify(task, x, xd, force, contact)
    assert abs(surface.stiffness / 1e4 - 1) < 1e-2
    friction, directions, normal = estimate_contact_friction(xd, force, contact, surface.matrix())
    assert abs(friction / 0.2 - 1) < 0.15
    assert np.degrees(np.arccos(normal[2])) < 1.5
    assert np.allclose(np.linalg.norm(directions[np.any(directions != 0, axis=1)], axis=1), 1.0)


def test_no_friction_is_found_without_sliding_or_tangential_force():
    from ilic.laws.norm_optimal import estimate_contact_friction

    x, xd, force, contact = sliding_contact(friction=0.0)
    stiffness = 1e4 * np.diag([0.0, 0.0, 1.0])
    friction, directions, _ = estimate_contact_friction(xd, force, contact, stiffness)
    assert friction == 0.0 and not np.any(directions)
    still = np.zeros_like(xd)
    assert estimate_contact_friction(still, force, contact, stiffness)[0] == 0.0

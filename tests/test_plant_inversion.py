"""The plant-inversion learning law (a frequency-shaped eq. 16)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ilic.analysis.eq17 import eq17_gain, eq17_profile
from ilic.environments.free_space import FreeSpace
from ilic.errors import InputError
from ilic.experiments import tt3000_paper
from ilic.experiments.cartesian import panda_table
from ilic.impedance import TargetImpedance
from ilic.laws.plant_inversion import PlantInversionLaw, admittance_correction
from ilic.learning import learn


def test_admittance_correction_matches_an_ode_solver() -> None:
    """(e, ė, ë) of M_m ë + C_m ė + (K_m + K̂_E χ) e = w against DOP853 on the same
    piecewise-linear w, with a contact interval switching the stiffness."""
    impedance = TargetImpedance([50.0, 40.0], [200.0, 150.0], [800.0, 1000.0])
    dt, count = 1 / 244, 600
    time = np.arange(count) * dt
    rng = np.random.default_rng(0)
    w = np.column_stack([np.sin(3 * time) + 0.1 * rng.standard_normal(count), np.cos(5 * time)])
    contact = (time > 0.8) & (time < 1.6)
    stiffness = np.array([[3000.0, 100.0], [100.0, 500.0]])
    e, ed, edd = admittance_correction(impedance, w, contact, stiffness, dt)

    inverse_inertia = np.linalg.inv(impedance.inertia)

    def rhs(t, s):
        i = min(int(t / dt + 1e-9), count - 1)  # the contact flag of the sample interval
        k = impedance.stiffness + (stiffness if contact[i] else 0.0)
        force = np.array([np.interp(t, time, w[:, j]) for j in range(2)])
        acceleration = inverse_inertia @ (force - impedance.damping @ s[2:] - k @ s[:2])
        return np.concatenate([s[2:], acceleration])

    state = np.zeros(4)
    reference = np.zeros((count, 4))
    for i in range(count - 1):  # one solve per sample interval (w has kinks at samples)
        reference[i] = state
        state = solve_ivp(rhs, (time[i], time[i + 1]), state, method="DOP853",
                          rtol=1e-11, atol=1e-13).y[:, -1]  # fmt: skip
    reference[-1] = state
    np.testing.assert_allclose(e, reference[:, :2], atol=1e-11)
    np.testing.assert_allclose(ed, reference[:, 2:], atol=1e-10)
    k_all = impedance.stiffness + contact[:, None, None] * stiffness
    residual = edd @ impedance.inertia.T + ed @ impedance.damping.T
    residual += np.einsum("inm,im->in", k_all, e)
    np.testing.assert_allclose(residual, w, atol=1e-10)


@pytest.fixture(scope="module")
def free_tt3000():
    """The TT3000 reproduction's setup, shortened to 4 s, in free space."""
    setup = tt3000_paper().setup
    return replace(setup, environment=FreeSpace(3),
                   settings=replace(setup.settings, samples=976))  # fmt: skip


def test_linearised_contraction_is_one_minus_gamma(free_tt3000) -> None:
    """With M̂ = M the update makes ŵ_{k+1} ≈ (1 − γ) ŵ_k on every joint, for two γ: to 1 %
    on joints 2–3; on joint 1, whose release at t = 0 the off-line derivatives smooth, the
    measured factor is 0.45–0.46 for γ = ½ and 0.15–0.21 for γ = 0.8."""
    for rate in (0.5, 0.8):
        law = PlantInversionLaw.for_setup(free_tt3000, rate)
        history = learn(free_tt3000, law, 5, progress=False)
        seen = history.error_norms("w_measured")
        ratios = seen[2:] / seen[1:-1]
        np.testing.assert_allclose(ratios[:, 1:], 1 - rate, atol=0.01)
        np.testing.assert_allclose(ratios[:, 0], 1 - rate, atol=0.06)


def test_robust_to_an_inertia_error(free_tt3000) -> None:
    """M̂ = 1.5 M or 0.7 M still converges monotonically (the PD terms dominate at the
    reference's frequencies, M̂ the direct feedthrough)."""
    for scale in (0.7, 1.5):
        law = PlantInversionLaw.for_setup(
            free_tt3000, inertia=lambda q, s=scale: s * free_tt3000.robot.mass_matrix(q)
        )
        sup_w = learn(free_tt3000, law, 8, progress=False).error_norms("w")
        assert np.all(sup_w[2:] / sup_w[1:-1] < 0.9)  # joint 1 at 0.7 M: 1 − 0.7γ = 0.65
        assert np.all(sup_w[0] / sup_w[-1] > 10)


def test_feedthrough_is_what_eq17_sees(free_tt3000) -> None:
    law = PlantInversionLaw.for_setup(free_tt3000, 0.3)
    profile = eq17_profile(free_tt3000, eq17_gain(law))
    np.testing.assert_allclose(profile.norm, 0.7, atol=1e-9)  # |1 − γ| with M̂ = M


def test_cartesian_redundant_arm_in_contact() -> None:
    """Panda, hand translation (3 of 7 joints' worth), table contact: the task-space update
    contracts with J⁺ and the identified table stiffness."""
    experiment = panda_table()
    setup = experiment.setup
    short = replace(setup, settings=replace(setup.settings, samples=1000))
    law = PlantInversionLaw.for_setup(short)
    history = learn(short, law, 5, progress=False)
    assert history[0].contact.any()
    seen = history.error_norms("w_measured")
    assert np.all(seen[-1] < 0.2 * seen[0])  # measured 0.14, 0.14, 0.12
    assert np.all(seen[1:] / seen[:-1] < 0.8)  # measured 0.63–0.68 at worst
    sup_w = history.error_norms("w")
    assert np.all(sup_w[-1] < 0.3 * sup_w[0])  # measured 0.24, 0.23, 0.18
    surface = history.metadata["learning"][-1]["surface"]
    assert surface["source"] == "identified"
    assert surface["stiffness"] == pytest.approx(setup.environment.stiffness, rel=1e-3)
    assert np.allclose(surface["normal"], [0.0, 0.0, 1.0], atol=1e-3)


def test_bad_input(free_tt3000) -> None:
    with pytest.raises(InputError, match=r"rate \(γ\) must be in \(0, 2\)"):
        PlantInversionLaw.for_setup(free_tt3000, 2.0)
    with pytest.raises(InputError, match=r"rate \(γ\) must be > 0"):
        PlantInversionLaw.for_setup(free_tt3000, 0.0)
    with pytest.raises(InputError, match="contact_stiffness must be a matrix, 'estimate' or None"):
        PlantInversionLaw.for_setup(free_tt3000, contact_stiffness="guess")
    with pytest.raises(InputError, match="contact_stiffness"):
        PlantInversionLaw.for_setup(free_tt3000, contact_stiffness=np.eye(2))
    with pytest.raises(InputError, match="inertia"):
        PlantInversionLaw.for_setup(free_tt3000, inertia=-np.eye(3))
    law = PlantInversionLaw.for_setup(free_tt3000, inertia=lambda q: np.eye(2))
    with pytest.raises(InputError, match=r"inertia \(M̂\) must be \(3, 3\)"):
        law.inertia_at(np.zeros(3))


def test_permuted_joint_space_uses_the_jacobian(free_tt3000) -> None:
    """X = q in another order (J a permutation): the update equals the identity case's,
    reordered to joints."""
    from ilic.tasks.joint_space import JointSpace

    law = PlantInversionLaw.for_setup(free_tt3000)
    rng = np.random.default_rng(2)
    count = free_tt3000.settings.samples
    q = free_tt3000.joint_samples.position
    w = rng.normal(0.0, 1.0, (count, 3))
    none = np.zeros(count, dtype=bool)
    zeros = np.zeros((count, 3))
    no_surface = np.zeros((3, 3))
    plain = law.step(q, none, no_surface, w, zeros, 244.0)
    order = [1, 0, 2]
    permuted = PlantInversionLaw(
        TargetImpedance(*(np.diag(np.diag(getattr(free_tt3000.impedance, f))[order])
                          for f in ("inertia", "damping", "stiffness"))),
        free_tt3000.gains, JointSpace(free_tt3000.robot, order), law.inertia,
    )  # fmt: skip
    again = permuted.step(q, none, no_surface, w[:, order], zeros, 244.0)
    np.testing.assert_allclose(again, plain, atol=1e-9)


def test_bad_contact_stiffness_and_estimate_input(free_tt3000) -> None:
    with pytest.raises(InputError, match="symmetric positive semi-definite"):
        PlantInversionLaw.for_setup(free_tt3000, contact_stiffness=-np.eye(3))


def test_a_law_built_for_other_gains_warns() -> None:
    """The law inverts the loop it was built for: learn() and learn_many() warn when the
    setup's PD gains or target differ, and say nothing when they match."""
    import warnings

    from ilic.learning import learn_many
    from ilic.sim.setup import FeedbackGains, TrialSettings

    experiment = tt3000_paper()
    setup = replace(experiment.setup, settings=TrialSettings(244.0, 100))
    law = experiment.law
    assert law.mismatch(setup) is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        learn(setup, law, 1, progress=False)
    stiffer = replace(setup, gains=FeedbackGains(setup.gains.stiffness * 2, setup.gains.damping))
    assert "other K_p than the setup's" in law.mismatch(stiffer)
    softer = replace(setup, impedance=TargetImpedance([50.0, 4.0, 4.0], [200.0] * 3, [800.0] * 3))
    assert "other M_m, K_m than" in law.mismatch(softer)  # C_m is the paper's 200 already
    with pytest.warns(UserWarning, match="built for other K_p"):
        learn(stiffer, law, 1, progress=False)
    with pytest.warns(UserWarning, match=r"setups\[1\]: the plant-inversion law was built"):
        learn_many([setup, stiffer], [law, law], 1)

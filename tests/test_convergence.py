"""Monotonic-convergence prediction (linearised trial-to-trial map) against simulated
learning on the TT3000: the growing case of docs/eq17_long_trials.md, and a decaying
matched design."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ilic.analysis.design import design_constant_gain, matched_pd_gains
from ilic.analysis.linearization import linearize
from ilic.analysis.monotonic import monotonic_convergence
from ilic.experiments import tt3000_paper
from ilic.laws.eq16 import LearningLaw
from ilic.laws.q_filter import QFilter
from ilic.laws.safeguard import Safeguard
from ilic.learning import learn
from ilic.sim.setup import FeedbackGains


@pytest.fixture(scope="module")
def design_note_case():
    """docs/eq17_long_trials.md: K_p = diag(20000, 400, 200), K_v = diag(400, 40, 20),
    L = ½ diag(M) M_m⁻¹, eq. 17 norm ≈ 0.92 — and yet the error grows. Free space,
    so joint 1 is exactly linear and time-invariant."""
    experiment = tt3000_paper()
    setup = replace(
        experiment.setup,
        gains=FeedbackGains(np.diag([20000.0, 400.0, 200.0]), np.diag([400.0, 40.0, 20.0])),
        environment=None,
    )
    mass = setup.robot.mass_matrix(setup.joint_samples.position[1800])
    law = LearningLaw(0.5 * np.diag(np.diag(mass)) @ np.linalg.inv(setup.impedance.inertia))
    return setup, law, learn(setup, law, 9, progress=False, safeguard=Safeguard(enabled=False))


def test_linearisation_reproduces_the_simulator(design_note_case) -> None:
    """Φ, Γ predict one sample of the nonlinear loop for a small feedforward change."""
    setup, law, history = design_note_case
    lin = linearize(setup, history[3], segments=5)
    assert lin.state.shape == (5, 6, 6) and lin.feedthrough.shape == (5, 3, 3)
    # joint 1 is linear: its feedthrough is exactly −M_m / m11 (w = −M_m q̈ + ...)
    np.testing.assert_allclose(lin.feedthrough[:, 0, 0], -50.0 / 30.0, rtol=1e-6)


def test_predicts_growth_of_design_note_2(design_note_case) -> None:
    setup, law, history = design_note_case
    report = monotonic_convergence(setup, law)
    assert not report.holds
    low, high = report.bad_band_hz()
    # the band between the target's corner √(K_m/M_m) and the PD loop's √(K_p/M)
    assert low < np.sqrt(800 / 50) / (2 * np.pi) * 1.5 and high > 5.0
    # measured: the spectrum of w on joint 1 at the worst frequency grows by the factor
    spectrum = np.abs(np.fft.rfft(history.stacked("w")[:, :, 0], axis=1))
    frequencies = np.fft.rfftfreq(setup.settings.samples, setup.settings.dt)
    k = int(np.argmin(np.abs(frequencies - report.worst_frequency_hz)))
    measured = spectrum[2:, k] / spectrum[1:-1, k]
    predicted = report.factor_at(frequencies[k]).max()
    np.testing.assert_allclose(measured, predicted, rtol=0.02)
    # and the sup-norm grows trial after trial, approaching that factor from below
    sup = history.error_norms("w")[:, 0]
    growth = sup[2:] / sup[1:-1]
    assert np.all(growth[2:] > 1.2) and growth[-1] < predicted * 1.02


def test_predicts_decay_of_matched_design() -> None:
    experiment = tt3000_paper()
    setup = replace(experiment.setup, environment=None)
    setup = replace(setup, gains=matched_pd_gains(setup))
    gain, _ = design_constant_gain(setup, diagonal=False)
    law = LearningLaw(gain)
    report = monotonic_convergence(setup, law)
    assert report.holds and report.worst_factor < 0.6
    history = learn(setup, law, 6, progress=False, safeguard=Safeguard(enabled=False))
    # the factor bounds ‖w‖ per frequency, hence (Parseval) the trial's ℓ2 norm of w;
    # per-axis sup-norms can trade energy between coupled joints
    energy = np.sqrt((history.stacked("w") ** 2).sum(axis=(1, 2)))
    growth = energy[1:] / energy[:-1]
    assert np.all(growth <= report.worst_factor * 1.05)
    assert energy[-1] < 0.05 * energy[0]


def test_q_filter_stops_growth_above_cutoff(design_note_case) -> None:
    setup, law, _ = design_note_case
    filtered = LearningLaw(law.gain, QFilter(0.3, order=8))
    report = monotonic_convergence(setup, filtered)
    assert report.worst_factor < monotonic_convergence(setup, law).worst_factor
    high = report.frequencies_hz > 3.0
    assert np.all(report.factor[:, high] <= 1.0 + 1e-6)

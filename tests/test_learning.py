"""Learning law (eq. 16), Q-filter, learn() saving as it goes, History round trip,
the ideal response (eqs. 21–22), and convergence X_k → X_e."""

from __future__ import annotations

import numpy as np
import pytest

import ilic
from ilic.environments.compliant_surface import CompliantSurface
from ilic.errors import DivergenceError, HistoryError, InputError
from ilic.impedance import TargetImpedance
from ilic.io.history import Checkpoints, History
from ilic.laws.eq16 import LearningLaw
from ilic.laws.measurement import MeasuredTrial
from ilic.laws.q_filter import QFilter
from ilic.learning import learn, new_history
from ilic.reference import paper_reference
from ilic.sim.ideal_response import ideal_response
from ilic.sim.setup import FeedbackGains, Setup, TrialSettings

IMPEDANCE = TargetImpedance([50.0, 40.0, 40.0], [200.0, 200.0, 200.0], [800.0, 1000.0, 1000.0])


def matched_setup(robot, samples=900, environment=None) -> tuple[Setup, LearningLaw]:
    """PD gains matched to the target (K_p = M̄ M_m⁻¹K_m) on joints 2–3, joint 1 stiff."""
    mass = robot.mass_matrix([0.0, 2.3, 1.7])
    kp, kv, gain = np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3))
    kp[0, 0], kv[0, 0], gain[0, 0] = 20000.0, 3000.0, 10.0
    kp[1:, 1:], kv[1:, 1:] = 25.0 * mass[1:, 1:], 5.0 * mass[1:, 1:]
    gain[1:, 1:] = 0.5 * mass[1:, 1:] / 40.0
    setup = Setup(robot, ilic.JointSpace(robot), IMPEDANCE, FeedbackGains(kp, kv),
                  paper_reference(), TrialSettings(244.0, samples), environment)  # fmt: skip
    return setup, LearningLaw(gain, QFilter((0.5, None, None)))


def measured_trial(samples: int, seed: int = 0) -> MeasuredTrial:
    """A measured trial of random signals (what a law's update reads)."""
    rng = np.random.default_rng(seed)
    time = np.arange(samples) / 244.0
    q, x, xd, xdd, force, w, m = (rng.normal(size=(samples, 3)) for _ in range(7))
    return MeasuredTrial(time, q, x, xd, xdd, force, np.zeros(samples, bool), w, m)


def test_update_is_eq16(tt3000) -> None:
    _, law = matched_setup(tt3000, samples=200)
    trial = measured_trial(200)
    plain = LearningLaw(law.gain)
    np.testing.assert_allclose(plain.update(trial), trial.m + trial.w @ law.gain.T)
    by_function = LearningLaw(lambda q: law.gain * (1.0 + q[2]))
    expected = trial.m + np.einsum("ij,nj->ni", law.gain, trial.w) * (1.0 + trial.q[:, 2:3])
    np.testing.assert_allclose(by_function.update(trial), expected)


def test_the_lead_applies_the_update_d_samples_earlier(tt3000) -> None:
    """delay_samples = d: m_{k+1}(t_i) = m_k(t_i) + L ŵ_k(t_{i+d}); the last d samples,
    which act after the trial, hold the last update (no step of m at the trial's end)."""
    _, law = matched_setup(tt3000, samples=200)
    trial = measured_trial(200, seed=1)
    led = LearningLaw(law.gain, delay_samples=3).update(trial)
    np.testing.assert_allclose(led[:-3], trial.m[:-3] + trial.w[3:] @ law.gain.T)
    np.testing.assert_allclose(led[-3:], trial.m[-3:] + trial.w[-1] @ law.gain.T)
    with pytest.raises(InputError, match=r"^delay_samples must be a whole number of samples "
                                         r">= 0, got 1.5$"):  # fmt: skip
        LearningLaw(law.gain, delay_samples=1.5)  # type: ignore[arg-type]
    with pytest.raises(InputError, match=r"^delay_samples must be a whole number of samples "
                                         r">= 0, got -1$"):  # fmt: skip
        LearningLaw(law.gain, delay_samples=-1)
    with pytest.raises(InputError, match=r"^delay_samples \(200\) must be shorter than the "
                                         r"trial \(200 samples\)$"):  # fmt: skip
        LearningLaw(law.gain, delay_samples=200).update(trial)


def test_q_filter_passes_slow_and_stops_fast() -> None:
    fs = 244.0
    t = np.arange(3600) / fs
    slow, fast = np.sin(2 * np.pi * 0.1 * t), np.sin(2 * np.pi * 20.0 * t)
    update = np.stack([slow + fast, slow + fast], axis=1)
    out = QFilter((1.0, None)).apply(update, fs)
    interior = slice(500, -500)  # 2 s from the ends
    assert np.abs(out[interior, 0] - slow[interior]).max() < 1e-3
    # mirror padding flattens the slope at the ends (over ~1/cutoff), never rings
    assert np.abs(out[:, 0] - slow).max() < 0.12
    np.testing.assert_array_equal(out[:, 1], update[:, 1])
    with pytest.raises(InputError, match=r"cutoff_hz must be below the Nyquist frequency 122 Hz"):
        QFilter(150.0).apply(update, fs)
    with pytest.raises(InputError, match=r"cutoff_hz must have one value per joint \(2\), got 3"):
        QFilter((1.0, 1.0, 1.0)).apply(update, fs)


def test_ideal_response_has_zero_impedance_error(tt3000) -> None:
    """Eq. 21: w_e = 0 along (X_e, F_e)."""
    surface = CompliantSurface([1.0, 0.0, 0.0], -0.02, 3000.0, damping=50.0, mass=5.0)
    setup, _ = matched_setup(tt3000, samples=3600, environment=surface)
    ideal = ideal_response(setup)
    ref = setup.task_samples
    w = IMPEDANCE.error(ideal.position, ideal.velocity, ideal.acceleration, ideal.force,
                        ref.position, ref.velocity)  # fmt: skip
    assert np.abs(w).max() < 1e-9
    assert ideal.force[:, 0].max() > 10.0  # it does touch the plane


def test_ideal_response_of_eq44(tt3000) -> None:
    """Remark 5's form: w (eq. 44) = 0 along its own ideal response, with a desired force."""
    from dataclasses import replace

    surface = CompliantSurface([1.0, 0.0, 0.0], -0.02, 3000.0)
    setup, _ = matched_setup(tt3000, samples=1200, environment=surface)
    desired = np.zeros((1200, 3))
    desired[:, 0] = 5.0 * np.sin(np.arange(1200) / 600.0)
    setup = replace(setup, error_form="eq44", desired_force=desired)
    ideal = ideal_response(setup)
    ref = setup.task_samples
    w = IMPEDANCE.error(ideal.position, ideal.velocity, ideal.acceleration, ideal.force,
                        ref.position, ref.velocity, ref.acceleration, form="eq44",
                        desired_force=desired)  # fmt: skip
    assert np.abs(w).max() < 1e-6


def test_learning_converges_to_ideal_response(tt3000, tmp_path) -> None:
    setup, law = matched_setup(tt3000, samples=900)
    ideal = ideal_response(setup)
    path = tmp_path / "run.npz"
    history = learn(setup, law, 12, path=path, history=new_history(setup, law, ideal),
                    progress=False)  # fmt: skip
    seen = history.error_norms("w_measured")  # ŵ: FFT derivatives of the sampled q
    assert np.all(seen[-1, 1:] < 2e-3 * seen[0, 1:])  # joints 2, 3: matched PD (6.7e-4, 4.8e-4)
    sup_w = history.error_norms("w")
    assert sup_w[-1, 0] < 0.05 * sup_w[0, 0]  # measured 0.022
    ideal_error = history.error_norms("ideal_error")
    assert ideal_error[-1, 0] < 0.05 * ideal_error[0, 0]
    # joints 2-3 start close to X_e (matched PD); the floor is the intersample error of
    # the sampled loop: w is driven to zero at the samples t_i only
    assert np.all(ideal_error[-1, 1:] < 5e-6)
    loaded = History.load(path)
    assert len(loaded) == 12 and loaded.metadata == history.metadata
    for name in ("q", "w", "m", "force", "contact", "w_measured", "q_measured", "force_measured"):
        np.testing.assert_array_equal(loaded.stacked(name), history.stacked(name))
    for key, value in history.reference.items():
        np.testing.assert_array_equal(loaded.reference[key], value)


def test_norms(tt3000) -> None:
    setup, law = matched_setup(tt3000, samples=200)
    history = learn(setup, law, 2, progress=False)
    w = history[1].w
    t = history.time
    np.testing.assert_allclose(history.error_norms("w", "sup")[1], np.abs(w).max(axis=0))
    np.testing.assert_allclose(history.error_norms("w", "rms")[1], np.sqrt((w**2).mean(axis=0)))
    alpha = history.error_norms("w", "alpha", alpha=2.0)[1]
    np.testing.assert_allclose(alpha, (np.abs(w) * np.exp(-2.0 * t)[:, None]).max(axis=0))
    assert np.all(alpha <= history.error_norms("w", "sup")[1])  # eq. 20


def test_failing_trial_keeps_finished_ones(tt3000, tmp_path) -> None:
    setup, law = matched_setup(tt3000, samples=200)
    calls = []

    def runner(s, m, k):
        if k == 2:
            raise DivergenceError("trial 2 diverged at t = 0.1 s (sample 24 of 200): test")
        calls.append(k)
        return ilic.run_trial(s, m, trial=k)

    path = tmp_path / "run.npz"
    with pytest.raises(DivergenceError):
        learn(setup, law, 5, path=path, progress=False, trial_runner=runner)
    saved = History.load(path)
    assert len(saved) == 2
    assert saved.failure.startswith("trial 2: trial 2 diverged")
    # continue from the saved history
    more = learn(setup, law, 1, history=saved, progress=False)
    assert len(more) == 3


def test_an_interrupted_run_keeps_finished_trials(tt3000, tmp_path) -> None:
    """Ctrl-C (KeyboardInterrupt) during trial 3: the three finished trials are on disk."""
    setup, law = matched_setup(tt3000, samples=200)

    def runner(s, m, k):
        if k == 3:
            raise KeyboardInterrupt
        return ilic.run_trial(s, m, trial=k)

    path = tmp_path / "run.npz"
    with pytest.raises(KeyboardInterrupt):
        learn(setup, law, 5, path=path, progress=False, trial_runner=runner)
    saved = History.load(path)
    assert len(saved) == 3 and saved.failure is None


def test_checkpoints_bound_the_time_spent_saving(tt3000, tmp_path, monkeypatch) -> None:
    """Checkpoints: after saves that took 1 s, with share = 0.1, the next save waits 9 s,
    for one history as for a sweep's several; final() saves only what is unsaved."""
    setup, law = matched_setup(tt3000, samples=50)
    history = learn(setup, law, 3, progress=False)

    def first(k: int) -> History:
        partial = History(history.metadata, history.reference)
        partial.trials = history.trials[:k]
        return partial

    clock = iter([0.0, 1.0, 5.0, 10.0, 10.5, 11.0, 11.0, 12.0, 12.0])
    monkeypatch.setattr(ilic.io.history.time, "monotonic", lambda: next(clock))
    paths = [tmp_path / "a.npz", tmp_path / "b.npz"]
    checkpoints = Checkpoints(paths, share=0.1)
    checkpoints.after_trial([first(1), first(1)])  # t = 0: saves both (0 → 1 s)
    assert [len(History.load(p)) for p in paths] == [1, 1]
    checkpoints.after_trial([first(2), first(1)])  # t = 5 < 1 + 9: skipped
    assert len(History.load(paths[0])) == 1
    checkpoints.after_trial([first(2), first(1)])  # t = 10: saves a only (10 → 10.5 s)
    assert [len(History.load(p)) for p in paths] == [2, 1]
    checkpoints.final([first(3), first(2)])  # saves both (11 → 11 s)
    assert [len(History.load(p)) for p in paths] == [3, 2]
    (tmp_path / "a.npz").unlink()
    checkpoints.final([first(3), first(2)])  # nothing unsaved (12 → 12 s): no save
    assert not (tmp_path / "a.npz").exists()
    with pytest.raises(InputError, match=r"share must be in \(0, 1\]"):
        Checkpoints(paths, share=0.0)


def test_a_failed_save_does_not_stop_the_others(tt3000, tmp_path) -> None:
    setup, law = matched_setup(tt3000, samples=50)
    history = learn(setup, law, 1, progress=False)
    (tmp_path / "file").write_text("not a folder")
    paths = [tmp_path / "file" / "a.npz", tmp_path / "b.npz"]
    with pytest.raises(OSError):
        Checkpoints(paths).final([history, history])
    assert len(History.load(paths[1])) == 1


def test_history_bad_files(tmp_path) -> None:
    with pytest.raises(HistoryError, match="history file not found"):
        History.load(tmp_path / "none.npz")
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"PK\x03\x04 not really")
    with pytest.raises(HistoryError, match="is not a readable ilic history"):
        History.load(broken)
    with pytest.raises(InputError, match=r"trials must be an integer >= 1, got 0"):
        learn(None, None, 0)  # type: ignore[arg-type]

"""The learner sees only the log: one path from a logged trial to the next feedforward,
shared by ilic.learn and ``ilic learn-step``.

- Every true-state field of each simulated record replaced with NaN before the learner gets
  it: the same feedforward, trial after trial, for every law.
- In-simulator learning with the rig's sensors equals learning from the same trials written
  as CSV logs and fed to ``ilic learn-step``, for every law.
- ``learn-step`` never learns from a log twice: the latest trial's log again writes its
  m_{k+1} again where --out lacks it, an earlier trial's is refused.
"""

from __future__ import annotations

import json
from dataclasses import fields, replace

import numpy as np
import pytest

from ilic.cli.main import main
from ilic.experiments import tt3000_paper
from ilic.experiments.robustness import rig_measurement, rig_sensing
from ilic.io.logs import TrialLog, read_feedforward, write_log
from ilic.laws.eq16 import LearningLaw, ModelBasedGain
from ilic.laws.norm_optimal import NormOptimalLaw
from ilic.laws.pd_only import PDOnlyLaw
from ilic.laws.plant_inversion import PlantInversionLaw
from ilic.laws.tracking import TrackingLaw
from ilic.learning import learn
from ilic.sim.record import LOGGED_ARRAYS, TrialRecord
from ilic.sim.trial import run_trial

TRIALS = 3
LAWS = ("constant", "model_based", "plant_inversion", "norm_optimal", "tracking", "pd")
TARGET = ["--Mm", "50,40,40", "--Cm", "200,200,200", "--Km", "800,1000,1000"]


def matrix_text(a: np.ndarray) -> str:
    """A matrix as the command line reads it, every float exact."""
    return ";".join(",".join(repr(float(v)) for v in row) for row in np.asarray(a))


def case(kind: str):
    """(setup with the rig's sensors, law, the learn-init options of the same law)."""
    experiment = tt3000_paper(law="eq16" if kind == "constant" else "plant_inversion")
    setup = replace(experiment.setup, sensing=rig_sensing())
    if kind == "constant":
        law = experiment.law
        options = ["--L", matrix_text(law.gain), "--q-cutoff", "0.75,none,none",
                   "--q-order", "8"]  # fmt: skip
    elif kind == "model_based":
        law = LearningLaw(ModelBasedGain(setup.task, setup.impedance, None, 0.4))
        options = ["--gamma", "0.4"]
    elif kind == "plant_inversion":
        law = PlantInversionLaw.for_setup(setup, 0.5)
        gains = setup.gains
        options = ["--inversion", "0.5", "--Kp", matrix_text(gains.stiffness),
                   "--Kv", matrix_text(gains.damping)]  # fmt: skip
    else:
        law = {"norm_optimal": lambda: NormOptimalLaw.for_setup(setup),
               "tracking": lambda: TrackingLaw.for_setup(setup, 0.8),
               "pd": PDOnlyLaw}[kind]()  # fmt: skip
        gains = setup.gains
        options = ["--law", kind, "--Kp", matrix_text(gains.stiffness),
                   "--Kv", matrix_text(gains.damping)]  # fmt: skip
        if kind == "tracking":
            options += ["--gamma", "0.8"]
    return setup, law, options


def without_true_state(record: TrialRecord) -> TrialRecord:
    """The record with every field a real controller does not log replaced by NaN (contact
    too: read as a flag, NaN would count as contact everywhere)."""
    kept = {"time", *LOGGED_ARRAYS}
    return replace(
        record,
        **{f.name: np.full(np.shape(getattr(record, f.name)), np.nan)
           for f in fields(record) if f.name not in kept},
    )  # fmt: skip


@pytest.mark.parametrize("kind", LAWS)
def test_the_learner_never_reads_the_true_state(kind) -> None:
    setup, law, _ = case(kind)
    measurement = rig_measurement()
    plain = learn(setup, law, TRIALS, progress=False, measurement=measurement)

    def blind(s, m, k):
        return without_true_state(run_trial(s, m, trial=k))

    nan = learn(setup, law, TRIALS, progress=False, measurement=measurement, trial_runner=blind)
    assert np.isnan(nan.stacked("q")).all() and np.isnan(nan.stacked("w")).all()
    assert np.isnan(nan.stacked("force")).all() and np.isnan(nan.stacked("xdd")).all()
    for k in range(TRIALS):
        np.testing.assert_array_equal(nan[k].m, plain[k].m)
        np.testing.assert_array_equal(nan[k].w_measured, plain[k].w_measured)
    if kind != "pd":
        assert np.abs(plain[TRIALS - 1].m).max() > 0  # it did learn something
    # and the sensors were on: ŵ is not the true w
    assert not np.allclose(plain[1].w_measured, plain[1].w, rtol=1e-3, atol=1e-6)


@pytest.mark.parametrize("kind", LAWS)
def test_in_simulator_learning_equals_learn_step_on_csv_logs(kind, tmp_path, capsys) -> None:
    setup, law, options = case(kind)
    measurement = rig_measurement()
    history = learn(setup, law, TRIALS + 1, progress=False, measurement=measurement)
    state = tmp_path / "learner.npz"
    init = ["learn-init", *TARGET, *options, "--cutoff", "40,2,2", "--contact-threshold", "2",
            "--filter-force", "--end-window", "1.5,3,3", "--end-degree", "4,3,3",
            "--out", str(state)]  # fmt: skip
    assert main(init) == 0
    joints, axes = setup.robot.joint_names, setup.task.axis_names
    m = np.zeros((setup.settings.samples, 3))
    for k in range(TRIALS):
        record = run_trial(setup, m, trial=k)  # the rig runs trial k with the CSV's m_k
        log = write_log(tmp_path / f"trial{k}.csv", TrialLog.from_record(record), joints, axes)
        out = tmp_path / f"feedforward{k + 1}.csv"
        assert main(["learn-step", "--log", str(log), "--state", str(state), "--out", str(out),
                     "--json"]) == 0  # fmt: skip
        report = json.loads(capsys.readouterr().out.splitlines()[-1])
        _, m = read_feedforward(out, joints)
        np.testing.assert_array_equal(m, history[k + 1].m)
        np.testing.assert_array_equal(report["sup_w"], np.abs(history[k].w_measured).max(axis=0))
    assert main(["learn-status", str(state), "--json"]) == 0
    status = json.loads(capsys.readouterr().out)
    assert len(status["sup_w"]) == TRIALS and status["measurement"]["contact_threshold"] == 2.0


def test_a_log_learned_twice_is_never_learned_again(tmp_path, capsys) -> None:
    """Whatever name the log has and however its numbers are written: the latest trial's
    log again exits 0 and learns nothing (it writes its m_{k+1} again where --out is missing
    or other), an earlier trial's is refused (exit 2, one line), and the state never
    changes."""
    setup, _, options = case("plant_inversion")
    state = tmp_path / "learner.npz"
    assert main(["learn-init", *TARGET, *options, "--cutoff", "40,2,2", "--out", str(state)]) == 0
    assert main(["learn-init", *TARGET, *options, "--out", str(state)]) == 2
    assert "learner.npz exists" in capsys.readouterr().err
    joints, axes = setup.robot.joint_names, setup.task.axis_names
    log = write_log(tmp_path / "trial0.csv", TrialLog.from_record(run_trial(setup)), joints, axes)
    out = tmp_path / "feedforward1.csv"
    step = ["learn-step", "--state", str(state), "--out", str(out)]
    assert main([*step, "--log", str(log)]) == 0
    capsys.readouterr()
    before = {p: p.read_bytes() for p in (state, out)}
    copy = tmp_path / "copy.csv"  # the same trial, renamed and with shorter numbers
    lines = log.read_text().splitlines()
    copy.write_text("\n".join([lines[0], *(",".join(f"{float(v):.17e}" for v in line.split(","))
                                           for line in lines[1:])]) + "\n")  # fmt: skip
    assert copy.read_text() != log.read_text()
    nothing = f"trial 0 was already learned from this log; {out} holds its m_{{k+1}}: nothing to do"
    for again in (log, copy):
        assert main([*step, "--log", str(again)]) == 0
        assert capsys.readouterr().out == nothing + "\n"
        assert {p: p.read_bytes() for p in (state, out)} == before
    out.write_text("time,m_joint1\n")  # lost or replaced after the step: written again
    assert main([*step, "--log", str(copy), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["already_learned"] and report["written"] and report["trial"] == 0
    assert {p: p.read_bytes() for p in (state, out)} == before
    _, m1 = read_feedforward(out, joints)
    record = run_trial(setup, m1, trial=1)
    later = write_log(tmp_path / "trial1.csv", TrialLog.from_record(record), joints, axes)
    assert main([*step, "--log", str(later)]) == 0
    capsys.readouterr()
    before = {p: p.read_bytes() for p in (state, out)}
    for again in (log, copy):  # trial 0's, now an earlier trial's: refused
        assert main([*step, "--log", str(again)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1
        assert f"error: {again.name} was already learned from (trial 0, content sha256 " in err
        assert {p: p.read_bytes() for p in (state, out)} == before
    assert main(["learn-step", "--state", str(state), "--out", str(log), "--log", str(log)]) == 2
    assert f"error: --out {log} is the input --log {log}: an output never replaces" in (
        capsys.readouterr().err
    )


def test_a_delay_aware_law_leads_by_the_delay() -> None:
    """TT3000, the feedforward 3 samples (12 ms) late: without the lead ŵ first falls, then
    grows (1 − γ e^{−jωdΔt} exceeds 1 above 17 Hz); told the delay, the law converges.
    docs/delay_lead.md has the figures of 20 trials."""
    from ilic.experiments.delay import delayed, feedforward_delay, learn_with_delay

    experiment = tt3000_paper()
    m = np.arange(12.0).reshape(6, 2)
    np.testing.assert_array_equal(delayed(m, 2), m[[0, 0, 0, 1, 2, 3]])
    record = feedforward_delay(2)(experiment.setup, np.ones((3600, 3)), 0)
    np.testing.assert_array_equal(record.m, np.ones((3600, 3)))  # the log: what was commanded
    without = learn_with_delay(experiment, 3, 0, 14)
    led = learn_with_delay(experiment, 3, 3, 14)
    assert without.failure is None and led.failure is None
    lowest = without.rms_seen.min(axis=0)
    assert np.all(without.rms_seen[-1] > 1.6 * lowest)  # measured 11.2, 3.2, 4.9 (joints 1-3)
    assert np.all(led.rms_seen[-1] < 1.5e-3 * led.rms_seen[0])  # measured 7.1e-4, 2.5e-4, 3.5e-4
    assert np.all(led.rms_seen[-1] < 0.065 * without.rms_seen[-1])  # 1.6e-3, 0.032, 0.019

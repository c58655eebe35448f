"""Limits a real arm tolerates (docs/limits.md, docs/rigs.md): declared once and refused when
they make no sense; the constrained update's linearised plan against the nominal arm it plans
for; the norm-optimal constrained problem against the Riccati recursion where no limit binds;
25 trials on the realistic Panda in which no commanded u, u̇ or contact force crosses a limit
(read from the records) while learning converges; a learning rate too high stopped before the
trial runs, in ilic.learn and through learn-step on logs; the export at the rig's rate without
steps, ramped in, and relative to g(q) for a controller that adds it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ilic.cli.main import main
from ilic.errors import InputError, LimitError
from ilic.experiments import limits_study
from ilic.experiments.experiment_file import bundled_experiment
from ilic.io.logs import read_feedforward
from ilic.learner import LearnerState
from ilic.limits import Limits
from ilic.robot import load_robot


# -- declared once, refused when they make no sense -----------------------------------------
@pytest.mark.parametrize(
    ("limits", "message"),
    [
        (dict(torque_rate=-1.0), "limits.torque_rate must be > 0, got -1"),
        (dict(torque_rate=0.0), "limits.torque_rate must be > 0, got 0"),
        (dict(contact_force=0.0), "limits.contact_force must be > 0 N, got 0"),
        (dict(effort="max"), "limits.effort must be 'urdf', per-joint values or None"),
        (dict(effort="urdf", effort_margin=1.5), "limits.effort_margin must be in (0, 1]"),
        (dict(feedforward_step={"joint1": -2.0}), "limits.feedforward_step['joint1'] must be > 0"),
        (dict(mode="project"), "limits.mode must be one of keep, check"),
    ],
)
def test_bad_limits_say_what_is_wrong(limits, message) -> None:
    with pytest.raises(InputError) as error:
        Limits(**limits)
    assert message in str(error.value)


def test_limits_that_do_not_fit_the_robot_say_so() -> None:
    robot = load_robot("tt3000")
    with pytest.raises(InputError, match="limits.joint_margin of joint1 .* leaves nothing"):
        Limits(joint_margin=10.0).resolve(robot)
    with pytest.raises(InputError, match="one value per joint \\(3\\), got 2"):
        Limits(torque_rate=[1.0, 2.0]).resolve(robot)
    with pytest.raises(InputError, match="names joint 'elbow', which robot"):
        Limits(torque_rate={"elbow": 1.0}).resolve(robot)
    resolved = Limits("urdf", 0.8, {"joint2": 50.0}).resolve(robot)
    np.testing.assert_allclose(resolved.effort, 0.8 * robot.effort_limits)
    assert resolved.torque_rate.tolist() == [np.inf, 50.0, np.inf]


def test_a_force_limit_below_the_target_force_is_refused_before_learning(tmp_path, capsys):
    text = Path(bundled_experiment("panda_table")).read_text()
    path = tmp_path / "low.toml"
    path.write_text(text + "\n[limits]\ncontact_force = 10.0\n")
    assert main(["run", str(path), "--trials", "1", "--no-figures", "--no-viewer",
                 "--out", str(tmp_path / "out")]) == 2  # fmt: skip
    error = capsys.readouterr().err.strip()
    assert "limits.contact_force 10 N is below the peak force the target impedance" in error
    assert main(["learn-init", "--from", "panda_table", "--max-force", "10", "--out",
                 str(tmp_path / "s.npz")]) == 2  # fmt: skip
    assert capsys.readouterr().err.count("\n") == 1
    assert main(["learn-init", "--from", "tt3000", "--torque-rate", "-5", "--out",
                 str(tmp_path / "s.npz")]) == 2  # fmt: skip
    assert "limits.torque_rate must be > 0, got -5" in capsys.readouterr().err


# -- the plan against the arm it plans for --------------------------------------------------
def test_the_plan_lands_on_the_nominal_arms_rate_limit() -> None:
    """The TT3000's PD alone commands 1.4·10⁴ N m/s at the start; m_0 planned for 3000 N m/s:
    the nominal arm's trial with that m_0 keeps the aim to the solver's tolerance (the plan
    holds the delay and the loop exactly in free motion)."""
    from ilic.laws import constraints

    experiment, limits = limits_study.tt3000_high_rate("keep")
    from ilic.learner import Learner

    learner = Learner.for_setup(experiment.setup, experiment.law, experiment.measurement,
                                experiment.identification, None, limits)  # fmt: skip
    m0, kept = learner.first_feedforward()
    assert kept.solved and not kept.crossings
    rate = np.abs(np.diff(learner.nominal.simulate(m0, None).u[:40, 0])) * 244.0
    aim = constraints.FIRST_MARGIN * limits_study.TT3000_RATE
    assert rate.max() == pytest.approx(aim, rel=2e-3)


def test_norm_optimal_constrained_where_nothing_binds_is_the_riccati_update() -> None:
    """A second method: the sparse QP over (δ, δu, ξ) with every limit far away gives the
    change the backward Riccati recursion of ilic.laws.lifted_loop gives."""
    from ilic.io.logs import TrialLog
    from ilic.laws.constraints import solve_constrained
    from ilic.laws.lifted_loop import norm_optimal_update
    from ilic.laws.norm_optimal import NormOptimalLaw
    from ilic.learner import Learner
    from ilic.sim.trial import run_trial

    experiment = limits_study.tt3000_high_rate("keep")[0]
    setup = experiment.setup
    law = NormOptimalLaw.for_setup(setup)
    limits = Limits(torque_rate=1e9, effort=1e9)
    learner = Learner.for_setup(setup, law, experiment.measurement, None, None, limits)
    measured = learner.measure(TrialLog.from_record(run_trial(setup)))
    lifted = law.linearize(measured)
    expected = norm_optimal_update(lifted, measured.w, measured.m, law.error_weight,
                                   law.change_weight, law.size_weight)  # fmt: skip
    base = learner.nominal.as_measured(measured, None)
    infinite = np.full(measured.m.shape, np.inf)
    cost = {"kind": "norm_optimal", "Q": law.error_weight, "R": law.change_weight,
            "S": law.size_weight, "w": measured.w, "m": measured.m}  # fmt: skip
    change = solve_constrained(lifted, np.zeros_like(measured.m), setup.gains, base,
                               limits.resolve(setup.robot), (-infinite, infinite), cost,
                               float(setup.settings.dt), {"effort": 1.0, "torque_rate": 1.0,
                                                          "contact_force": 1.0})  # fmt: skip
    scale = np.abs(expected).max()
    assert np.abs(change - expected).max() < 1e-3 * scale


# -- 25 trials on the realistic Panda -------------------------------------------------------
@pytest.fixture(scope="module")
def panda_runs():
    return limits_study.table_runs()


def test_no_trial_crosses_a_limit_and_learning_converges(panda_runs) -> None:
    kept, free = panda_runs
    assert kept.stopped is None and len(kept.rate_share) == limits_study.TRIALS
    assert kept.effort_share.max() <= 1.0
    assert kept.rate_share.max() <= 1.0
    assert kept.force_share.max() <= 1.0
    assert np.all(kept.reduction >= 10.0)
    assert abs(kept.peak_force[-1] / kept.target_peak_force - 1) <= 0.05
    # beside it, the same task without limits crosses them: the limits are what kept them
    assert free.rate_share.max() > 1.0 and free.force_share[0] > 1.0


def test_on_mujoco_no_trial_crosses_a_limit_and_learning_converges() -> None:
    """The same limits hold on an engine ilic did not write (the records of the MuJoCo
    plant's trials), and learning still converges to F_e against its measured surface."""
    kept = limits_study.mujoco_run()
    assert kept.stopped is None and len(kept.rate_share) == limits_study.TRIALS
    assert max(kept.effort_share.max(), kept.rate_share.max(), kept.force_share.max()) <= 1.0
    assert np.all(kept.reduction >= 10.0)
    assert abs(kept.peak_force[-1] / kept.target_peak_force - 1) <= 0.05


def test_the_docs_table_is_the_runs(panda_runs) -> None:
    """docs/limits.md's table (written by the report) within a factor of two of a fresh run."""
    page = (Path(__file__).parents[1] / "docs" / "limits.md").read_text()
    for run in (*panda_runs, limits_study.mujoco_run()):
        row = next(line for line in page.splitlines() if line.startswith(f"| {run.label} |"))
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert float(cells[2]) == pytest.approx(run.rate_share.max(), rel=0.5)
        assert float(cells[3].split()[0]) == pytest.approx(run.force_share.max(), rel=0.5)
    assert "| with limits | " in page and f"| 0 of {limits_study.TRIALS} |" in page


# -- a learning rate too high, stopped before the trial runs --------------------------------
def test_a_rate_too_high_is_stopped_before_the_trial_in_ilic_learn() -> None:
    experiment, limits = limits_study.tt3000_high_rate("check")
    with pytest.raises(LimitError) as error:
        experiment.learn(5, progress=False, limits=limits)
    text = str(error.value)
    assert text.startswith("the predicted trial 1 crosses a limit: torque_rate of joint1:")
    assert "at t = " in text and "the feedforward is not handed over" in text
    history = error.value.history
    assert len(history) == 1 and history.failure.startswith("before trial 1:")


def test_a_rate_too_high_is_stopped_by_learn_step_and_nothing_is_written(tmp_path, capsys):
    experiment, limits = limits_study.tt3000_high_rate("check")
    text = Path(bundled_experiment("tt3000")).read_text().replace("gamma = 0.5", "gamma = 1.8")
    path = tmp_path / "fast.toml"
    path.write_text(text + f'\n[plant]\nscenario = "realistic"\n\n[limits]\neffort = "urdf"\n'
                    f"effort_margin = 0.8\ntorque_rate = {limits.torque_rate}\n"
                    f'contact_force = {limits.contact_force}\nmode = "check"\n')  # fmt: skip
    state, m0 = tmp_path / "s.npz", tmp_path / "m0.csv"
    assert main(["learn-init", "--from", str(path), "--out", str(state),
                 "--feedforward-out", str(m0)]) == 0  # fmt: skip
    assert "limits (check)" in capsys.readouterr().out
    log = tmp_path / "t0.csv"
    assert main(["simulate", str(path), "--feedforward", str(m0), "--log-out", str(log)]) == 0
    before = state.read_bytes()
    out = tmp_path / "m1.csv"
    assert main(["learn-step", "--log", str(log), "--state", str(state), "--out", str(out)]) == 1
    error = capsys.readouterr().err
    assert "limit: the predicted trial 1 crosses a limit: torque_rate of joint1" in error
    assert not out.exists() and state.read_bytes() == before
    assert main(["learn-step", "--log", str(log), "--state", str(state), "--out", str(out),
                 "--override-limits"]) == 0  # fmt: skip
    assert "crossed, overridden: torque_rate" in capsys.readouterr().out
    assert out.exists() and LearnerState.load(state).trials == 1


# -- the export at the rig's rate ------------------------------------------------------------
@pytest.fixture(scope="module")
def histories(tmp_path_factory):
    root = tmp_path_factory.mktemp("export")
    out = {}
    for name in ("tt3000", "panda_table"):
        assert main(["run", name, "--trials", "3", "--out", str(root / name), "--no-figures",
                     "--no-viewer", "--no-progress", "--json"]) == 0  # fmt: skip
        out[name] = root / name / "history"
    return out


@pytest.mark.parametrize(("name", "limit"), [("tt3000", 3000.0), ("panda_table", 1000.0)])
def test_export_at_1_khz_has_no_steps_and_keeps_the_rate(histories, name, limit, tmp_path,
                                                          capsys) -> None:  # fmt: skip
    stem = tmp_path / "ff"
    assert main(["export", str(histories[name]), "--next", "--rate", "1000", "--torque-rate",
                 str(limit), "--ramp-in", "--out", str(stem), "--json"]) == 0  # fmt: skip
    report = json.loads(capsys.readouterr().out)
    data = np.load(stem.with_suffix(".npz"))
    time, m = data["time"], data["m"]
    np.testing.assert_allclose(np.diff(time), 1e-3, rtol=1e-9)
    per_ms = np.abs(np.diff(m, axis=0))
    assert per_ms.max() <= limit * 1e-3 * (1 + 1e-9)  # max |Δu| per 1 ms within the rate limit
    assert np.all(m[0] == 0.0) and time[0] < 0 and report["start_time"] == time[0]
    # the learned m, not another: each exported value lies between the controller's samples
    # around it (linear between their midpoints: no overshoot), and its mean is the hold's
    from ilic.io.history import History

    history = History.load(histories[name])
    assert main(["export", str(histories[name]), "--rate", "1000", "--out", str(stem)]) == 0
    capsys.readouterr()
    data = np.load(stem.with_suffix(".npz"))
    held = history[-1].m
    i = np.clip(np.searchsorted(history.time, data["time"], "right") - 1, 0, len(held) - 1)
    around = np.stack([held[np.clip(i + s, 0, len(held) - 1)] for s in (-1, 0, 1)])
    tolerance = 1e-9 * np.abs(held).max()
    assert np.all(data["m"] >= around.min(axis=0) - tolerance)
    assert np.all(data["m"] <= around.max(axis=0) + tolerance)
    step = np.abs(np.diff(held, axis=0)).max(axis=0)
    assert np.all(np.abs(data["m"].mean(axis=0) - held.mean(axis=0)) <= step)


def test_an_export_crossing_the_rate_limit_exits_1_and_writes_nothing(
    histories, tmp_path, capsys
) -> None:
    stem = tmp_path / "ff"
    assert main(["export", str(histories["tt3000"]), "--rate", "1000", "--torque-rate",
                 "1", "--out", str(stem)]) == 1  # fmt: skip
    assert "above the rate limit 1 N m/s" in capsys.readouterr().err
    assert not stem.with_suffix(".csv").exists()
    assert main(["export", str(histories["tt3000"]), "--torque-rate", "1000"]) == 2
    assert capsys.readouterr().err.strip() == (
        "error: --torque-rate needs --rate: the rig's rate the limit holds at"
    )


def test_gravity_compensated_export_and_logs_read_the_same_way(histories, tmp_path,
                                                               capsys) -> None:  # fmt: skip
    from ilic.io.history import History

    history = History.load(histories["panda_table"])
    robot = load_robot("panda", locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    stem = tmp_path / "ff"
    assert main(["export", str(histories["panda_table"]), "--gravity-compensated", "--out",
                 str(stem)]) == 0  # fmt: skip
    capsys.readouterr()
    data = np.load(stem.with_suffix(".npz"))
    gravity = np.array([robot.gravity(q) for q in history.reference["q_ref"]])
    np.testing.assert_allclose(data["m"], history[-1].m - gravity, atol=1e-9)
    # a rig that adds g(q) logs m without it: the learner adds g(q̂) back, the same update
    plain, rig = tmp_path / "plain.npz", tmp_path / "rig.npz"
    assert main(["learn-init", "--from", "panda_table", "--out", str(plain)]) == 0
    assert main(["learn-init", "--from", "panda_table", "--out", str(rig),
                 "--gravity-compensated"]) == 0  # fmt: skip
    capsys.readouterr()
    log = tmp_path / "t0.csv"
    assert main(["simulate", "panda_table", "--log-out", str(log)]) == 0
    text = log.read_text().splitlines()
    header = text[0].split(",")
    rows = np.array([[float(v) for v in line.split(",")] for line in text[1:]])
    q = rows[:, [header.index(f"q_{j}") for j in robot.joint_names]]
    m_columns = [header.index(f"m_{j}") for j in robot.joint_names]
    rows[:, m_columns] -= np.array([robot.gravity(qi) for qi in q])
    rig_log = tmp_path / "rig.csv"
    rig_log.write_text("\n".join([text[0], *(",".join(repr(float(v)) for v in r) for r in rows)]))
    assert main(["learn-step", "--log", str(log), "--state", str(plain), "--out",
                 str(tmp_path / "m1.csv")]) == 0  # fmt: skip
    assert main(["learn-step", "--log", str(rig_log), "--state", str(rig), "--out",
                 str(tmp_path / "m1_rig.csv")]) == 0  # fmt: skip
    capsys.readouterr()
    joints = robot.joint_names
    _, m1 = read_feedforward(tmp_path / "m1.csv", joints)
    _, m1_rig = read_feedforward(tmp_path / "m1_rig.csv", joints)
    state = LearnerState.load(rig)
    gravity_d = np.array([robot.gravity(qd) for qd in state.joint_reference])
    np.testing.assert_allclose(m1_rig, m1 - gravity_d, atol=1e-6)

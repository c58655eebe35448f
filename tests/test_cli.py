"""The ilic command: exit codes and one-line errors."""

from __future__ import annotations

import json

from ilic.cli.main import main


def test_robot_info_table(capsys) -> None:
    assert main(["robot-info", "tt3000"]) == 0
    out = capsys.readouterr().out
    assert "joint1" in out and "prismatic" in out and "ball_tip" in out
    assert "URDF checks: ok" in out


def test_robot_info_json_with_locked_joints(capsys) -> None:
    assert main(["robot-info", "panda", "--lock",
                 "panda_finger_joint1,panda_finger_joint2", "--json"]) == 0  # fmt: skip
    info = json.loads(capsys.readouterr().out)
    assert info["nq"] == 7 and len(info["joints"]) == 7
    assert info["total_mass"] > 10.0


def test_bad_input_is_one_line_exit_2(capsys, tmp_path) -> None:
    assert main(["robot-info", "no_such_robot"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: unknown robot 'no_such_robot'") and err.count("\n") == 1
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'></robot>")
    assert main(["robot-info", str(bad)]) == 2
    assert "malformed XML" in capsys.readouterr().err
    assert main(["reproduce", "tt3000", "--trials", "0"]) == 2
    assert "--trials must be >= 1" in capsys.readouterr().err
    assert main(["nonsense"]) == 2
    assert "unknown command 'nonsense'" in capsys.readouterr().err


def test_reproduce_offers_the_experiment_s_laws() -> None:
    from ilic.cli import reproduce
    from ilic.experiments import tt3000

    assert reproduce.LAWS == tt3000.LAWS


def test_run_and_reproduce_offer_the_scenarios() -> None:
    from ilic.cli import reproduce, run
    from ilic.experiments import scenarios

    assert set(reproduce.SCENARIOS) == set(run.SCENARIOS) == set(scenarios.SCENARIOS)


def test_the_commands_offer_the_engines() -> None:
    from ilic.cli import common
    from ilic.sim import engine

    assert common.ENGINES == engine.ENGINES

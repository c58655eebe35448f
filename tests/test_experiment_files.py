"""Experiment files: the bundled files build the experiments the Python builders build
(same gains, target, reference, environment and law: an independent second construction),
`ilic run` writes what `ilic reproduce` writes, and bad files name the key and the line."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ilic.cli.main import main
from ilic.errors import ExperimentFileError
from ilic.experiments.experiment_file import (
    BUNDLED_EXPERIMENTS,
    bundled_experiment,
    load_experiment,
    parse_experiment,
    read_experiment_file,
)
from ilic.experiments.tt3000 import tt3000_paper
from ilic.io.history import History
from ilic.laws.plant_inversion import PlantInversionLaw

MINIMAL = """\
name = "two_link"
trials = 3

[robot]
name = "tt3000"

[task]
kind = "joint"

[reference]
kind = "paper"

[target]
inertia = [50.0, 40.0, 40.0]
damping = [200.0, 200.0, 200.0]
stiffness = [800.0, 1000.0, 1000.0]

[gains]
design = "given"
kp = [16000.0, 2000.0, 400.0]
kv = [1400.0, 140.0, 28.0]

[law]
kind = "model_based"
gamma = 0.5

[trial]
sampling_rate = 244.0
"""


@pytest.mark.parametrize("law", ["plant_inversion", "eq16"])
def test_bundled_tt3000_files_are_the_section_5_experiment(law: str) -> None:
    from_file = load_experiment(bundled_experiment("tt3000" if law == "plant_inversion"
                                                   else "tt3000_eq16"))  # fmt: skip
    built = tt3000_paper(law=law)
    a, b = from_file.setup, built.setup
    np.testing.assert_array_equal(a.gains.stiffness, b.gains.stiffness)
    np.testing.assert_array_equal(a.gains.damping, b.gains.damping)
    for name in ("inertia", "damping", "stiffness"):
        np.testing.assert_array_equal(getattr(a.impedance, name), getattr(b.impedance, name))
    np.testing.assert_array_equal(a.joint_samples.position, b.joint_samples.position)
    assert a.settings == b.settings and a.environment.describe() == b.environment.describe()
    assert from_file.law.describe() == built.law.describe()
    assert from_file.notes == built.notes and from_file.trials == 25
    if law == "plant_inversion":
        assert isinstance(from_file.law, PlantInversionLaw)


def test_every_bundled_file_builds() -> None:
    from ilic.experiments.cartesian import TABLE_STIFFNESS

    for name in BUNDLED_EXPERIMENTS:
        experiment = load_experiment(bundled_experiment(name))
        assert experiment.spec["name"] == experiment.name
        if name.endswith("_table"):
            assert experiment.setup.environment.stiffness == TABLE_STIFFNESS


def test_ilic_run_writes_what_reproduce_writes(tmp_path, capsys) -> None:
    path = tmp_path / "two_link.toml"
    path.write_text(MINIMAL)
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    out = tmp_path / "out"
    for name in ("history", "summary.json", "trials.html", "convergence.png",
                 "contact_force.png", "impedance_error_joint1.png"):  # fmt: skip
        assert (out / name).stat().st_size > 0, name
    history = History.load(out / "history")
    assert len(history) == 3 and "x_ideal" in history.reference  # X_e for --ghost ideal
    assert history.metadata["experiment"]["spec"]["name"] == "two_link"
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["trials"]) == 3 and summary["w_reduction"][1] > 1.0
    assert "wrote" in capsys.readouterr().out


def error_of(text: str) -> str:
    with pytest.raises(ExperimentFileError) as info:
        parse_experiment(text, "exp.toml")
    return str(info.value)


def test_unknown_key_names_the_key_and_line() -> None:
    text = MINIMAL.replace('kind = "model_based"', 'kind = "model_based"\ngama = 0.5')
    assert error_of(text) == (
        "exp.toml, line 25: unknown key law.gama; keys of [law]: kind, gamma, L, q_cutoff, "
        "q_order, lead, regularization, null_space_weight, error_weight, change_weight, "
        "size_weight"
    )
    assert error_of("colour = 1\n" + MINIMAL) == (
        "exp.toml, line 1: unknown key 'colour'; keys: name, notes, trials, robot, task, "
        "reference, target, gains, environment, law, sensing, learner, plant, limits, trial"
    )


def test_wrong_type_names_the_key_and_line() -> None:
    text = MINIMAL.replace("sampling_rate = 244.0", 'sampling_rate = "fast"')
    assert error_of(text) == ("exp.toml, line 28: trial.sampling_rate must be a number, got 'fast'")
    text = MINIMAL.replace('kind = "paper"', 'kind = "spline"')
    assert error_of(text) == (
        "exp.toml, line 11: reference.kind must be one of 'paper', 'waypoints', 'csv', got 'spline'"
    )


def test_missing_field_names_the_key_and_its_table() -> None:
    text = MINIMAL.replace('kind = "joint"\n', "")
    assert error_of(text) == (
        "exp.toml, line 7: missing key task.kind (one of 'joint', 'position', 'pose') in [task]"
    )
    text = MINIMAL.replace('[law]\nkind = "model_based"\ngamma = 0.5\n', "")
    assert error_of(text) == "exp.toml: missing table [law]"


def test_values_the_objects_reject_name_the_table_and_line() -> None:
    text = MINIMAL.replace("inertia = [50.0, 40.0, 40.0]", "inertia = [50.0, -40.0, 40.0]")
    message = error_of_build(text)
    assert message.startswith("exp.toml, line 13: target: ") and "positive definite" in message
    text = MINIMAL.replace("kp = [16000.0, 2000.0, 400.0]", "kp = [16000.0, 2000.0]")
    assert error_of_build(text) == "exp.toml, line 20: gains.kp: expected 3 diagonal values, got 2"
    bad_toml = MINIMAL.replace("trials = 3", "trials = = 3")
    assert error_of(bad_toml).startswith("exp.toml: not valid TOML: ") and "line 2" in error_of(
        bad_toml
    )


def error_of_build(text: str) -> str:
    from ilic.experiments.experiment_file import build_experiment

    spec = parse_experiment(text, "exp.toml")
    with pytest.raises(ExperimentFileError) as info:
        build_experiment(spec)
    return str(info.value)


def test_cli_bad_file_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(MINIMAL.replace("[trial]", "[trial]\nspeed = 2"))
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {path}, line 28: unknown key trial.speed; keys of [trial]: " \
                  "sampling_rate, samples, substeps\n"  # fmt: skip
    assert not out.exists()
    assert main(["run", str(tmp_path / "none.toml")]) == 2
    assert "experiment file not found" in capsys.readouterr().err


def test_relative_paths_are_the_file_s(tmp_path) -> None:
    csv = tmp_path / "ref.csv"
    time = np.arange(0, 245) / 244.0
    rows = [f"{t!r},{-0.01 * float(np.sin(t))!r},{2.3 + 0.1 * t!r},1.6" for t in time.tolist()]
    csv.write_text("time,joint1,joint2,joint3\n" + "\n".join(rows) + "\n")
    (tmp_path / "sub").mkdir()
    path = tmp_path / "exp.toml"
    path.write_text(MINIMAL.replace('kind = "paper"', 'kind = "csv"\nfile = "ref.csv"'))
    spec = read_experiment_file(path)
    assert Path(spec.data["reference"]["file"]) == csv.resolve()
    experiment = load_experiment(path)
    assert experiment.setup.settings.samples == 245


def test_the_documented_example_runs(tmp_path) -> None:
    """docs/experiment_files.md's xArm7 file: its first waypoint is where robot-info puts
    link_eef at the posture 'hold-up', and its 10 trials reduce the RMS of ŵ at least 10×."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "experiment_files.md").read_text()
    block = text.split("```toml\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "xarm7.toml"
    path.write_text(block)
    experiment = load_experiment(path)
    robot = experiment.setup.robot
    start = robot.frame_positions(robot.posture("hold-up"))[robot.frame_id("link_eef")]
    np.testing.assert_allclose(start, [0.227, 0.0, 0.2935], atol=1e-4)
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--no-progress",
                 "--no-viewer", "--no-figures"]) == 0  # fmt: skip
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert len(summary["trials"]) == 10 and summary["trials"][-1]["contact_samples"] > 0
    assert min(summary["rms_w_measured_reduction"]) >= 10.0


def test_the_files_law_kinds_are_the_laws_specifications() -> None:
    from ilic.experiments.experiment_file import LAW_KINDS
    from ilic.laws import specs

    assert set(LAW_KINDS) == set(specs.LAW_KINDS)

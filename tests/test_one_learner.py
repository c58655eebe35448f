"""One experiment, one learner: ``ilic learn-init --from FILE`` takes every setting the file
implies (the law, the measurement, the lead, the surface identification, the safeguard) exactly
as ``ilic run FILE`` uses them, so that learning through ``simulate`` + ``learn-step`` on CSV
logs gives ``ilic run``'s feedforward to the last bit; an option beside ``--from`` overrides
the file's value and says so; ``--environment`` is the identification's prior, not ignored; and
bad contact and law settings are one line, exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ilic.cli.main import main
from ilic.experiments.experiment_file import bundled_experiment
from ilic.io.history import History
from ilic.io.logs import read_feedforward
from ilic.learner import LearnerState

TRIALS = 15


@pytest.mark.parametrize("name", ["tt3000", "panda_table"])
def test_run_and_the_rigs_loop_give_the_same_feedforward(name, tmp_path, capsys) -> None:
    out = tmp_path / "run"
    assert main(["run", name, "--trials", str(TRIALS), "--out", str(out), "--no-figures",
                 "--no-viewer", "--no-progress", "--json"]) == 0  # fmt: skip
    capsys.readouterr()
    history = History.load(out / "history")
    state = tmp_path / "learner.npz"
    assert main(["learn-init", "--from", name, "--out", str(state)]) == 0
    capsys.readouterr()
    feedforward = None
    for k in range(TRIALS):
        log = tmp_path / f"trial{k}.csv"
        command = ["simulate", name, "--trial", str(k), "--log-out", str(log)]
        assert main(command + ([] if feedforward is None else ["--feedforward", feedforward])) == 0
        feedforward = str(tmp_path / f"m{k + 1}.csv")
        assert main(["learn-step", "--log", str(log), "--state", str(state), "--out",
                     feedforward, "--json"]) == 0  # fmt: skip
        capsys.readouterr()
        if k + 1 < TRIALS:
            _, m = read_feedforward(feedforward, history.metadata["joint_names"])
            np.testing.assert_array_equal(m, history[k + 1].m)
    learned = LearnerState.load(state)
    reviews = history.metadata["learning"]
    assert learned.norms["rms_w"] == [review["rms_w"] for review in reviews]
    assert [s["stiffness"] for s in learned.norms["surface"]] == [
        review["surface"]["stiffness"] for review in reviews]  # fmt: skip


def test_options_beside_from_override_the_files_and_say_so(tmp_path, capsys) -> None:
    state = tmp_path / "learner.npz"
    assert main(["learn-init", "--from", "panda_table", "--cutoff", "20", "--contact-threshold",
                 "2", "--no-safeguard", "--out", str(state)]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    assert "note: --cutoff 20.0 overrides the file's cutoff_hz (250.0)" in printed
    assert "note: --contact-threshold 2.0 overrides the file's contact_threshold (0.0)" in printed
    assert "note: --no-safeguard overrides the file's safeguard" in printed
    learner = LearnerState.load(state).learner
    assert learner.measurement.cutoff_hz == 20.0 and not learner.safeguard.enabled


def test_environment_is_the_prior_of_the_identification(tmp_path, capsys) -> None:
    state = tmp_path / "learner.npz"
    assert main(["learn-init", "--Mm", "50,40,40", "--Cm", "200,200,200", "--Km",
                 "800,1000,1000", "--inversion", "0.5", "--Kp", "16000,2191,444", "--Kv",
                 "1386,139,28", "--environment", "plane:joint1:-0.02:3000",
                 "--out", str(state)]) == 0  # fmt: skip
    assert "--environment: the identification starts from its plane (k 3000 N/m)" in (
        capsys.readouterr().out)  # fmt: skip
    identification = LearnerState.load(state).learner.identification
    assert identification.mode == "estimate" and identification.stiffness == 3000.0
    assert np.array_equal(identification.normal, [1.0, 0.0, 0.0])


def test_learn_step_and_status_show_the_surface_and_the_safeguard(tmp_path, capsys) -> None:
    state = tmp_path / "learner.npz"
    assert main(["learn-init", "--from", "tt3000", "--out", str(state)]) == 0
    log = tmp_path / "trial0.csv"
    assert main(["simulate", "tt3000", "--log-out", str(log)]) == 0
    capsys.readouterr()
    assert main(["learn-step", "--log", str(log), "--state", str(state), "--out",
                 str(tmp_path / "m1.csv")]) == 0  # fmt: skip
    printed = capsys.readouterr().out
    assert "RMS ŵ joint1" in printed and "peak |F|" in printed
    assert "surface: k 3000 N/m along (1, 0, 0), identified from 2494 samples" in printed
    assert main(["learn-status", str(state)]) == 0
    table = capsys.readouterr().out
    assert "RMS ŵ joint1" in table and "k̂ [N/m]" in table and "identified" in table
    assert main(["learn-status", str(state), "--json"]) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["surface"][0]["source"] == "identified"
    assert status["safeguard"] == [None] and status["rate"] == [1.0]


@pytest.mark.parametrize(
    "options, message",
    [
        (["--contact-normal", "0,0,0"], "contact normal must be a vector of non-zero length"),
        (["--contact-stiffness", "-5"], "contact stiffness must be > 0 N/m"),
        (["--contact-stiffness", "soft"], "contact stiffness must be a stiffness [N/m], "
                                          "'estimate' or 'none', got 'soft'"),
        (["--contact-normal", "0,1,0"], "contact normal has components on joint2, which are not "
                                        "translations [m]"),
        (["--law", "norm_optimal"], None),  # with --from: fine
    ],
)  # fmt: skip
def test_bad_contact_settings_are_one_line(options, message, tmp_path, capsys) -> None:
    status = main(["learn-init", "--from", "tt3000", *options, "--out",
                   str(tmp_path / "s.npz")])  # fmt: skip
    error = capsys.readouterr().err
    if message is None:
        assert status == 0
        return
    assert status == 2 and len(error.strip().splitlines()) == 1 and message in error


def experiment_text(law: str) -> str:
    text = bundled_experiment("tt3000").read_text()
    start = text.index("[law]")
    end = text.index("[trial]")
    return text[:start] + law + "\n\n" + text[end:]


@pytest.mark.parametrize(
    "law, message",
    [
        ('[law]\nkind = "norm_optimal"\nerror_weight = [1.0, -1.0, 1.0]',
         "law: error_weight (Q) must be positive semi-definite, its smallest eigenvalue is -1"),
        ('[law]\nkind = "norm_optimal"\nchange_weight = [1.0, 0.0, 1.0]',
         "law: change_weight (R) must be positive definite, its smallest eigenvalue is 0"),
        ('[law]\nkind = "pd"\ngamma = 0.5', "kind 'pd' (the PD loop alone) learns nothing"),
        ('[law]\nkind = "plant_inversion"\nerror_weight = 1.0',
         "law.error_weight is not a setting of kind 'plant_inversion'"),
    ],
)  # fmt: skip
def test_bad_law_settings_in_a_file_are_one_line(law, message, tmp_path, capsys) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(experiment_text(law))
    status = main(["run", str(path), "--trials", "1", "--out", str(tmp_path / "o"),
                   "--no-figures", "--no-viewer", "--no-progress"])  # fmt: skip
    error = capsys.readouterr().err
    assert status == 2 and len(error.strip().splitlines()) == 1, error
    assert message in error


@pytest.mark.parametrize("kind", ["norm_optimal", "tracking", "pd"])
def test_every_law_runs_from_an_experiment_file(kind, tmp_path, capsys) -> None:
    path = tmp_path / f"{kind}.toml"
    path.write_text(experiment_text(f'[law]\nkind = "{kind}"').replace(
        "[trial]", "[trial]\nsamples = 600"))  # fmt: skip
    assert main(["run", str(path), "--trials", "3", "--out", str(tmp_path / "o"), "--no-figures",
                 "--no-viewer", "--no-progress", "--json"]) == 0  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    history = History.load(Path(tmp_path / "o" / "history"))
    assert history.metadata["law"]["kind"] == ("pd_only" if kind == "pd" else kind)
    assert len(history) == 3 and summary

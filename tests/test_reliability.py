"""What the toolkit promises next to a robot, case by case: bad input gets exit 2 and one
line on stderr (never a traceback), a bug exit 3 with one line and a traceback file, an
output is never one of the inputs and input files are never changed (their sha256 is
checked around every case), a run stopped by SIGINT, SIGTERM or SIGHUP keeps exactly the
trials it reported finished, and the API refuses wrong types, non-finite values and sizes
beyond the memory budget with an IlicError that names the field."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from signal_support import default_signals
from small_inputs import FS, GAINS, sha256_of, write_small_inputs

import ilic
from ilic.analysis.design import gravity_gains
from ilic.cli.main import main
from ilic.errors import BudgetError, HistoryError, IlicError, InputError, Interrupted, LockError
from ilic.experiments.compare import compare
from ilic.experiments.contact import contact_task, waypoint_path
from ilic.experiments.experiment import Experiment
from ilic.experiments.experiment_file import bundled_experiment
from ilic.experiments.source import load_source
from ilic.io import strict_json
from ilic.io.files import exclusive_lock, remove_stale_temporaries, write_atomically
from ilic.io.history import History
from ilic.io.logs import TrialLog
from ilic.laws.measurement import Measurement


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    """Inputs of every kind: a trajectory CSV, a URDF, histories (directory and .npz), a
    learner state made from that URDF, and a trial log on its grid."""
    folder = tmp_path_factory.mktemp("inputs")
    write_small_inputs(folder)
    (folder / "o" / "history").mkdir(parents=True)
    shutil.copy(bundled_experiment("tt3000"), folder / "o" / "history" / "exp.toml")
    return folder


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def copy_inputs(files: Path, tmp_path: Path) -> Path:
    folder = tmp_path / "in"
    shutil.copytree(files, folder, symlinks=True)
    return folder


# -- the table: (case, argv with {D} for the inputs' folder, exit code, start of stderr) ------
def gains_command(name: str, *extra: str) -> list[str]:
    return [name, "--trajectory", "{D}/t.csv", "--fs", FS, *GAINS, *extra]


CHECK = gains_command("check-gains", "--L", "0.5,0.1,0.05")
INIT = gains_command("learn-init", "--L", "0.5,0.1,0.05", "--cutoff", "10")
STEP = ["learn-step", "--log", "{D}/log.csv", "--state", "{D}/s.npz"]

CASES = [
    # no output may be an input: the same path, a symlink, "..", a hard link, nested
    ("profile is the trajectory", [*CHECK, "--profile", "{D}/t.csv"], 2,
     "error: --profile {D}/t.csv is the input --trajectory {D}/t.csv: an output never replaces"),
    ("profile is the history", [*gains_command("check-gains", "--L", "0.5,0.1,0.05")[:1],
     "--trajectory", "{D}/h.npz", "--fs", FS, *GAINS, "--L", "0.5", "--profile", "{D}/h.npz"], 2,
     "error: --profile {D}/h.npz is the input --trajectory {D}/h.npz"),
    ("profile through a symlink", [*CHECK, "--profile", "{D}/link.csv"], 2,
     "error: --profile {D}/link.csv is the input --trajectory {D}/t.csv"),
    ("profile through ..", [*CHECK, "--profile", "{D}/hdir/../t.csv"], 2,
     "error: --profile {D}/hdir/../t.csv is the input --trajectory {D}/t.csv"),
    ("profile is a hard link", [*CHECK, "--profile", "{D}/hard.csv"], 2,
     "error: --profile {D}/hard.csv is the input --trajectory {D}/t.csv"),
    ("profile inside a history input", [CHECK[0], "--trajectory", "{D}/hdir", "--fs", FS,
     *GAINS, "--L", "0.5", "--profile", "{D}/hdir/p.csv"], 2,
     "error: --profile {D}/hdir/p.csv overlaps the input --trajectory {D}/hdir"),
    ("learn-step out is the log", [*STEP, "--out", "{D}/log.csv"], 2,
     "error: --out {D}/log.csv is the input --log {D}/log.csv"),
    ("simulate log is the experiment", ["simulate", "{D}/exp.toml", "--log-out",
     "{D}/exp.toml"], 2, "error: --log-out {D}/exp.toml is the input EXPERIMENT {D}/exp.toml"),
    ("simulate log is the feedforward", ["simulate", "{D}/exp.toml", "--feedforward",
     "{D}/log.csv", "--log-out", "{D}/log.csv"], 2,
     "error: --log-out {D}/log.csv is the input --feedforward {D}/log.csv"),
    ("export onto the history", ["export", "{D}/h.npz", "--out", "{D}/h"], 2,
     "error: --out's .npz {D}/h.npz is the input HISTORY {D}/h.npz"),
    ("export into a history directory", ["export", "{D}/hdir", "--out", "{D}/hdir/m"], 2,
     "error: --out's .csv {D}/hdir/m.csv overlaps the input HISTORY {D}/hdir"),
    ("run's history holds the experiment", ["run", "{D}/o/history/exp.toml", "--out", "{D}/o"],
     2, "error: --out's history {D}/o/history overlaps the input EXPERIMENT "
     "{D}/o/history/exp.toml"),
    ("learn-init out is the --from file", ["learn-init", "--from", "{D}/exp.toml", "--out",
     "{D}/exp.toml", "--force"], 2, "error: --out {D}/exp.toml is the input --from {D}/exp.toml"),
    ("learn-step out is the state", [*STEP, "--out", "{D}/s.npz"], 2,
     "error: --out {D}/s.npz is the input --state {D}/s.npz"),
    ("learn-step out is the state's robot", [*STEP, "--out", "{D}/arm.urdf"], 2,
     "error: --out {D}/arm.urdf is the input the state's robot {D}/arm.urdf"),
    ("learn-init out is the trajectory", [*INIT, "--out", "{D}/t.csv"], 2,
     "error: --out {D}/t.csv is the input --trajectory {D}/t.csv"),
    ("learn-init out is the robot", [*INIT, "--robot", "{D}/arm.urdf", "--out", "{D}/arm.urdf"],
     2, "error: --out {D}/arm.urdf is the input --robot {D}/arm.urdf"),
    # outputs that cannot be written
    ("profile under a file", [*CHECK, "--profile", "{D}/t.csv/p.csv"], 2,
     "error: --profile {D}/t.csv/p.csv overlaps the input --trajectory {D}/t.csv"),
    ("profile under another file", [*CHECK, "--profile", "{D}/log.csv/p.csv"], 2,
     "error: cannot write --profile {D}/log.csv/p.csv: {D}/log.csv is not a directory"),
    ("profile is an existing folder", [*CHECK, "--profile", "{D}/empty"], 2,
     "error: cannot write --profile {D}/empty: it is a directory"),
    ("reproduce into a file", ["reproduce", "tt3000", "--trials", "1", "--out", "{D}/t.csv"], 2,
     "error: cannot write --out's trials.html {D}/t.csv/trials.html: {D}/t.csv is not a dir"),
    ("reproduce history is a file", ["reproduce", "tt3000", "--trials", "1", "--out",
     "{D}/flat"], 2, "error: cannot save a history to {D}/flat/history: it is a file"),
    # damaged or odd inputs
    ("trajectory not UTF-8", [*gains_command("check-gains", "--L", "0.5")[:1], "--trajectory",
     "{D}/binary.csv", "--fs", FS, *GAINS, "--L", "0.5"], 2,
     "error: {D}/binary.csv is not a text (UTF-8) CSV file: byte 0 is 0xff"),
    ("log not UTF-8", [*STEP[:2], "{D}/binary.csv", *STEP[3:], "--out", "{D}/m.csv"], 2,
     "error: {D}/binary.csv is not a text (UTF-8) CSV file: byte 0 is 0xff"),
    ("log starts at 100 s", [*STEP[:2], "{D}/late.csv", *STEP[3:], "--out", "{D}/m.csv"], 2,
     "error: log time starts at 100 s, the learner's grid at 0 s"),
    ("log q = 1e300", [*STEP[:2], "{D}/huge.csv", *STEP[3:], "--out", "{D}/m.csv"], 2,
     "error: {D}/huge.csv, line 2: q_joint1 = 1e+300 is far outside joint1's range"),
    ("state with NaN feedforward", [*STEP[:4], "{D}/nan_state.npz", "--out", "{D}/m.csv"], 2,
     "error: {D}/nan_state.npz is a damaged learner state: feedforward is not finite"),
    ("state without urdf", [*STEP[:4], "{D}/no_urdf.npz", "--out", "{D}/m.csv"], 2,
     "error: {D}/no_urdf.npz is a damaged learner state: 'urdf' is missing or wrong"),
    ("state without norms", [*STEP[:4], "{D}/no_norms.npz", "--out", "{D}/m.csv"], 2,
     "error: {D}/no_norms.npz is a damaged learner state: 'norms' is missing or wrong"),
    ("state without law", [*STEP[:4], "{D}/no_law.npz", "--out", "{D}/m.csv"], 2,
     "error: {D}/no_law.npz is a damaged learner state: 'law' is missing or wrong"),
    ("state without time", [*STEP[:4], "{D}/no_time.npz", "--out", "{D}/m.csv"], 2,
     "error: {D}/no_time.npz is a damaged learner state: no increasing time"),
    ("state without x_ref", [*STEP[:4], "{D}/no_x_ref.npz", "--out", "{D}/m.csv"], 2,
     "error: {D}/no_x_ref.npz is a damaged learner state: x_ref has shape None"),
    ("state with a short feedforward", [*STEP[:4], "{D}/short_m.npz", "--out", "{D}/m.csv"], 2,
     "error: {D}/short_m.npz is a damaged learner state: feedforward has shape (10, 3), not"),
    ("history.json is a list", [CHECK[0], "--trajectory", "{D}/list_history", "--fs", FS,
     *GAINS, "--L", "0.5"], 2,
     "error: {D}/list_history/history.json is damaged: it holds a list, not an object"),
    ("history.json lacks its trials", [CHECK[0], "--trajectory", "{D}/no_trials", "--fs", FS,
     *GAINS, "--L", "0.5"], 2,
     "error: {D}/no_trials/history.json is damaged: 'trials' missing or not a int"),
    ("history metadata.json is a list", [CHECK[0], "--trajectory", "{D}/list_meta.npz", "--fs",
     FS, *GAINS, "--L", "0.5"], 2,
     "error: {D}/list_meta.npz is not a valid ilic history: its metadata.json holds a list"),
    ("a history is no learner state", ["learn-status", "{D}/h.npz"], 2,
     "error: {D}/h.npz is not a valid learner state: no state.json inside"),
    ("npz trial count beyond its arrays", [CHECK[0], "--trajectory", "{D}/overcount.npz",
     "--trial", "1", "--fs", FS, *GAINS, "--L", "0.5"], 2,
     "error: {D}/overcount.npz is damaged: trials/q has shape (2, 60, 3), not 5 trials"),
    ("history trial file missing", [CHECK[0], "--trajectory", "{D}/lost_trial", "--fs", FS,
     *GAINS, "--L", "0.5"], 2, "error: {D}/lost_trial is truncated: it names 2 trials, trial 1"),
    # numbers out of range
    ("--fs 1e-9", [*CHECK[:3], "--fs", "1e-9", *GAINS, "--L", "0.5"], 2,
     "error: samples must be >= 8 (a trial), got 1"),
    ("--fs 1e9 on the paper's trajectory", ["check-gains", "--fs", "1e9", *GAINS, "--L", "0.5"],
     2, "error: sampling_rate must be <= 100000 Hz (a robot controller's rate), got 1e+09"),
    ("--fs 1e7 beyond the budget", [*CHECK[:3], "--fs", "1e5", *GAINS, "--L", "0.5"], 0, ""),
    ("a trajectory ending at 1e7 s", [*CHECK[:2], "{D}/long.csv", "--fs", "1000", *GAINS,
     "--L", "0.5"], 2, "error: a trial of 10000000001 samples x 3 joints would need about"),
    ("--q-order 1000", [*CHECK, "--q-cutoff", "5", "--q-order", "1000"], 2,
     "error: order must be <= 20, got 1000"),
    ("--Kp ''", [*CHECK, "--Kp", "", "--Kv", "1"], 2, "error: --Kp: empty matrix"),
    ("plane:--joint1", [*CHECK, "--environment", "plane:--joint1:-0.02:3000"], 2,
     "error: environment: unknown axis '-joint1'; axes: joint1, joint2, joint3"),
    ("--trials 1e9", ["reproduce", "tt3000", "--trials", "1000000000", "--out", "{D}/r"], 2,
     "error: 1000000000 trials of 3600 samples x 3 joints would need about 1224 TB, above the"),
    ("learn-init --fs 1e5 beyond the budget", [*INIT[:3], "--fs", "1e5", *INIT[5:], "--out",
     "{D}/big.npz"], 0, ""),
    ("usage", ["check-gains", "--nonsense"], 2,
     "error: ilic: unrecognized arguments: --nonsense"),
    ("--fs inf with a trajectory file", [*CHECK[:3], "--fs", "inf", *GAINS, "--L", "0.5"], 2,
     "error: sampling_rate must be finite, got inf"),
    ("--fs nan with a trajectory file", [*CHECK[:3], "--fs", "nan", *GAINS, "--L", "0.5"], 2,
     "error: sampling_rate must be finite, got nan"),
    ("a trajectory ending at 1e308 s", [*CHECK[:2], "{D}/endless.csv", "--fs", FS, *GAINS,
     "--L", "0.5"], 2, "error: a trial of 1e+308 s at 100 Hz has more samples than any memory"),
    ("a trajectory at 1e300 m", [*CHECK[:2], "{D}/huge_q.csv", "--fs", FS, *GAINS, "--L",
     "0.5"], 2, "error: {D}/huge_q.csv, line 3: joint1 = 1e+300 is far outside joint1's range"),
    ("a trajectory starting at 5 s", [*CHECK[:2], "{D}/t5.csv", "--fs", FS, *GAINS, "--L",
     "0.5"], 2, "error: {D}/t5.csv, line 2: time must start at 0 s (the trial's first sample), "
     "got 5 s"),
    ("--Kp 1e308", [*CHECK, "--Kp", "1e308", "--Kv", "1e308"], 2, "error: --Kp: 1e+308 is "
     "beyond ±1e+15, where the trial's arithmetic overflows"),
    ("--Kp 1e14", [*CHECK, "--Kp", "1e14", "--Kv", "1e14"], 2, "error: the monotonic "
     "check's loop I + P(jω) Q L is not finite at"),
    ("--q-cutoff 1e-300", [*CHECK, "--q-cutoff", "1e-300"], 2,
     "error: --q-cutoff must be at least 0.1 cycle per trial, 0.1667 Hz, got 1e-300"),
    ("compare --q-cutoff 1e-300", ["compare", "tt3000", "--laws", "eq16", "--trials", "2",
     "--q-cutoff", "1e-300", "--out", "{D}/c"], 2,
     "error: q_cutoff_hz must be at least 0.1 cycle per trial, 0.006778 Hz, got 1e-300"),
    ("experiment: nan in a key its design does not read", ["simulate", "{D}/nan_at.toml",
     "--log-out", "{D}/l.csv"], 2, "error: {D}/nan_at.toml, line 29: gains.at must be finite, "
     "got nan"),
    ("experiment: inf in a list", ["simulate", "{D}/inf_kp.toml", "--log-out", "{D}/l.csv"], 2,
     "error: {D}/inf_kp.toml, line 31: gains.kp must be finite, got inf"),
    ("experiment: natural_frequency 1e308", ["simulate", "{D}/omega.toml", "--log-out",
     "{D}/l.csv"], 2, "error: {D}/omega.toml, line 24: target.natural_frequency: 1e+308 is "
     "beyond ±1e+15"),
    ("experiment: a reference ending at 1e308 s", ["simulate", "{D}/endless.toml",
     "--log-out", "{D}/l.csv"], 2, "error: {D}/endless.toml, line 45: trial: a trial of 1e+308 s"),
    ("export --rate 1e9", ["export", "{D}/h.npz", "--rate", "1e9", "--out", "{D}/m"], 2,
     "error: rate must be <= 100000 Hz (a robot controller's rate), got 1e+09"),
    ("an experiment file as a history", ["export", "{D}/exp.toml", "--out", "{D}/m"], 2,
     "error: {D}/exp.toml is not a valid ilic history: not an .npz archive"),
    ("experiment not UTF-8", ["simulate", "{D}/binary.csv", "--log-out", "{D}/l.csv"], 2,
     "error: {D}/binary.csv is not a text (UTF-8) experiment file: byte 0 is 0xff"),
    ("experiment's URDF is a directory", ["simulate", "{D}/urdf_dir.toml", "--log-out",
     "{D}/l.csv"], 2, "error: {D}/urdf_dir.toml, line 13: robot: URDF path is not a file: "
     "{D}/empty"),
    ("a feedforward whose time goes back", ["simulate", "{D}/exp.toml", "--feedforward",
     "{D}/back.csv", "--log-out", "{D}/l.csv"], 2,
     "error: {D}/back.csv, line 5: time must increase, got t = 0.01 s after 0.02 s"),
    ("run on a history directory", ["run", "{D}/hdir", "--trials", "1", "--out", "{D}/r"], 2,
     "error: {D}/hdir is a directory, not an experiment file (.toml)"),
    ("experiment: trials 0", ["simulate", "{D}/no_trials.toml", "--log-out", "{D}/l.csv"], 2,
     "error: {D}/no_trials.toml, line 7: trials: trials must be an integer >= 1, got 0"),
]  # fmt: skip


def damaged_inputs(folder: Path) -> None:
    """The damaged and odd files the table's cases read."""
    (folder / "link.csv").symlink_to(folder / "t.csv")
    os.link(folder / "t.csv", folder / "hard.csv")
    (folder / "empty").mkdir()
    (folder / "flat").mkdir()
    (folder / "flat" / "history").write_text("a file where the history directory goes")
    (folder / "binary.csv").write_bytes(b"\xff\xfe\x00time,q\n")
    lines = (folder / "log.csv").read_text().splitlines()
    late = [lines[0]] + [",".join([repr(float(r.split(",")[0]) + 100.0), *r.split(",")[1:]])
                         for r in lines[1:]]  # fmt: skip
    (folder / "late.csv").write_text("\n".join(late) + "\n")
    huge = [lines[0]] + [",".join([r.split(",")[0], "1e300", *r.split(",")[2:]]) for r in lines[1:]]
    (folder / "huge.csv").write_text("\n".join(huge) + "\n")
    long_rows = [f"{float(t)!r},0,2.017,1.885" for t in np.linspace(0.0, 1e7, 8)]
    (folder / "long.csv").write_text("time,joint1,joint2,joint3\n" + "\n".join(long_rows) + "\n")
    rows = (folder / "t.csv").read_text().splitlines()
    (folder / "endless.csv").write_text("\n".join([*rows[:8], "1e308,0,2.017,1.885"]) + "\n")
    far = [rows[0], rows[1], "0.01,1e300,2.017,1.885", *rows[3:]]
    (folder / "huge_q.csv").write_text("\n".join(far) + "\n")
    later = [",".join([repr(float(r.split(",")[0]) + 5.0), *r.split(",")[1:]]) for r in rows[1:]]
    (folder / "t5.csv").write_text("\n".join([rows[0], *later]) + "\n")
    back = ["0.0,0,0,0", "0.01,0,0,0", "0.02,0,0,0", "0.01,0,0,0"]
    (folder / "back.csv").write_text("time,m_joint1,m_joint2,m_joint3\n" + "\n".join(back) + "\n")
    tt3000 = bundled_experiment("tt3000").read_text()
    for name, old, new in (
        ("nan_at.toml", 'design = "given"', 'design = "given"\nat = nan'),
        ("inf_kp.toml", "kp = [16000.0,", "kp = [inf,"),
        ("omega.toml", "damping = [200.0, 200.0, 200.0]   # C_m [N s/m, N m s/rad]\n"
         "stiffness = [800.0, 1000.0, 1000.0]  # K_m [N/m, N m/rad]",
         "natural_frequency = 1e308\ndamping_ratio = 0.9"),
        ("endless.toml", 'kind = "paper"                    # eq. 61, T = 3600 / f_s',
         f'kind = "csv"\nfile = "{folder / "endless.csv"}"'),
        ("no_trials.toml", "trials = 25", "trials = 0"),
        ("urdf_dir.toml", 'name = "tt3000"\n\n[task]', f'urdf = "{folder / "empty"}"\n\n[task]'),
    ):  # fmt: skip
        assert old in tt3000, name
        (folder / name).write_text(tt3000.replace(old, new))
    with np.load(folder / "s.npz") as archive:
        state = {k: archive[k] for k in archive.files}
    info = json.loads(state["state.json"].tobytes())

    def state_file(name: str, arrays: dict, document: dict) -> None:
        arrays = {**arrays, "state.json": np.frombuffer(json.dumps(document).encode(), np.uint8)}
        np.savez(folder / name, **arrays)

    state_file("nan_state.npz", {**state, "feedforward": np.full_like(state["feedforward"],
                                                                      np.nan)}, info)  # fmt: skip
    for key in ("urdf", "norms", "law"):
        state_file(f"no_{key}.npz", state, {k: v for k, v in info.items() if k != key})
    for key in ("time", "x_ref"):
        state_file(f"no_{key}.npz", {k: v for k, v in state.items() if k != key}, info)
    state_file("short_m.npz", {**state, "feedforward": state["feedforward"][:10]}, info)
    for name, change in (("list_history", lambda d: [d]), ("no_trials", lambda d: {
            k: v for k, v in d.items() if k != "trials"})):  # fmt: skip
        shutil.copytree(folder / "hdir", folder / name)
        document = json.loads((folder / name / "history.json").read_text())
        (folder / name / "history.json").write_text(json.dumps(change(document)))
    shutil.copytree(folder / "hdir", folder / "lost_trial")
    next((folder / "lost_trial").glob("trial-000001-*.zip")).unlink()
    with np.load(folder / "h.npz") as archive:
        single = {k: archive[k] for k in archive.files}
    meta = json.loads(single["metadata.json"].tobytes())
    np.savez(folder / "list_meta.npz", **{**single, "metadata.json": np.frombuffer(
        json.dumps([meta]).encode(), np.uint8)})  # fmt: skip
    np.savez(folder / "overcount.npz", **{**single, "metadata.json": np.frombuffer(
        json.dumps({**meta, "trials": 5}).encode(), np.uint8)})  # fmt: skip


@pytest.fixture(scope="module")
def table_inputs(files, tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("table") / "in"
    shutil.copytree(files, folder)
    (folder / "s.npz").unlink()  # a state of its own, whose robot is this folder's arm.urdf
    assert main([*[a.replace("{D}", str(folder)) for a in INIT], "--robot",
                 str(folder / "arm.urdf"), "--out", str(folder / "s.npz")]) == 0  # fmt: skip
    damaged_inputs(folder)
    return folder


@pytest.mark.parametrize(("case", "argv", "code", "message"), CASES, ids=[c[0] for c in CASES])
def test_cli_case(case, argv, code, message, table_inputs, capsys, monkeypatch) -> None:
    """Each case: its exit code, at most one line on stderr (the expected one, never a
    traceback), and every input file's sha256 unchanged."""
    folder = table_inputs
    if "budget" in case:
        monkeypatch.setenv("ILIC_MEMORY_BUDGET", "1M")
        code, message = 2, "error: a trial of "
    before = sha256_of(folder)
    filled = [a.replace("{D}", str(folder)) for a in argv]
    status, _, err = run_cli(filled, capsys)
    lines = [line for line in err.splitlines() if not line.startswith("warning: ")]
    assert "Traceback" not in err
    assert status == code, (case, err)
    if message:
        assert len(lines) == 1 and lines[0].startswith(message.replace("{D}", str(folder))), err
    assert sha256_of(folder) == before | {
        k: v for k, v in sha256_of(folder).items() if k not in before
    }  # inputs unchanged; new files only where a case may write (its outputs)


def test_every_json_output_is_standard_json(files, capsys, tmp_path) -> None:
    """--json prints standard JSON: the monotonic check's "slowest learned factor" is
    infinite here, and comes out as null (never Infinity or NaN)."""
    argv = ["check-gains", "--trajectory", str(files / "t.csv"), "--fs", FS, *GAINS,
            "--Kp", "16000,400,200", "--Kv", "1600,40,20", "--L", "0.5,0.1,0.05",
            "--q-cutoff", "1", "--json"]  # fmt: skip
    status, out, _ = run_cli(argv, capsys)
    assert status in (0, 1)
    strict_json.loads(out)  # raises on NaN / Infinity
    assert "Infinity" not in out and "NaN" not in out
    assert strict_json.dumps({"a": float("inf"), "b": [np.nan, np.float32(1.5)]}) == (
        '{"a": null, "b": [null, 1.5]}'
    )
    with pytest.raises(ValueError, match="NaN is not standard JSON"):
        strict_json.loads('{"a": NaN}')
    for command in (["robot-info", "tt3000"], ["learn-status", str(files / "s.npz")]):
        status, out, _ = run_cli([*command, "--json"], capsys)
        assert status == 0 and isinstance(strict_json.loads(out), dict)


def test_a_bug_exits_3_with_one_line_and_a_traceback_file(capsys, monkeypatch) -> None:
    from ilic.cli import robot_info

    def broken(args):
        return 1 / 0

    monkeypatch.setattr(robot_info, "run", broken)
    status, _, err = run_cli(["robot-info", "tt3000"], capsys)
    assert status == 3 and err.count("\n") == 1 and "Traceback" not in err
    match = re.fullmatch(r"error: internal error, a bug in ilic: ZeroDivisionError: division by "
                         r"zero \(traceback in (\S+)\)\n", err)  # fmt: skip
    assert match, err
    written = Path(match.group(1)).read_text()
    assert "Traceback (most recent call last)" in written and "1 / 0" in written
    Path(match.group(1)).unlink()


def test_help_documents_the_exit_codes(capsys) -> None:
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for text in ("0    ok", "1    a check fails", "2    bad input", "3    a bug in ilic",
                 "130  stopped by SIGINT", "143 by SIGTERM", "129 by SIGHUP",
                 "ILIC_MEMORY_BUDGET"):  # fmt: skip
        assert text in out


def test_version_names_the_trial_loop(capsys) -> None:
    from ilic.sim.compiled import UNAVAILABLE

    assert main(["--version"]) == 0
    out = capsys.readouterr().out
    loop = "compiled trial loop" if UNAVAILABLE is None else "reference trial loop ("
    assert out.startswith(f"ilic {ilic.__version__}, {loop}")
    assert main(["robot-info", "tt3000"]) == 0
    assert "trial loop: " + ("compiled" if UNAVAILABLE is None else "reference") in (
        capsys.readouterr().out
    )


# -- the learner state's lock, and consistent writes ----------------------------------------
def test_learn_step_holds_the_state_lock(files, tmp_path, capsys) -> None:
    folder = copy_inputs(files, tmp_path)
    state, out = folder / "s.npz", folder / "m.csv"
    before = sha256_of(folder)
    with exclusive_lock(state, "learner state"):  # another step is running
        status, _, err = run_cli(["learn-step", "--log", str(folder / "log.csv"), "--state",
                                  str(state), "--out", str(out)], capsys)  # fmt: skip
    assert status == 2 and err == (
        f"error: learner state {state} is in use by another process (it holds {state}.lock); "
        "run one step at a time\n"
    )
    assert sha256_of(folder) == before | {"s.npz.lock": sha256_of(folder)["s.npz.lock"]}
    assert not out.exists()
    with exclusive_lock(state, "learner state"):  # learn-init --force waits for no step
        init = [a.replace("{D}", str(folder)) for a in INIT]
        status, _, err = run_cli([*init, "--robot", str(folder / "arm.urdf"), "--out",
                                  str(state), "--force"], capsys)  # fmt: skip
    assert status == 2 and err.startswith(f"error: learner state {state} is in use by another")
    assert sha256_of(folder)["s.npz"] == before["s.npz"]
    status, _, err = run_cli(["learn-step", "--log", str(folder / "log.csv"), "--state",
                              str(state), "--out", str(out)], capsys)  # fmt: skip
    assert status == 0 and out.is_file()
    assert ilic.learner.LearnerState.load(state).trials == 1
    with pytest.raises(LockError), exclusive_lock(state, "x"), exclusive_lock(state, "x"):
        pass


def test_two_steps_at_once_never_lose_an_update(files, tmp_path) -> None:
    """Two learn-step processes on one state at once: one updates it, the other is refused
    (exit 2), or they run one after the other: the state counts every exit 0."""
    folder = copy_inputs(files, tmp_path)
    command = [sys.executable, "-m", "ilic.cli", "learn-step", "--log", str(folder / "log.csv"),
               "--state", str(folder / "s.npz")]  # fmt: skip
    runs = [subprocess.Popen([*command, "--out", str(folder / f"m{i}.csv")],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for i in range(2)]  # fmt: skip
    outcomes = [(p.wait(timeout=120), p.stderr.read()) for p in runs]
    assert all(code in (0, 2) for code, _ in outcomes), outcomes
    for code, err in outcomes:
        if code == 2:
            assert "is in use by another process" in err and err.count("\n") == 1
    done = sum(code == 0 for code, _ in outcomes)
    assert done >= 1 and ilic.learner.LearnerState.load(folder / "s.npz").trials == done


def test_a_failed_feedforward_write_leaves_the_state_as_it_was(files, tmp_path, capsys) -> None:
    folder = copy_inputs(files, tmp_path)
    before = sha256_of(folder)
    (folder / "taken").mkdir()  # the feedforward's path is a directory: the write fails
    argv = ["learn-step", "--log", str(folder / "log.csv"), "--state", str(folder / "s.npz")]
    status, _, err = run_cli([*argv, "--out", str(folder / "taken")], capsys)
    assert status == 2 and err == f"error: cannot write --out {folder}/taken: it is a directory\n"
    assert sha256_of(folder) == before


def test_nan_never_reaches_the_rig(tmp_path) -> None:
    from ilic.io.logs import write_feedforward

    m = np.zeros((4, 3))
    m[2, 1] = np.nan
    with pytest.raises(InputError, match=r"refusing to write .*m\.csv: m_joint2 is nan at line 4"):
        write_feedforward(tmp_path / "m.csv", np.arange(4.0), m, ["joint1", "joint2", "joint3"])
    assert not (tmp_path / "m.csv").exists()


# -- atomic writes and stale temporary files --------------------------------------------------
def test_stale_temporary_files_are_removed(tmp_path) -> None:
    target = tmp_path / "history.json"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()  # fmt: skip
    stale = tmp_path / f".history.json.{dead}.0123abcd.ilic-tmp"
    live = tmp_path / f".history.json.{os.getppid()}.0123abcd.ilic-tmp"  # our parent runs
    legacy = tmp_path / "history.jsonab12cd34.tmp"
    other = tmp_path / "notes.tmp"
    for path in (stale, live, legacy, other):
        path.write_text("partial")
    os.utime(legacy, (time.time() - 7200, time.time() - 7200))
    write_atomically(target, lambda stream: stream.write(b"{}"))
    assert target.read_text() == "{}"
    assert not stale.exists() and not legacy.exists()
    assert live.exists() and other.exists()  # a running writer's, and not ours
    assert remove_stale_temporaries(target) == []


def test_sigkill_during_saves_leaves_a_readable_history(files, tmp_path) -> None:
    """A process killed outright while it saves a history over and over: the history loads
    (as after some whole save), and the next save leaves no temporary file behind."""
    target = tmp_path / "h"
    script = textwrap.dedent(f"""
        import sys
        from ilic.io.history import History
        source = History.load({str(files / "hdir")!r})
        history = History(source.metadata, source.reference)
        print("ready", flush=True)
        k = 0
        while True:
            history.append(source.trials[k % 2])
            history.save({str(target)!r})
            k += 1
    """)
    process = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert process.stdout.readline() == "ready\n"
    deadline = time.time() + 60
    while not (target / "history.json").exists() and time.time() < deadline:
        time.sleep(0.01)
    time.sleep(0.3)
    process.kill()
    process.wait()
    loaded = History.load(target)
    assert len(loaded) >= 1
    np.testing.assert_array_equal(loaded.stacked("q")[0], History.load(files / "hdir")[0].q)
    loaded.save(target)
    leftovers = [p.name for p in target.iterdir() if p.name.endswith((".ilic-tmp", ".tmp"))]
    assert leftovers == []


# -- histories ------------------------------------------------------------------------------
def test_history_directory_round_trip_and_append(files, tmp_path) -> None:
    source = History.load(files / "h.npz")  # the single-file format (of earlier releases too)
    target = tmp_path / "h"
    history = History(source.metadata, source.reference)
    history.append(source[0])
    history.save(target)
    first = {p.name: p.stat().st_mtime_ns for p in target.iterdir()}
    history.append(source[1])
    history.save(target)
    after = {p.name: p.stat().st_mtime_ns for p in target.iterdir()}
    trial_0 = next(n for n in first if n.startswith("trial-000000-"))
    assert after[trial_0] == first[trial_0]  # appending does not rewrite earlier trials
    loaded = History.load(target)
    assert len(loaded) == 2 and loaded.metadata == source.metadata
    for name in ("q", "w", "m", "force", "contact", "x", "w_measured"):
        np.testing.assert_array_equal(loaded.stacked(name), source.stacked(name))
    # a continuation appends to the same directory
    loaded.append(source[0])
    loaded.save(target)
    assert len(History.load(target)) == 3
    # single precision: float32 trials, the last one exact
    history.save(tmp_path / "single", precision="single")
    single = History.load(tmp_path / "single")
    np.testing.assert_allclose(single[0].q, source[0].q, rtol=1e-7, atol=1e-30)
    np.testing.assert_array_equal(single[-1].w, source[-1].w)


def test_a_constant_sensor_reading_is_saved_exactly(files, tmp_path) -> None:
    """A force sensor with a constant bias and no contact reads one non-zero value
    throughout: the trial saves (one count of that value) and reads back bit for bit."""
    from dataclasses import replace

    source = History.load(files / "h.npz")
    history = History(source.metadata, source.reference)
    record = source[0]
    history.append(replace(record, force_measured=np.full_like(record.force, -1.0)))
    history.save(tmp_path / "h")
    saved = History.load(tmp_path / "h")[0].force_measured
    assert saved.tobytes() == history[0].force_measured.tobytes()


def test_a_failing_save_does_not_hide_the_error_behind_it(files, monkeypatch, tmp_path) -> None:
    """A bug while a trial is saved is raised as itself (exit 3 on the command line), not as
    the final save's complaint about the partial directory it left."""
    from ilic.io import history as history_module

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug in the trial writer")

    monkeypatch.setattr(history_module, "_write_trial_file", broken)
    source = History.load(files / "h.npz")
    robot = ilic.load_robot("tt3000")
    setup = ilic.Setup(robot, ilic.JointSpace(robot), ilic.TargetImpedance(
        [50.0, 40.0, 40.0], [200.0] * 3, [800.0, 1000.0, 1000.0]),
        ilic.FeedbackGains([16000.0, 400.0, 200.0], [1600.0, 40.0, 20.0]),
        ilic.reference.SampledTrajectory(source.time, source.reference["q_ref"]),
        ilic.TrialSettings(float(FS), source.time.shape[0]))  # fmt: skip
    with pytest.raises(ZeroDivisionError, match="a bug in the trial writer"):
        ilic.learn(setup, ilic.LearningLaw(np.eye(3)), 2, path=tmp_path / "h", progress=False)


def test_the_ideal_response_has_an_evaluation_budget(monkeypatch) -> None:
    """A coupling so stiff that DOP853 would take minutes is refused once the integration
    has used its budget (here made tiny), as bad input."""
    import importlib

    module = importlib.import_module("ilic.sim.ideal_response")  # the module, not the function
    experiment = load_source("tt3000")
    monkeypatch.setattr(module, "MIN_EVALUATIONS", 500)
    monkeypatch.setattr(module, "EVALUATIONS_PER_SAMPLE", 0)
    with pytest.raises(InputError, match=r"^the ideal response \(eqs. 21-22\) needs more than "
                                         r"500 evaluations over the trial's 14.75 s"):  # fmt: skip
        module.ideal_response(experiment.setup)


def trial_layouts(folder: Path, k: int) -> dict[str, str]:
    """How trial k's arrays are stored: layout per array, "alias of NAME" for the aliases."""
    import zipfile

    (trial,) = folder.glob(f"trial-{k:06d}-*.zip")
    header = json.loads(zipfile.ZipFile(trial).read("trial.json"))
    layouts = {
        name: spec["layout"] + (f" of {spec['of']} by {spec['shift']}" if "of" in spec else "")
        for name, spec in header["arrays"].items()
    }
    return {**layouts, **{name: f"alias of {other}" for name, other in
                          header["aliases"].items()}}  # fmt: skip


def test_a_saved_history_is_exact(tmp_path) -> None:
    """The realistic TT3000 (encoders, force noise, a one-sample delay): every array of
    every trial reads back bit for bit from the history directory, so figures from a saved
    history are the figures of the run; the applied torque is stored as u delayed by one
    sample, the encoder readings as counts. Single precision (the opt-in) would corrupt the
    noise-free X_e − X_k (about 1e-7 rad on joint angles near 2 rad, float32's spacing there
    2.4e-7)."""
    from ilic.experiments.experiment_file import bundled_experiment, load_experiment
    from ilic.experiments.scenarios import with_scenario
    from ilic.sim.record import TRIAL_ARRAYS

    experiment = with_scenario(load_experiment(bundled_experiment("tt3000")), "realistic")
    history = ilic.learn(experiment.setup, experiment.law, 2, path=tmp_path / "h",
                         progress=False, measurement=experiment.measurement)  # fmt: skip
    loaded = History.load(tmp_path / "h")
    for k in range(2):
        for name in TRIAL_ARRAYS:
            saved, kept = getattr(loaded[k], name), getattr(history[k], name)
            assert saved.dtype == kept.dtype and saved.tobytes() == kept.tobytes(), (k, name)
    layouts = trial_layouts(tmp_path / "h", 1)
    assert layouts["applied"] == "copy of u by 1" and layouts["q_measured"] == "quantised"
    assert layouts["x"] == "alias of q" and layouts["q"] == "delta2"
    np.testing.assert_array_equal(
        loaded.error_norms("ideal_error"), history.error_norms("ideal_error")
    )
    ideal = with_scenario(experiment, "ideal")
    exact = ilic.learn(ideal.setup, ideal.law, 3, path=tmp_path / "ideal", progress=False,
                       measurement=ideal.measurement)  # fmt: skip
    exact.save(tmp_path / "single", precision="single")
    difference = exact.reference["x_ideal"][None] - exact.stacked("x")
    stored = History.load(tmp_path / "ideal")
    assert trial_layouts(tmp_path / "ideal", 1)["applied"] == "alias of u"
    np.testing.assert_array_equal(stored.reference["x_ideal"][None] - stored.stacked("x"),
                                  difference)  # fmt: skip
    single = History.load(tmp_path / "single")
    rounded = single.reference["x_ideal"][None] - single.stacked("x")
    assert np.abs(rounded - difference)[:-1].max() > 1e-8  # the float32 trials
    np.testing.assert_array_equal(rounded[-1], difference[-1])  # the last one kept exactly


def test_a_trial_of_the_earlier_directory_format_loads(files, tmp_path) -> None:
    """A trial file without the sensors' readings and the applied torque (the format before
    the plant) reads them as a single file of that time does: exact sensing, applied = u,
    no saturation."""
    import zipfile

    History.load(files / "h.npz").save(tmp_path / "h")
    (trial,) = (tmp_path / "h").glob("trial-000000-*.zip")
    with zipfile.ZipFile(trial) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    header = json.loads(members.pop("trial.json"))
    for name in ("q_measured", "force_measured", "applied", "saturated"):
        header["arrays"].pop(name, None)
        header["aliases"].pop(name, None)
        members.pop(name, None)
    with zipfile.ZipFile(trial, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("trial.json", json.dumps(header))
        for name, data in members.items():
            archive.writestr(name, data)
    record = History.load(tmp_path / "h")[0]
    np.testing.assert_array_equal(record.q_measured, record.q)
    np.testing.assert_array_equal(record.force_measured, record.force)
    np.testing.assert_array_equal(record.applied, record.u)
    assert record.saturated.dtype == bool and not record.saturated.any()


def test_learn_writes_the_ideal_response(files, tmp_path) -> None:
    source = History.load(files / "h.npz")
    robot = ilic.load_robot("tt3000")
    time_ = source.time
    trajectory = ilic.reference.SampledTrajectory(time_, source.reference["q_ref"])
    setup = ilic.Setup(robot, ilic.JointSpace(robot), ilic.TargetImpedance(
        [50.0, 40.0, 40.0], [200.0] * 3, [800.0, 1000.0, 1000.0]),
        ilic.FeedbackGains([16000.0, 400.0, 200.0], [1600.0, 40.0, 20.0]), trajectory,
        ilic.TrialSettings(float(FS), time_.shape[0]))  # fmt: skip
    law = ilic.LearningLaw(np.diag([0.5, 0.1, 0.05]))
    history = ilic.learn(setup, law, 1, path=tmp_path / "h", progress=False)
    loaded = History.load(tmp_path / "h")
    ideal = ilic.ideal_response(setup)
    np.testing.assert_array_equal(loaded.reference["x_ideal"], ideal.position)
    assert loaded.error_norms("ideal_error").shape == (1, 3) and len(history) == 1
    with pytest.raises(HistoryError, match=r"the history to continue is not this setup's: its "
                                           r"samples are 3600, the setup's 60"):  # fmt: skip
        other = History({**source.metadata, "samples": 3600}, source.reference)
        ilic.learn(setup, law, 1, history=other, progress=False)


def test_learn_many_writes_the_ideal_response(files, tmp_path) -> None:
    from dataclasses import replace

    source = History.load(files / "h.npz")
    robot = ilic.load_robot("tt3000")
    trajectory = ilic.reference.SampledTrajectory(source.time, source.reference["q_ref"])
    impedance = ilic.TargetImpedance([50.0, 40.0, 40.0], [200.0] * 3, [800.0, 1000.0, 1000.0])
    setup = ilic.Setup(robot, ilic.JointSpace(robot), impedance,
                       ilic.FeedbackGains([16000.0, 400.0, 200.0], [1600.0, 40.0, 20.0]),
                       trajectory, ilic.TrialSettings(float(FS), source.time.shape[0]))  # fmt: skip
    stiffer = replace(setup, gains=ilic.FeedbackGains([20000.0, 500.0, 300.0], [1600.0, 40, 20]))
    softer = replace(setup, impedance=ilic.TargetImpedance([50.0, 40.0, 40.0], [200.0] * 3,
                                                           [400.0, 500.0, 500.0]))  # fmt: skip
    law = ilic.LearningLaw(np.diag([0.5, 0.1, 0.05]))
    ilic.learn_many([setup, stiffer, softer], [law] * 3, 1, directory=tmp_path)
    for b, each in enumerate([setup, stiffer, softer]):
        saved = History.load(tmp_path / f"setup_{b:04d}")
        np.testing.assert_array_equal(
            saved.reference["x_ideal"], ilic.ideal_response(each).position
        )


# -- the API: types, non-finite values, sizes ---------------------------------------------
def api_cases():
    robot = ilic.load_robot("tt3000")
    impedance = ilic.TargetImpedance([50.0, 40.0, 40.0], [200.0] * 3, [800.0, 1000.0, 1000.0])
    gains = ilic.FeedbackGains([1.0] * 3, [1.0] * 3)
    settings = ilic.TrialSettings(100.0, 60)
    trajectory = ilic.reference.paper_reference(244.0)
    setup = ilic.Setup(robot, ilic.JointSpace(robot), impedance, gains, trajectory, settings)
    law = ilic.LearningLaw(np.eye(3))
    parts = (robot, ilic.JointSpace(robot), impedance, gains, trajectory, settings)
    path = waypoint_path(np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]), None)
    bundled = load_source("tt3000")
    return [
        (lambda: ilic.load_robot(None), "load_robot takes a robot name or a URDF path, got "
         "NoneType None"),
        (lambda: ilic.load_robot(42), "load_robot takes a robot name or a URDF path, got int 42"),
        (lambda: ilic.load_robot("tt3000", locked_joints="joint1"),
         "locked_joints must be a list of names, got 'joint1'"),
        (lambda: ilic.CompliantSurface([1.0, 0.0], [0.0, 1.0], 3000.0),
         r"offset must be a scalar, got shape \(2,\)"),
        (lambda: ilic.CompliantSurface(None, 0.0, 3000.0), "normal must be numeric, got None"),
        (lambda: ilic.FeedbackGains([], []), "Kp must not be empty: give one gain per joint"),
        (lambda: ilic.FeedbackGains("1,2", [1.0]), "Kp must be numeric, got '1,2'"),
        (lambda: ilic.Setup(None, *parts[1:]), "robot must be an ilic.RobotModel"),
        (lambda: ilic.Setup(*parts[:2], "50,40", *parts[3:]), "impedance must be an "
         "ilic.TargetImpedance, got str '50,40'"),
        (lambda: ilic.Setup(*parts[:4], None, parts[5]), "joint_reference must be a trajectory"),
        (lambda: ilic.Setup(*parts[:5], 100.0), "settings must be an ilic.TrialSettings"),
        (lambda: ilic.Setup(*parts, environment="plane"), "environment must be an "
         "ilic.Environment"),
        (lambda: ilic.learn(setup, None, 1, progress=False), "law must be a learning law"),
        (lambda: ilic.learn(None, law, 1, progress=False), "setup must be an ilic.Setup"),
        (lambda: ilic.learn(setup, law, 1.5, progress=False), "trials must be an integer >= 1"),
        (lambda: ilic.learn(setup, law, True, progress=False), "trials must be an integer >= 1"),
        (lambda: ilic.Perturbations(seed=-1), "seed must be an integer >= 0, got -1"),
        (lambda: ilic.Perturbations(seed=1.5), "seed must be an integer, got 1.5"),
        (lambda: ilic.Perturbations(seed="x"), "seed must be an integer, got 'x'"),
        (lambda: ilic.Perturbations(noise=[1.0, 2.0]), r"noise must be a scalar, got shape"),
        (lambda: ilic.run_trial(setup, np.zeros((60, 3)) + 1j), "feedforward must be real, got a "
         "complex value"),
        (lambda: ilic.run_trial(setup, np.full((60, 3), np.inf)), "feedforward must be finite"),
        (lambda: ilic.learn(setup, law, 1, feedforward=np.ones((60, 3)) * 1j, progress=False),
         "feedforward must be real, got a complex value"),
        (lambda: ilic.TrialSettings(100.0, 60, substeps=10**7), "substeps must be an integer <= "
         "1000, got 10000000"),
        (lambda: ilic.TrialSettings(100.0, 3), r"samples must be >= 8 \(a trial\), got 3"),
        (lambda: ilic.TrialSettings(100.0, True), "samples must be an integer >= 1, got True"),
        (lambda: ilic.QFilter(1.0, order=1000), "order must be <= 20, got 1000"),
        (lambda: ilic.learn(setup, law, 1, path=Path(ilic.__file__).parent, progress=False),
         "cannot save a history to .*: the directory is not empty and holds no ilic history"),
        (lambda: ilic.learn(setup, law, 10**9, progress=False), "1000000000 trials of 60 "
         "samples x 3 joints would need about 20.4 TB, above the memory budget"),
        (lambda: ilic.learn_many([setup], [law], 10**8), "100000000 trials of 60 samples x 3 "
         "joints would need about"),
        (lambda: ilic.learn_many(setup, [law], 1), "setups must be a list of ilic.Setup"),
        (lambda: ilic.run_trial(setup, trial="x"), "trial must be an integer, got 'x'"),
        (lambda: ilic.LearningLaw(None), "learning gain L must be numeric, got None"),
        (lambda: ilic.LearningLaw("x"), "learning gain L must be numeric, got 'x'"),
        (lambda: ilic.make_task_space(robot, None), "task must be text such as 'joint'"),
        (lambda: ilic.ideal_response(None), "setup must be an ilic.Setup, got NoneType"),
        (lambda: ilic.History.load(None), "a history's path must be a path, got NoneType"),
        (lambda: ilic.History([], {}), "metadata must be a dict, got list"),
        (lambda: ilic.History({}, {}).append("trial"), "a history holds TrialRecords, got str"),
        (lambda: ilic.Setup(*parts, plant="realistic"), "plant must be an ilic.sim.plant.Plant "
         "or None, got 'realistic'"),
        (lambda: ilic.sim.plant.Plant(actuators=ilic.sim.plant.Actuators(delay=1.5)),
         "plant.actuators.delay must be a whole number of samples >= 0, got 1.5"),
        (lambda: ilic.sim.plant.Plant(friction="urdf"), "plant.friction must be a JointFriction"),
        (lambda: Measurement(cutoff_hz="5"), "cutoff_hz must be numeric, got '5'"),
        (lambda: Measurement(5.0, contact_threshold=True), "contact_threshold must be a real "
         "number, got True"),
        (lambda: ilic.learn(setup, law, 1, measurement="fft", progress=False), "measurement must "
         "be an ilic Measurement, got str 'fft'"),
        (lambda: Experiment("x", None, law, ""), "setup must be an ilic.Setup, got NoneType"),
        (lambda: Experiment("x", setup, None, ""), "law must be a learning law"),
        (lambda: Experiment("x", setup, law, "", trials=0), "trials must be an integer >= 1, "
         "got 0"),
        (lambda: Experiment("x", setup, law, "", measurement=5.0), "measurement must be an ilic "
         "Measurement, got float 5.0"),
        (lambda: TrialLog(np.arange(8.0), np.full((8, 3), np.nan), np.zeros((8, 3)),
                          np.zeros((8, 3))), r"the log: q is not finite at sample 0"),
        (lambda: contact_task(None, "link3", None, path), "robot must be an ilic.RobotModel or "
         "a robot name, got NoneType None"),
        (lambda: contact_task(robot, 42, None, path), "frame must be a frame's name, got int"),
        (lambda: contact_task(robot, "link3", "plane", path), "surface must be an "
         "ilic.CompliantSurface or None, got str 'plane'"),
        (lambda: contact_task(robot, "link3", None, path, posture="yes"), "posture must be True "
         "or False"),
        (lambda: contact_task(robot, "link3", None, path, q_filter=5.0), "q_filter must be an "
         "ilic.QFilter or None, got float 5.0"),
        (lambda: contact_task(robot, "link3", None, path, sampling_rate=float("nan")),
         "sampling_rate must be finite, got nan"),
        (lambda: contact_task(robot, "link3", None, path, sampling_rate="500"), "sampling_rate "
         "must be numeric, got '500'"),
        (lambda: contact_task(robot, "link3", None, path, grid_rate=float("nan")), "grid_rate "
         "must be finite, got nan"),
        (lambda: contact_task(robot, "link3", None, waypoint_path(np.array(
            [[0.0, 0.0, 0.0, 0.0], [1e9, 0.0, 0.0, 0.0]]), None)),
         "a trial of 500000000001 samples x 3 joints would need about"),
        (lambda: contact_task(robot, "link3", None, waypoint_path(np.array(
            [[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]]), 1e308)),
         "a trial of 1e\\+308 s at 500 Hz has more samples than any memory holds"),
        (lambda: gravity_gains(setup, "x"), "max_sag must be numeric, got 'x'"),
        (lambda: gravity_gains(setup, [0.01, 0.01]), r"max_sag must be one value or one per "
         r"joint \(3\), got shape \(2,\)"),
        (lambda: ilic.QFilter(1e-300).apply(np.zeros((60, 3)), 100.0), r"cutoff_hz must be at "
         r"least 0.1 cycle per trial, 0.1667 Hz \(60 samples at 100 Hz\), got 1e-300"),
        (lambda: ilic.learn(setup, ilic.LearningLaw(np.eye(3), ilic.QFilter(1e-3)), 1,
                            progress=False), "cutoff_hz must be at least 0.1 cycle per trial"),
        (lambda: compare(bundled, ["eq16"], 1, q_cutoff_hz=1e-300), "q_cutoff_hz must be at "
         "least 0.1 cycle per trial"),
        (lambda: compare(None, ["pd"], 1), "experiment must be an ilic Experiment"),
        (lambda: load_source(None), "an experiment is a file, a bundled name or a history, got "
         "NoneType None"),
        (lambda: load_source(""), "an experiment is a file, a bundled name or a history, got "
         "str ''"),
        (lambda: ilic.experiments.load_experiment(5), "an experiment file must be a path, got "
         "int 5"),
        (lambda: compare(bundled, ["pd", "eq16"], 10**9), r"^1000000000 trials of 3600 samples "
         r"x 3 joints would need about"),
        (lambda: compare(bundled, "pd", 1), "laws must be a list of law names"),
        (lambda: compare(bundled, None, 1), "laws must be a list of law names"),
    ]  # fmt: skip


def test_api_refuses_wrong_types_non_finite_values_and_sizes() -> None:
    """Every case raises an IlicError (never a TypeError from deep inside) whose message
    names the field and what came."""
    for make, message in api_cases():
        with pytest.raises(IlicError, match=message):
            make()


def test_the_memory_budget(monkeypatch) -> None:
    from ilic import _validation as check

    assert check.memory_budget() == check.DEFAULT_MEMORY_BUDGET
    for text, value in (("4G", 4 * 2**30), ("512M", 512 * 2**20), ("1e6", 10**6),
                        ("8GiB", 8 * 2**30)):  # fmt: skip
        monkeypatch.setenv("ILIC_MEMORY_BUDGET", text)
        assert check.memory_budget() == value
    monkeypatch.setenv("ILIC_MEMORY_BUDGET", "lots")
    with pytest.raises(InputError, match="ILIC_MEMORY_BUDGET must be a size in bytes"):
        check.memory_budget()
    monkeypatch.setenv("ILIC_MEMORY_BUDGET", "1M")
    with pytest.raises(
        BudgetError,
        match=r"^x would need about 2.1 MB, above the memory budget "
        r"of 1.05 MB \(set ILIC_MEMORY_BUDGET to allow more\)$",
    ):
        check.within_budget(2 * 2**20, "x")


# -- signals on a real process ----------------------------------------------------------
def wait_for_trials(history: Path, count: int, process: subprocess.Popen, timeout=120) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        assert process.poll() is None, process.stderr.read()
        try:
            if json.loads((history / "history.json").read_text())["trials"] >= count:
                return
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.02)
    raise AssertionError(f"{history} never reached {count} trials")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_a_signal_keeps_every_finished_trial(sig, tmp_path) -> None:
    """``ilic reproduce tt3000 --trials 200``, stopped after a few trials: exit 128 + the
    signal, one line on stderr saying how many trials were saved, and exactly those trials
    on disk, each complete."""
    out = tmp_path / "D"
    process = subprocess.Popen(
        [sys.executable, "-m", "ilic.cli", "reproduce", "tt3000", "--trials", "200", "--out",
         str(out), "--no-progress"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=default_signals,
    )  # fmt: skip
    wait_for_trials(out / "history", 3, process)
    process.send_signal(sig)
    status = process.wait(timeout=60)
    err = process.stderr.read()
    assert status == 128 + sig, err
    match = re.fullmatch(rf"stopped by {sig.name}: (\d+) finished trials saved in "
                         rf"{re.escape(str(out / 'history'))}\n", err)  # fmt: skip
    assert match, err
    saved = History.load(out / "history")
    assert len(saved) == int(match.group(1)) >= 3
    assert saved.stacked("w").shape == (len(saved), 3600, 3)  # every trial reads back


def test_sigterm_with_a_progress_bar(tmp_path) -> None:
    """With the progress bar: the trials on disk are at least those the bar counted (a
    trial is saved before its update and the bar's step), and the run says how many."""
    out = tmp_path / "D"
    process = subprocess.Popen(
        [sys.executable, "-m", "ilic.cli", "reproduce", "tt3000", "--trials", "200", "--out",
         str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=default_signals,
    )  # fmt: skip
    wait_for_trials(out / "history", 4, process)
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=60) == 143
    err = process.stderr.read()
    counted = max(int(n) for n in re.findall(r"\b(\d+)/200\b", err))
    reported = int(re.search(r"stopped by SIGTERM: (\d+) finished trials saved in", err)[1])
    assert "Traceback" not in err and err.rstrip("\n").endswith(f"saved in {out / 'history'}")
    assert counted <= reported == len(History.load(out / "history"))


def test_learn_many_keeps_every_finished_trial_on_sigterm(tmp_path) -> None:
    script = textwrap.dedent(f"""
        import sys
        from dataclasses import replace
        import ilic
        from ilic.errors import Interrupted
        from ilic.experiments import tt3000_paper
        experiment = tt3000_paper()
        setups = [experiment.setup, replace(experiment.setup)]
        try:
            ilic.learn_many(setups, [experiment.law] * 2, 200, directory={str(tmp_path)!r})
        except Interrupted as stop:
            print(stop.saved, flush=True)
            sys.exit(128 + stop.signal_number)
    """)
    process = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True,
                               preexec_fn=default_signals)  # fmt: skip
    wait_for_trials(tmp_path / "setup_0001", 2, process)
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=60) == 143
    out = process.stdout.read()
    count = int(re.fullmatch(r"(\d+) finished trials of 2 setups saved in .*\n", out)[1])
    on_disk = [len(History.load(tmp_path / f"setup_{b:04d}")) for b in range(2)]
    assert sum(on_disk) == count and on_disk[0] == on_disk[1] >= 2


def test_an_ignored_sighup_or_sigterm_stays_ignored() -> None:
    """Under ``nohup`` (SIGHUP ignored) a run goes on when the terminal closes; an ignored
    SIGTERM stays ignored too; an ignored SIGINT (a shell's background job) still stops it."""
    from ilic.interruption import stopping_on_signals

    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        for sig in saved:
            signal.signal(sig, signal.SIG_IGN)
        with stopping_on_signals():
            assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
            assert signal.getsignal(signal.SIGTERM) == signal.SIG_IGN
            assert signal.getsignal(signal.SIGINT) not in (signal.SIG_IGN, signal.SIG_DFL)
            os.kill(os.getpid(), signal.SIGHUP)  # ignored: nothing is raised
        assert all(signal.getsignal(sig) == signal.SIG_IGN for sig in saved)
    finally:
        for sig, handler in saved.items():
            signal.signal(sig, handler)


def test_interrupted_is_a_keyboard_interrupt() -> None:
    assert issubclass(Interrupted, KeyboardInterrupt)
    stop = Interrupted(signal.SIGTERM, "3 finished trials saved in x")
    assert stop.signal_number == signal.SIGTERM and stop.saved.startswith("3 finished")


def test_the_compiled_loop_is_optional_at_install(monkeypatch, capsys) -> None:
    """setup.py's build_ext warns and goes on where the extension fails to build (no
    compiler, a compile error): pip then installs ilic without it."""
    import runpy

    import setuptools
    from setuptools.command.build_ext import build_ext
    from setuptools.dist import Distribution

    captured: dict = {}
    monkeypatch.setattr(setuptools, "setup", lambda **kwargs: captured.update(kwargs))
    runpy.run_path(str(Path(__file__).parents[1] / "setup.py"))
    optional = captured["cmdclass"]["build_ext"]

    class CompileError(Exception):
        pass

    def failing(self, ext):
        raise CompileError("command 'g++' failed: No such file or directory")

    monkeypatch.setattr(build_ext, "build_extension", failing)
    extension = setuptools.Extension("ilic.sim._rollout", ["ilic/sim/_rollout.cpp"])
    command = optional(Distribution({"name": "ilic", "ext_modules": [extension]}))
    with pytest.warns(RuntimeWarning, match=r"ilic is installed without its compiled trial loop "
                                            r"\(trials run the reference loop\): the build failed: "
                                            r"CompileError: command 'g\+\+' failed"):  # fmt: skip
        command.build_extension(extension)
    assert "WARNING: ilic is installed without its compiled trial loop" in capsys.readouterr().err

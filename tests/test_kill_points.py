"""A learner's step killed outright (SIGKILL) at each of its writes, then run again.

A driver process imports ilic once and forks a child per kill point; the child counts its
calls of ``os.open``, ``os.fsync``, ``os.replace`` and ``os.rename`` and kills itself at the
n-th, for every n up to the calls of an uninterrupted run. After each kill:

- the learner state loads, and its trial count and the feedforward file agree: the trial is
  not counted and the state is unchanged, or it is counted and holds the step's m_{k+1};
- running the same command again exits 0 and leaves the exact bytes of the uninterrupted
  run's feedforward file, and no temporary file;
- the inputs (trajectory, logs) are unchanged.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from ilic.cli.main import main
from ilic.io.files import TEMPORARY_SUFFIX
from ilic.io.logs import read_feedforward
from ilic.learner import LearnerState
from ilic.reference import paper_reference

SAMPLES, FS = 60, 100.0
JOINTS = ["joint1", "joint2", "joint3"]
FORMAT = "%.17g"  # every float exact
INIT = ["learn-init", "--robot", "tt3000", "--trajectory", "{D}/t.csv", "--fs", str(FS),
        "--Mm", "50,40,40", "--Cm", "200,200,200", "--Km", "800,1000,1000",
        "--L", "0.5,0.1,0.05", "--cutoff", "10", "--out", "{D}/s.npz",
        "--feedforward-out", "{D}/m0.csv"]  # fmt: skip

#: Forks a child per kill point (JSON on argv: the template folder, the folder for the
#: copies, the command with {D} for a copy's folder); prints one JSON line per run.
DRIVER = textwrap.dedent("""
    import contextlib, io, json, os, shutil, signal, sys
    from ilic.cli.main import main
    import ilic.cli.learn_init, ilic.cli.learn_step, ilic.learner, ilic.io.logs  # noqa: F401

    job = json.loads(sys.argv[1])
    WATCHED = ("open", "fsync", "replace", "rename")

    def run(name, kill_at):
        folder = os.path.join(job["work"], name)
        shutil.copytree(job["template"], folder)
        argv = [a.replace("{D}", folder) for a in job["argv"]]
        pid = os.fork()
        if pid == 0:
            out = os.open(os.path.join(folder, "output.txt"), os.O_WRONLY | os.O_CREAT)
            os.dup2(out, 1)
            os.dup2(out, 2)
            calls = []
            real = {n: getattr(os, n) for n in WATCHED}

            def watching(name):
                def call(*args, **kwargs):
                    calls.append([name, str(args[0])])
                    if len(calls) == kill_at:
                        os.kill(os.getpid(), signal.SIGKILL)
                    return real[name](*args, **kwargs)
                return call

            for n in WATCHED:
                setattr(os, n, watching(n))
            status = main(argv)
            for n in WATCHED:
                setattr(os, n, real[n])
            with open(os.path.join(folder, "calls.json"), "w") as stream:
                json.dump(calls, stream)
            sys.stdout.flush()
            os._exit(status)
        _, status = os.waitpid(pid, 0)
        killed = os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL
        result = {"folder": folder, "kill_at": kill_at, "killed": killed,
                  "status": os.WEXITSTATUS(status) if os.WIFEXITED(status) else None}
        print(json.dumps(result), flush=True)
        return folder

    warm = os.path.join(job["work"], "warm")  # the command's lazy imports, before any fork
    shutil.copytree(job["template"], warm)
    with contextlib.redirect_stdout(io.StringIO()):
        main([a.replace("{D}", warm) for a in job["argv"]])
    reference = run("uninterrupted", 0)
    with open(os.path.join(reference, "calls.json")) as stream:
        calls = json.load(stream)
    print(json.dumps({"calls": calls}), flush=True)
    for n in range(1, len(calls) + 1):
        run(f"kill{n:02d}", n)
""")


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def kill_at_every_call(template: Path, work: Path, argv: list[str]) -> tuple[dict, list, list]:
    """(the uninterrupted run, its calls, the killed runs), each run in a copy of
    ``template``."""
    job = json.dumps({"template": str(template), "work": str(work), "argv": argv})
    environment = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    done = subprocess.run([sys.executable, "-c", DRIVER, job], capture_output=True, text=True,
                          timeout=300, env=environment)  # fmt: skip
    assert done.returncode == 0, done.stderr
    lines = [json.loads(line) for line in done.stdout.splitlines()]
    reference, calls, killed = lines[0], lines[1]["calls"], lines[2:]
    assert reference["status"] == 0 and not reference["killed"], reference
    assert len(killed) == len(calls) and all(run["killed"] for run in killed), killed
    return reference, calls, killed


def killed_at(run: dict, call: list[str]) -> str:
    """Where a run was killed: ``killed at call 6, os.replace(.s.npz.123.ab12cd34.ilic-tmp)``."""
    return f"killed at call {run['kill_at']}, os.{call[0]}({Path(call[1]).name})"


def content(path: Path) -> bytes | None:
    return path.read_bytes() if path.exists() else None


def temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(TEMPORARY_SUFFIX))


@pytest.fixture(scope="module")
def start(tmp_path_factory) -> Path:
    """A trajectory, a learner state of trial 0 with m_0 written, the logs of trials 0 and 1
    (q off the reference, no contact); ``state1/`` holds the state after trial 0 and its m_1
    in ``next.csv``."""
    folder = tmp_path_factory.mktemp("start")
    time_ = np.arange(SAMPLES) / FS
    q, _, _ = paper_reference(244.0).evaluate(time_)
    table = np.column_stack([time_, q])
    header = "time," + ",".join(JOINTS)
    np.savetxt(folder / "t.csv", table, delimiter=",", header=header, comments="", fmt=FORMAT)
    init = folder / "init"
    init.mkdir()
    shutil.copy(folder / "t.csv", init / "t.csv")
    assert main([a.replace("{D}", str(init)) for a in INIT]) == 0
    columns = ["time", *(f"{c}_{j}" for c in "qFm" for j in JOINTS)]
    offsets = 1e-3 * np.sin(np.arange(SAMPLES) / 5.0)[:, None] * np.array([1.0, -0.5, 0.3])
    log0 = np.column_stack([time_, q + offsets, np.zeros((SAMPLES, 6))])
    np.savetxt(
        init / "log0.csv", log0, delimiter=",", header=",".join(columns), comments="", fmt=FORMAT
    )
    state1 = folder / "state1"
    shutil.copytree(init, state1)
    step = ["learn-step", "--log", str(state1 / "log0.csv"), "--state", str(state1 / "s.npz")]
    assert main([*step, "--out", str(state1 / "next.csv")]) == 0
    _, m1 = read_feedforward(state1 / "next.csv", JOINTS)
    log1 = np.column_stack([time_, q + 0.5 * offsets[::-1], np.zeros((SAMPLES, 3)), m1])
    np.savetxt(
        state1 / "log1.csv", log1, delimiter=",", header=",".join(columns), comments="", fmt=FORMAT
    )
    return folder


def test_learn_init_killed_at_every_write_can_be_run_again(start, tmp_path, capsys) -> None:
    """learn-init with --feedforward-out: m_0 is written before the state, so a kill leaves
    no state (the command then runs again as it was) or the state and its m_0 both."""
    template = tmp_path / "template"
    template.mkdir()
    shutil.copy(start / "t.csv", template / "t.csv")
    reference, calls, killed = kill_at_every_call(template, tmp_path / "runs", INIT)
    expected = Path(reference["folder"]) / "m0.csv"
    trajectory = sha256(start / "t.csv")
    for run, call in zip(killed, calls, strict=True):
        folder, where = Path(run["folder"]), killed_at(run, call)
        assert sha256(folder / "t.csv") == trajectory, where
        if (folder / "s.npz").exists():  # complete: the state and its m_0
            assert LearnerState.load(folder / "s.npz").trials == 0, where
            assert (folder / "m0.csv").read_bytes() == expected.read_bytes(), where
            continue
        capsys.readouterr()
        assert main([a.replace("{D}", str(folder)) for a in INIT]) == 0, capsys.readouterr().err
        assert LearnerState.load(folder / "s.npz").trials == 0, where
        assert (folder / "m0.csv").read_bytes() == expected.read_bytes(), where
        assert temporaries(folder) == [], where


@pytest.mark.parametrize(
    ("name", "log", "trial"), [("init", "log0.csv", 0), ("state1", "log1.csv", 1)]
)
def test_learn_step_killed_at_every_write_is_completed_by_running_it_again(
    start, name, log, trial, tmp_path, capsys
) -> None:
    """learn-step on trial 0 (--out a new file) and on trial 1 (--out the file that holds
    m_1, as a rig that reads one path): after each kill the state is unchanged or holds the
    step's m_{k+1}, and running the step again writes the uninterrupted run's --out."""
    template = start / name
    argv = ["learn-step", "--log", f"{{D}}/{log}", "--state", "{D}/s.npz", "--out",
            "{D}/next.csv"]  # fmt: skip
    reference, calls, killed = kill_at_every_call(template, tmp_path / "runs", argv)
    done = LearnerState.load(Path(reference["folder"]) / "s.npz")
    expected = (Path(reference["folder"]) / "next.csv").read_bytes()
    assert done.trials == trial + 1
    inputs = {p: sha256(template / p) for p in ("t.csv", log)}
    before = (template / "s.npz").read_bytes()
    earlier = content(template / "next.csv")
    outcomes = set()
    for run, call in zip(killed, calls, strict=True):
        folder, where = Path(run["folder"]), killed_at(run, call)
        out = folder / "next.csv"
        state = LearnerState.load(folder / "s.npz")
        if state.trials == trial:  # not committed: nothing changed but a temporary
            assert (folder / "s.npz").read_bytes() == before, where
            assert content(out) == earlier, where
            outcome, said = "not counted", f"trial {trial}: RMS ŵ "
        else:  # committed: the state holds m_{k+1}; --out may still be missing or the old one
            assert state.trials == trial + 1, where
            np.testing.assert_array_equal(state.feedforward, done.feedforward, err_msg=where)
            outcome, said = "counted", f"trial {trial} was already learned from this log; wrote"
            if content(out) == expected:
                outcome, said = "counted, written", f"{out} holds its m_{{k+1}}: nothing to do"
        outcomes.add(outcome)
        capsys.readouterr()
        status = main([a.replace("{D}", str(folder)) for a in argv])
        assert status == 0, (where, capsys.readouterr())
        printed = capsys.readouterr().out
        assert said in printed, (where, printed)
        assert out.read_bytes() == expected, where
        again = LearnerState.load(folder / "s.npz")
        assert again.trials == trial + 1 and again.logs == done.logs, where
        np.testing.assert_array_equal(again.feedforward, done.feedforward, err_msg=where)
        assert {p: sha256(folder / p) for p in inputs} == inputs, where
        assert temporaries(folder) == [], where
    # every kind of kill point was reached: before the state, between the two, after both
    assert outcomes == {"not counted", "counted", "counted, written"}, outcomes

"""Hostile places to read from and write to, case by case: an output on a read-only
filesystem, a file name at the filesystem's limit, standard output on a full device or a
closed pipe, an output that is a lock file or a folder's name; inputs that are FIFOs,
devices, sockets or directories, inputs nested too deeply to parse, and inputs too large for
the memory budget. Every case exits 2 with exactly one line on stderr (never a traceback),
never hangs, and leaves every input's sha256 unchanged."""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from small_inputs import FS, GAINS, sha256_of, write_small_inputs

import ilic
from ilic.cli.main import main
from ilic.errors import HistoryError, OutputError
from ilic.experiments.experiment_file import bundled_experiment
from ilic.io import files as ilic_files
from ilic.io.files import remove_stale_temporaries, temporary_path, write_atomically
from ilic.io.history import History

DEEP = 100_000  # levels of nesting: far beyond Python's recursion limit


def experiment_with(folder: Path, name: str, old: str, new: str) -> None:
    text = bundled_experiment("tt3000").read_text()
    assert old in text, name
    (folder / name).write_text(text.replace(old, new))


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """A trajectory, a URDF, a history (directory and .npz), a learner state and a log; and
    the hostile inputs: FIFOs, a socket, deep nesting, a sparse 10 GB log, an .npz whose
    header declares a huge array."""
    folder = tmp_path_factory.mktemp("adversarial") / "in"
    folder.mkdir()
    write_small_inputs(folder)
    header = (folder / "log.csv").read_text().splitlines()[0]
    (folder / "empty").mkdir()
    # not regular files
    for name in ("fifo.csv", "fifo.npz", "fifo.toml", "fifo.mcap", "fifo.urdf"):
        os.mkfifo(folder / name)
    try:  # a /dev/null of its own: an output that replaced it would do no harm
        os.mknod(folder / "null", 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    except OSError:  # not root
        os.mkfifo(folder / "null")
    (folder / "bag").mkdir()
    os.mkfifo(folder / "bag" / "metadata.yaml")
    with socket.socket(socket.AF_UNIX) as server:
        server.bind(str(folder / "sock.csv"))  # the socket's file stays
    references = {"ref_zero.toml": "/dev/zero", "ref_fifo.toml": folder / "fifo.csv",
                  "ref_dir.toml": folder / "empty", "ref_big.toml": folder / "big.csv"}  # fmt: skip
    for name, file in references.items():
        experiment_with(folder, name, 'kind = "paper"                    # eq. 61, T = 3600 / f_s',
                        f'kind = "csv"\nfile = "{file}"')  # fmt: skip
    # nested too deeply
    (folder / "deep_array.toml").write_text("a = " + "[" * DEEP + "]" * DEEP + "\n")
    (folder / "deep_table.toml").write_text("a = " + "{b = " * DEEP + "1" + "}" * DEEP + "\n")
    (folder / "deep_sweep.toml").write_text("name = " + "[" * DEEP + "]" * DEEP + "\n")
    shutil.copytree(folder / "hdir", folder / "deep_hdir")
    (folder / "deep_hdir" / "history.json").write_text("[" * DEEP + "]" * DEEP)
    shutil.copytree(folder / "hdir", folder / "fifo_hdir")
    (folder / "fifo_hdir" / "history.json").unlink()
    os.mkfifo(folder / "fifo_hdir" / "history.json")
    with np.load(folder / "s.npz") as archive:
        state = {k: archive[k] for k in archive.files}
    deep = ("[" * DEEP + "]" * DEEP).encode()
    np.savez(folder / "deep_state.npz", **{**state, "state.json": np.frombuffer(deep, np.uint8)})
    # beyond the budget: a sparse 10 GB log, an .npz declaring a 24 GB array
    with open(folder / "big.csv", "wb") as stream:
        stream.write((header + "\n").encode())
        stream.truncate(10 * 2**30)
    with zipfile.ZipFile(folder / "huge_state.npz", "w") as archive:
        for key, value in state.items():
            if key != "feedforward":
                archive.writestr(f"{key}.npy", _npy(value))
        huge = np.lib.format.header_data_from_array_1_0(np.zeros(3))
        huge["shape"] = (10**9, 3)
        stream = _HeaderOnly()
        np.lib.format.write_array_header_1_0(stream, huge)
        archive.writestr("feedforward.npy", stream.data + b"\0" * 64)
    shutil.copytree(folder / "hdir", folder / "bomb_hdir")  # a trial of 64 MB decompressed
    for trial in (folder / "bomb_hdir").glob("*.zip"):
        with zipfile.ZipFile(trial, "a", zipfile.ZIP_DEFLATED) as archive:
            archive.writestr("padding", bytes(2**26))
    return folder


def _npy(value: np.ndarray) -> bytes:
    import io

    stream = io.BytesIO()
    np.save(stream, value)
    return stream.getvalue()


class _HeaderOnly:
    """A stream that collects what numpy's header writer writes."""

    def __init__(self) -> None:
        self.data = b""

    def write(self, data: bytes) -> None:
        self.data += data


@pytest.fixture(autouse=True)
def no_hang() -> Iterator[None]:
    """A case that blocks (a FIFO opened for reading) fails after 30 s instead of hanging."""

    def stop(number: int, frame: object) -> None:
        raise TimeoutError("the case hung")

    previous = signal.signal(signal.SIGALRM, stop)
    signal.alarm(30)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def run_case(argv: list[str], folder: Path, capsys) -> tuple[int, list[str], str]:
    """Run ``argv`` ({D}: the inputs' folder); (exit code, stderr's lines but warnings,
    stdout), checking that no input changed."""
    before = sha256_of(folder)
    status = main([a.replace("{D}", str(folder)) for a in argv])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    after = sha256_of(folder)
    assert {k: after.get(k) for k in before} == before  # inputs unchanged
    lines = [line for line in captured.err.splitlines() if not line.startswith("warning: ")]
    return status, lines, captured.out


CHECK = ["check-gains", "--fs", FS, *GAINS, "--L", "0.5"]
STEP = ["learn-step", "--state", "{D}/s.npz", "--out", "{D}/m.csv"]
NOT_REGULAR = "is not a regular file: it is"

# (case, argv, start of the one line on stderr, ILIC_MEMORY_BUDGET or None); exit code 2
CASES = [
    # inputs that are not regular files: refused, never opened for reading (no hang)
    ("trajectory is a FIFO", [*CHECK, "--trajectory", "{D}/fifo.csv"],
     f"error: trajectory file {{D}}/fifo.csv {NOT_REGULAR} a FIFO", None),
    ("history trajectory is a FIFO", [*CHECK, "--trajectory", "{D}/fifo.npz"],
     f"error: history file {{D}}/fifo.npz {NOT_REGULAR} a FIFO", None),
    ("trajectory is /dev/zero", [*CHECK, "--trajectory", "/dev/zero"],
     f"error: trajectory file /dev/zero {NOT_REGULAR} a character device", None),
    ("trajectory is a socket", [*CHECK, "--trajectory", "{D}/sock.csv"],
     f"error: trajectory file {{D}}/sock.csv {NOT_REGULAR} a socket", None),
    ("history.json is a FIFO", [*CHECK, "--trajectory", "{D}/fifo_hdir"],
     f"error: history manifest {{D}}/fifo_hdir/history.json {NOT_REGULAR} a FIFO", None),
    ("log is a FIFO", [*STEP, "--log", "{D}/fifo.csv"],
     f"error: log file {{D}}/fifo.csv {NOT_REGULAR} a FIFO", None),
    ("log is /dev/zero", [*STEP, "--log", "/dev/zero"],
     f"error: log file /dev/zero {NOT_REGULAR} a character device", None),
    ("MCAP log is a FIFO", [*STEP, "--log", "{D}/fifo.mcap", "--joint-states", "/j",
     "--wrench", "/w"], f"error: bag {{D}}/fifo.mcap {NOT_REGULAR} a FIFO", None),
    ("bag folder holds a FIFO", [*STEP, "--log", "{D}/bag", "--joint-states", "/j",
     "--wrench", "/w"], f"error: bag's file {{D}}/bag/metadata.yaml {NOT_REGULAR} a FIFO", None),
    ("learn-step's state is a FIFO", ["learn-step", "--state", "{D}/fifo.npz", "--log",
     "{D}/fifo.csv", "--out", "{D}/m.csv"],
     f"error: learner state {{D}}/fifo.npz {NOT_REGULAR} a FIFO", None),
    ("learn-step's state is /dev/zero", ["learn-step", "--state", "/dev/zero", "--log",
     "{D}/fifo.csv", "--out", "{D}/m.csv"],
     f"error: learner state /dev/zero {NOT_REGULAR} a character device", None),
    ("state is a FIFO", ["learn-status", "{D}/fifo.npz"],
     f"error: learner state {{D}}/fifo.npz {NOT_REGULAR} a FIFO", None),
    ("state is /dev/zero", ["learn-status", "/dev/zero"],
     f"error: learner state /dev/zero {NOT_REGULAR} a character device", None),
    ("experiment is a FIFO", ["simulate", "{D}/fifo.toml", "--log-out", "{D}/l.csv"],
     f"error: experiment file {{D}}/fifo.toml {NOT_REGULAR} a FIFO", None),
    ("experiment is /dev/zero", ["simulate", "/dev/zero", "--log-out", "{D}/l.csv"],
     f"error: experiment file /dev/zero {NOT_REGULAR} a character device", None),
    ("reference.file is /dev/zero", ["simulate", "{D}/ref_zero.toml", "--log-out",
     "{D}/l.csv"], "error: {D}/ref_zero.toml, line ", None),
    ("reference.file is a FIFO", ["simulate", "{D}/ref_fifo.toml", "--log-out", "{D}/l.csv"],
     "error: {D}/ref_fifo.toml, line ", None),
    ("reference.file is a directory", ["simulate", "{D}/ref_dir.toml", "--log-out",
     "{D}/l.csv"], "error: {D}/ref_dir.toml, line ", None),
    ("feedforward is a FIFO", ["simulate", "{D}/exp.toml", "--feedforward", "{D}/fifo.csv",
     "--log-out", "{D}/l.csv"], f"error: feedforward file {{D}}/fifo.csv {NOT_REGULAR} a FIFO",
     None),
    ("feedforward is a directory", ["simulate", "{D}/exp.toml", "--feedforward", "{D}/empty",
     "--log-out", "{D}/l.csv"],
     f"error: feedforward file {{D}}/empty {NOT_REGULAR} a directory", None),
    ("sweep file is a FIFO", ["sweep", "{D}/fifo.toml"],
     f"error: sweep file {{D}}/fifo.toml {NOT_REGULAR} a FIFO", None),
    ("URDF is a FIFO", ["robot-info", "{D}/fifo.urdf"], "error: URDF path is not a file", None),
    # nested too deeply to parse
    ("experiment: arrays nested 1e5 deep", ["simulate", "{D}/deep_array.toml", "--log-out",
     "{D}/l.csv"], "error: {D}/deep_array.toml: not valid TOML: nested deeper than", None),
    ("experiment: tables nested 1e5 deep", ["simulate", "{D}/deep_table.toml", "--log-out",
     "{D}/l.csv"], "error: {D}/deep_table.toml: not valid TOML: nested deeper than", None),
    ("sweep: nested 1e5 deep", ["sweep", "{D}/deep_sweep.toml"],
     "error: {D}/deep_sweep.toml: not valid TOML: nested deeper than", None),
    ("history.json nested 1e5 deep", [*CHECK, "--trajectory", "{D}/deep_hdir"],
     "error: {D}/deep_hdir/history.json is not a readable ilic history: nested deeper", None),
    ("state.json nested 1e5 deep", ["learn-status", "{D}/deep_state.npz"],
     "error: {D}/deep_state.npz is not a readable learner state (truncated?): nested", None),
    ("--set nested 1e5 deep", ["sweep", "tt3000_map", "--dry-run", "--set",
     "trials=" + "[" * DEEP + "]" * DEEP], "error: ", None),
    # beyond the memory budget: refused before anything is read
    ("a 10 GB log with --resample", [*STEP, "--log", "{D}/big.csv", "--resample"],
     "error: reading log file {D}/big.csv (10737418240 bytes) would need about 21.5 GB, above "
     "the memory budget of 52.4 MB", "50M"),
    ("a 10 GB trajectory", [*CHECK, "--trajectory", "{D}/big.csv"],
     "error: reading trajectory file {D}/big.csv (10737418240 bytes) would need about", "50M"),
    ("a 10 GB reference.file", ["simulate", "{D}/ref_big.toml", "--log-out", "{D}/l.csv"],
     "error: {D}/ref_big.toml, line ", "50M"),
    ("a history trial of 64 MB decompressed", [*CHECK, "--trajectory", "{D}/bomb_hdir",
     "--trial", "1"], "error: reading trial 1 of {D}/bomb_hdir/trial-000001-", "50M"),
    ("an .npz declaring a 24 GB array", ["learn-status", "{D}/huge_state.npz"],
     "error: reading learner state {D}/huge_state.npz would need about 24 GB", "50M"),
    # outputs in wrong places
    ("learn-step --out is the state's lock", [*STEP[:3], "--log", "{D}/log.csv", "--out",
     "{D}/s.npz.lock"], "error: --out {D}/s.npz.lock is the lock file of {D}/s.npz", None),
    ("simulate --log-out is a lock", ["simulate", "{D}/exp.toml", "--log-out",
     "{D}/s.npz.lock"], "error: --log-out {D}/s.npz.lock is the lock file of {D}/s.npz", None),
    ("--log-out DIR/", ["simulate", "{D}/exp.toml", "--log-out", "{D}/new/"],
     "error: cannot write --log-out {D}/new/: it names a folder", None),
    ("learn-step --out DIR/", [*STEP[:3], "--log", "{D}/log.csv", "--out", "{D}/new/"],
     "error: cannot write --out {D}/new/: it names a folder", None),
    ("--log-out is a FIFO", ["simulate", "{D}/exp.toml", "--log-out", "{D}/fifo.csv"],
     "error: cannot write --log-out {D}/fifo.csv: it is a FIFO (named pipe), not a regular",
     None),
    ("--profile is a device", [*CHECK, "--trajectory", "{D}/t.csv", "--profile", "{D}/null"],
     "error: cannot write --profile {D}/null: it is a", None),
    ("learn-init --out is a socket", ["learn-init", "--trajectory", "{D}/t.csv", "--fs", FS,
     *GAINS, "--L", "0.5", "--out", "{D}/sock.csv"],
     "error: cannot write --out {D}/sock.csv: it is a socket, not a regular file", None),
    ("run --out in /proc", ["run", "{D}/exp.toml", "--trials", "1", "--no-figures",
     "--no-viewer", "--no-progress", "--out", "/proc/ilic/r"],
     "error: cannot make the folder /proc/ilic/r: No such file or directory", None),
    ("--log-out DIR/.", ["simulate", "{D}/exp.toml", "--log-out", "{D}/new/."],
     "error: cannot write --log-out {D}/new/.: it names a folder", None),
    ("check-gains --profile DIR/", [*CHECK, "--trajectory", "{D}/t.csv", "--profile",
     "{D}/new/"], "error: cannot write --profile {D}/new/: it names a folder", None),
]  # fmt: skip


@pytest.mark.parametrize(("case", "argv", "message", "budget"), CASES, ids=[c[0] for c in CASES])
def test_hostile_input_or_output(case, argv, message, budget, inputs, capsys, monkeypatch):
    """Exit 2, one line (the expected one), no traceback, inputs unchanged, no hang."""
    if budget:
        monkeypatch.setenv("ILIC_MEMORY_BUDGET", budget)
    status, lines, _ = run_case(argv, inputs, capsys)
    assert status == 2, (case, lines)
    assert len(lines) == 1 and lines[0].startswith(message.replace("{D}", str(inputs))), lines
    assert not (inputs / "new").exists()  # DIR/ is never written as a file named DIR
    for name in ("fifo.csv", "null", "sock.csv"):  # outputs never replace what is not a file
        assert not (inputs / name).is_file()


# -- outputs on a read-only filesystem ------------------------------------------------------
@pytest.fixture(scope="module")
def read_only(tmp_path_factory) -> Iterator[Path]:
    """A read-only tmpfs (needs mount, as root); else the test is skipped."""
    folder = tmp_path_factory.mktemp("read_only")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1M", "tmpfs", str(folder)],
                          capture_output=True, check=False)  # fmt: skip
    if done.returncode != 0:
        pytest.skip("cannot mount a read-only tmpfs here (the cleanup is also tested without)")
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], check=False)


READ_ONLY = [
    ("simulate --log-out", ["simulate", "{D}/exp.toml", "--log-out", "{R}/l.csv"],
     "error: cannot write {R}/l.csv: Read-only file system"),
    ("learn-init --out", ["learn-init", "--trajectory", "{D}/t.csv", "--fs", FS, *GAINS,
     "--L", "0.5", "--out", "{R}/s.npz"], "error: cannot write {R}/s.npz: Read-only file"),
    ("export --out", ["export", "{D}/h.npz", "--out", "{R}/m"],
     "error: cannot write {R}/m.csv: Read-only file system"),
    ("check-gains --profile", [*CHECK, "--trajectory", "{D}/t.csv", "--profile", "{R}/p.csv"],
     "error: cannot write {R}/p.csv: Read-only file system"),
    ("learn-step --out", [*STEP[:3], "--log", "{D}/log.csv", "--out", "{R}/m.csv"],
     "error: cannot write {R}/m.csv: Read-only file system"),
    ("run --out", ["run", "{D}/exp.toml", "--trials", "1", "--no-figures", "--no-viewer",
     "--no-progress", "--out", "{R}/r"], "error: cannot make the folder {R}/r: Read-only file"),
]  # fmt: skip


@pytest.mark.parametrize(("case", "argv", "message"), READ_ONLY, ids=[c[0] for c in READ_ONLY])
def test_an_output_on_a_read_only_filesystem(case, argv, message, inputs, read_only, capsys):
    """Exit 2 naming the output, one line; the learner state is unchanged."""
    argv = [a.replace("{R}", str(read_only)) for a in argv]
    status, lines, _ = run_case(argv, inputs, capsys)
    assert status == 2, (case, lines)
    expected = message.replace("{R}", str(read_only)).replace("{D}", str(inputs))
    assert len(lines) == 1 and lines[0].startswith(expected), lines
    assert str(read_only) in lines[0]


def test_a_cleanup_that_fails_never_hides_the_error(tmp_path, monkeypatch) -> None:
    """Where the temporary file cannot be made nor removed (a read-only filesystem), the
    OutputError names the target, not the cleanup's second error."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    monkeypatch.setattr(ilic_files.os, "open", refuse)
    monkeypatch.setattr(ilic_files.os, "unlink", refuse)
    with pytest.raises(OutputError, match=rf"^cannot write {tmp_path}/x: Read-only file system$"):
        write_atomically(tmp_path / "x", lambda stream: stream.write(b"x"))


# -- file names at the filesystem's limit ----------------------------------------------------
def test_a_250_character_name_is_written(inputs, tmp_path, capsys) -> None:
    """A legal name of 250 characters (its temporary name shortened); nothing else is left."""
    out = tmp_path / ("a" * 246 + ".csv")
    status, lines, _ = run_case(["simulate", "{D}/exp.toml", "--log-out", str(out)], inputs,
                                capsys)  # fmt: skip
    assert status == 0, lines
    assert [p.name for p in tmp_path.iterdir()] == [out.name]
    joints = ["joint1", "joint2", "joint3"]
    assert ilic.io.logs.read_log(out, joints, tuple(joints)).samples == 3600


def test_a_long_names_stale_temporary_is_removed(tmp_path) -> None:
    """A killed writer's temporary file of a long name is found and removed by the next
    write, and a name of 255 bytes (non-ASCII too) gets a temporary name within the limit."""
    for name in ("b" * 255, "é" * 127, "short.csv"):
        target = tmp_path / name
        temporary = temporary_path(target)
        assert len(os.fsencode(temporary.name)) <= 255
        finished = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                                  capture_output=True, text=True, check=True)  # fmt: skip
        dead = finished.stdout.strip()
        stale = temporary.with_name(temporary.name.replace(f".{os.getpid()}.", f".{dead}."))
        stale.write_bytes(b"left by a killed writer")
        assert remove_stale_temporaries(target) == [stale]
        write_atomically(target, lambda stream: stream.write(b"x"))
        assert sorted(p.name for p in tmp_path.iterdir()) == [target.name]
        target.unlink()


# -- standard output ------------------------------------------------------------------------
def ilic_process(argv: list[str], stdout: object) -> subprocess.CompletedProcess:
    """``python -m ilic.cli ARGV`` on the installed ilic (started outside the repository, whose
    source tree lacks the compiled loop where ilic is installed from it)."""
    return subprocess.run([sys.executable, "-m", "ilic.cli", *argv], stdout=stdout,
                          stderr=subprocess.PIPE, text=True, cwd=tempfile.gettempdir(),
                          timeout=60, check=False)  # fmt: skip


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
@pytest.mark.parametrize("argv", [["robot-info", "tt3000"], ["robot-info", "tt3000", "--json"],
                                  ["--version"], ["--help"]], ids=" ".join)  # fmt: skip
def test_stdout_on_a_full_device(argv) -> None:
    """``ilic ... > /dev/full``: exit 2, one line, no traceback (also not at exit)."""
    with open("/dev/full", "w") as full:
        done = ilic_process(argv, full)
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == ["error: cannot write to standard output: No space left "
                                        "on device"]  # fmt: skip


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_stdout_and_stderr_on_a_full_device() -> None:
    """Nothing can be said, but the exit status is still 2 (not the interpreter's 1 or 120
    of a failed flush at exit)."""
    with open("/dev/full", "w") as full:
        done = subprocess.run([sys.executable, "-m", "ilic.cli", "robot-info", "tt3000"],
                              stdout=full, stderr=full, cwd=tempfile.gettempdir(), timeout=60,
                              check=False)  # fmt: skip
    assert done.returncode == 2


def test_stdout_closed_early_is_a_quiet_sigpipe_exit() -> None:
    """Standard output closed before ilic writes (``ilic ... | head -0``): 141, nothing on
    stderr."""
    read, write = os.pipe()
    os.close(read)
    try:
        done = ilic_process(["robot-info", "tt3000", "--json"], write)
    finally:
        os.close(write)
    assert (done.returncode, done.stderr) == (141, "")


# -- the API --------------------------------------------------------------------------------
def test_history_load_of_hostile_files(inputs) -> None:
    """History.load: deep nesting and a FIFO are HistoryErrors naming the file."""
    with pytest.raises(HistoryError, match="history.json is not a readable ilic history: nest"):
        History.load(inputs / "deep_hdir")
    with pytest.raises(HistoryError, match=f"history file {inputs}/fifo.npz is not a regular"):
        History.load(inputs / "fifo.npz")


def test_json_and_toml_nesting_bound() -> None:
    """Documents nested to the bound read; one level more is a ValueError, not a crash."""
    from ilic.io import strict_json

    bound = strict_json.MAX_NESTING
    assert strict_json.nesting_depth(strict_json.loads("[" * bound + "]" * bound)) == bound
    with pytest.raises(ValueError, match="nested deeper than"):
        strict_json.loads("[" * (bound + 1) + "]" * (bound + 1))
    with pytest.raises(ValueError, match="nested deeper than"):
        strict_json.toml_loads("a = " + "[" * (bound + 1) + "]" * (bound + 1))
    assert json.dumps(strict_json.toml_loads("a = [[1]]")) == '{"a": [[1]]}'


def api_cases(folder: Path) -> list[tuple[str, object, type[Exception], str]]:
    from ilic.experiments.experiment_file import read_experiment_file
    from ilic.io.logs import read_feedforward, read_log
    from ilic.io.text import load_trajectory
    from ilic.learner import LearnerState

    joints = ["joint1", "joint2", "joint3"]
    return [
        ("read_log of a FIFO", lambda: read_log(folder / "fifo.csv", joints, tuple(joints)),
         ilic.errors.LogError, "log file .*fifo.csv is not a regular file: it is a FIFO"),
        ("read_feedforward of /dev/zero", lambda: read_feedforward("/dev/zero", joints),
         ilic.errors.LogError, "feedforward file /dev/zero is not a regular file"),
        ("load_trajectory of a socket", lambda: load_trajectory(folder / "sock.csv", joints),
         ilic.errors.TrajectoryError, "trajectory file .*sock.csv is not a regular file"),
        ("LearnerState.load of a FIFO", lambda: LearnerState.load(folder / "fifo.npz"),
         HistoryError, "learner state .*fifo.npz is not a regular file"),
        ("read_experiment_file of a FIFO", lambda: read_experiment_file(folder / "fifo.toml"),
         ilic.errors.ExperimentFileError, "experiment file .*fifo.toml is not a regular file"),
        ("load_robot of a FIFO", lambda: ilic.load_robot(str(folder / "fifo.urdf")),
         ilic.errors.UrdfError, "URDF path is not a file"),
    ]  # fmt: skip


def test_the_api_refuses_what_is_not_a_regular_file(inputs) -> None:
    """Each reader of the API: an IlicError naming the file, at once."""
    for case, call, error, message in api_cases(inputs):
        with pytest.raises(error, match=message) as raised:
            call()  # type: ignore[operator]
        assert "\n" not in str(raised.value), case


@pytest.mark.parametrize("end", ["\n", "\r\n", "\r"], ids=["LF", "CRLF", "CR"])
def test_a_log_reads_the_same_whatever_its_line_ends(inputs, tmp_path, end) -> None:
    """Rows parsed one at a time (CsvRows) read every line end the csv module reads, and a
    quoted cell."""
    from ilic.io.logs import read_log

    joints = ["joint1", "joint2", "joint3"]
    lines = (inputs / "log.csv").read_text().splitlines()
    lines[0] = lines[0].replace("q_joint1", '"q_joint1"')
    (tmp_path / "log.csv").write_bytes(end.join(lines).encode() + end.encode())
    read = read_log(tmp_path / "log.csv", joints, tuple(joints))
    reference = read_log(inputs / "log.csv", joints, tuple(joints))
    assert read.samples == reference.samples == 60
    assert np.array_equal(read.q, reference.q) and np.array_equal(read.m, reference.m)

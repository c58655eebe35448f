"""The viewer's commands: ``ilic view`` (its bad input, its HTML, the address it serves on)
and ``ilic reproduce --view`` (a taken port stops it before it learns)."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

from signal_support import default_signals
from viz_support import digest, free_port, listening

from ilic.cli.main import main
from ilic.io.history import History

pytest_plugins = ["viz_fixtures"]


def test_view_bad_input_one_line_exit_2_history_untouched(reproduction, tmp_path, capsys):
    out, _, _ = reproduction
    history = out / "history"
    before = digest(history)
    single = tmp_path / "history.npz"  # the same history as one file
    History.load(history).save(single)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(single.read_bytes()[: single.stat().st_size // 2])
    page = tmp_path / "view.html"
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        cases = [
            ([str(tmp_path / "none.npz")], f"error: history file not found: {tmp_path}/none.npz"),
            ([str(truncated)], f"error: {truncated} is not a readable ilic history (truncated?)"),
            ([str(history), "--robot", "ur5"],
             f"error: {history} was recorded on robot 'tt3000' (3 joints: joint1, joint2, "
             "joint3), not on robot 'ur5' (6 joints: shoulder_pan_joint"),
            ([str(history), "--trials", "0,5"],
             "error: trial 5 does not exist: the history has trials 0..1"),
            ([str(history), "--trials", "first"],
             "error: --trials must be comma-separated trial numbers (e.g. 0,5,-1), got 'first'"),
            ([str(single), "--html", str(single)],
             f"error: --html {single} is the input HISTORY {single}: an output never replaces"),
            ([str(history), "--side-by-side", "--trials", "0,1,0,1,0,1,0"],
             "error: side by side shows at most 6 trials, got 7"),
            ([str(history), "--frame", "tool0"], "error: robot 'tt3000' has no frame 'tool0'"),
        ]  # fmt: skip
        for argv, message in cases:
            extra = [] if "--html" in argv else ["--html", str(page)]
            assert main(["view", *argv, *extra]) == 2, argv
            err = capsys.readouterr().err
            assert err.startswith(message) and err.count("\n") == 1, (argv, err)
        assert main(["view", str(history), "--port", str(port)]) == 2
        err = capsys.readouterr().err
        assert err == f"error: port {port} on 127.0.0.1 is in use; choose another port\n"
        for argv, message in (
            (["--port", "70000"], "error: --port must be in 1..65535, got 70000\n"),
            (["--host", "no-such-host.invalid"],
             "error: host 'no-such-host.invalid' is not a name or an address of this machine: "),
            (["--host", "192.0.2.1"], "error: cannot listen on 192.0.2.1 (192.0.2.1): "),
        ):  # fmt: skip
            assert main(["view", str(history), *argv]) == 2, argv
            err = capsys.readouterr().err
            assert err.startswith(message) and err.count("\n") == 1, (argv, err)
    assert not page.exists() and digest(history) == before


def test_view_writes_html(reproduction, tmp_path, capsys) -> None:
    out, _, _ = reproduction
    history = out / "history"
    before = digest(history)
    page = tmp_path / "first_last.html"
    assert main(["view", str(history), "--side-by-side", "--html", str(page), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["html"] == str(page) and summary["bytes"] == page.stat().st_size
    assert summary["trials"] == [0, 1] and summary["layout"] == "side-by-side"
    assert main(["view", str(history), "--trials", "-1", "--html", str(page)]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {page} (")
    assert digest(history) == before


def children(pid: int) -> list[int]:
    return [int(p) for p in open(f"/proc/{pid}/task/{pid}/children").read().split()]


def test_view_on_another_host_says_so_and_listens_there(reproduction) -> None:
    """``--host 0.0.0.0``: a warning on stderr, and the server process listens on 0.0.0.0
    (its web port) and 127.0.0.1 (ZeroMQ): read from /proc, not from what it prints."""
    out, _, _ = reproduction
    port = free_port()
    viewer = subprocess.Popen(
        [sys.executable, "-m", "ilic.cli", "view", str(out / "history"), "--port", str(port),
         "--host", "0.0.0.0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=out,
        preexec_fn=default_signals,
    )  # fmt: skip
    try:
        line = viewer.stdout.readline()
        assert line.startswith(f"viewer at http://0.0.0.0:{port}/static/"), line
        (server,) = children(viewer.pid)
        sockets = listening(server)
        assert ("0.0.0.0", port) in sockets
        assert [a for a, p in sockets if p != port] == ["127.0.0.1"]  # ZeroMQ, loopback only
    finally:
        viewer.terminate()
        assert viewer.wait(30) == 0
    err = viewer.stderr.read()
    assert err.startswith(
        "warning: --host 0.0.0.0 (0.0.0.0) is not a loopback address: anyone who can reach "
        "this machine can open the page and watch\n"
    ), err


def test_reproduce_view_on_a_taken_port_stops_before_learning(tmp_path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        start = time.monotonic()
        run = subprocess.run(
            [sys.executable, "-m", "ilic.cli", "reproduce", "tt3000", "--view", "--port",
             str(port), "--out", str(tmp_path / "out"), "--no-progress"],
            capture_output=True, text=True, cwd=tmp_path,
        )  # fmt: skip
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr == f"error: port {port} on 127.0.0.1 is in use; choose another port\n"
    assert not (tmp_path / "out").exists()  # nothing learned, nothing written
    assert time.monotonic() - start < 60  # (a bound on a hang, not a speed claim)

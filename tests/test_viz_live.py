"""The live page: ``ilic view`` serves the same page as the offline file; a learning run
with a :class:`~ilic.viz.live.LiveView` (``on_trial``) or ``ilic reproduce --view`` shows
each trial in the browser as it finishes."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time

import pytest
import umsgpack
from signal_support import default_signals
from viz_support import check_tt3000, contact_time, free_port, pane, screenshot

from ilic import viz
from ilic.cli.main import main
from ilic.errors import InputError
from ilic.experiments import tt3000_paper
from ilic.io.history import History
from ilic.learning import learn, new_history
from ilic.viz.live import LiveView

pytest_plugins = ["viz_fixtures"]


def settled(browser) -> None:
    """Wait until the page stops receiving (the server has sent all it holds)."""
    received = [-1]
    while received[-3:] != [received[-1]] * 3:
        time.sleep(0.2)
        received.append(browser.evaluate("viewer.num_messages_received"))
    browser.frames()


def test_learn_calls_on_trial_after_each_trial() -> None:
    experiment = tt3000_paper()
    seen = []
    history = learn(experiment.setup, experiment.law, 3, progress=False,
                    on_trial=lambda h: seen.append((len(h), h.trials[-1])))  # fmt: skip
    assert [n for n, _ in seen] == [1, 2, 3]
    assert [record for _, record in seen] == history.trials
    with pytest.raises(InputError, match=r"^on_trial must be a function of the history, got 3$"):
        learn(experiment.setup, experiment.law, 1, progress=False, on_trial=3)


def test_ilic_view_serves_the_same_page(reproduction, browser) -> None:
    out, _, history = reproduction
    port = free_port()
    viewer = subprocess.Popen(
        [sys.executable, "-m", "ilic.cli", "view", str(out / "history"), "--port", str(port),
         "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        cwd=out,  # the installed ilic, not a source checkout in the working directory
        preexec_fn=default_signals,
    )  # fmt: skip
    try:
        lines = []
        while not lines or lines[-1] != "}":
            line = viewer.stdout.readline()
            assert line, viewer.stderr.read()
            lines.append(line.rstrip())
        url = json.loads("\n".join(lines))["url"]
        assert url == f"http://127.0.0.1:{port}/static/"
        assert main(["view", str(out / "history"), "--port", str(port)]) == 2  # taken
        scene = viz.animate(history, modes=False)
        t, index = contact_time(history)
        browser.load(f"{url}#t={t}&hide=ghost", ready="document.body.dataset.ilicMode")
        settled(browser)
        assert browser.errors == []
        assert all(r.startswith((url, "data:")) for r in browser.requests), browser.requests
        full = screenshot(browser)
        # the same page as the file: the trial list, the plots, the other layout
        assert browser.evaluate("document.querySelectorAll('#ilic-list tbody tr').length") == 2
        assert browser.evaluate("document.body.dataset.ilicMode") == "sequence"
        assert not browser.evaluate("document.querySelector('[data-mode=pair]').disabled")
        assert browser.evaluate("document.body.dataset.ilicPlotted") == "0"
        browser.load(f"{url}#t={t}&hide=ghost,robot", ready="document.body.dataset.ilicMode")
        settled(browser)
        check_tt3000(full, screenshot(browser), scene, pane(browser), history[0].q[index])
    finally:
        viewer.send_signal(signal.SIGINT)
        assert viewer.wait(30) == 0
    assert "viewer stopped" in viewer.stderr.read()
    with socket.socket() as free:
        free.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        free.bind(("127.0.0.1", port))  # the server is gone with the viewer


def test_a_live_view_shows_each_trial_as_it_finishes(browser) -> None:
    experiment = tt3000_paper()
    history = new_history(experiment.setup, experiment.law, experiment.ideal())
    sent: list[list[tuple[str, str, bytes]]] = []
    with LiveView() as view:
        assert view.url.startswith("http://127.0.0.1:") and view.loopback
        send = view.server.send
        view.server.send = lambda commands: (sent.append(list(commands)), send(commands))[1]
        browser.load(view.url)  # before the first trial
        assert browser.evaluate("document.body.dataset.ilicTrials") is None
        on_page = []

        def on_trial(h: History) -> None:
            view.add(h)
            browser.wait_for(f"document.body.dataset.ilicTrials === '{len(h)}'", 60)
            on_page.append(browser.evaluate(
                "[document.querySelectorAll('#ilic-list tbody tr').length,"
                " document.body.dataset.ilicMode, document.body.dataset.ilicPlotted]"))  # fmt: skip

        history = learn(experiment.setup, experiment.law, 3, history=history, progress=False,
                        on_trial=on_trial)  # fmt: skip
        # each trial arrived while the page was open, and the page followed the newest
        assert on_page == [[1, "latest", "0"], [2, "latest", "1"], [3, "latest", "2"]]
        assert browser.evaluate("document.querySelector('[data-mode=pair]').disabled") is True
        view.finish(history)
        browser.wait_for("!document.querySelector('[data-mode=pair]').disabled", 60)
        assert "the run has finished" in browser.evaluate("document.getElementById('ilic-head')"
                                                          ".innerText")  # fmt: skip
        browser.evaluate("document.querySelector('[data-mode=pair]').click()")
        browser.wait_for("document.body.dataset.ilicTrial === '0,2'")
        assert browser.errors == []
    # what went over the wire: the arm's meshes once, each trial's traces once
    objects = [[c[1] for c in batch if c[0] == "set_object"] for batch in sent]
    arm = [p for p in objects[0] if p.startswith("/meshcat/ilic/arm/robot/")]
    assert arm and not any(p.startswith("/meshcat/ilic/arm/robot/") for p in objects[1])
    traces = [[c[1] for c in batch if c[1].startswith("/ilic/trace/")] for batch in sent]
    assert traces[:3] == [["/ilic/trace/0"], ["/ilic/trace/1"], ["/ilic/trace/2"]]
    infos = [umsgpack.unpackb(c[2])["value"] for b in sent for c in b if c[1] == "/ilic/info"]
    assert [info["trials"] for info in infos] == [[0], [0, 1], [0, 1, 2]]
    assert all(info["live"] for info in infos)


def next_line(process: subprocess.Popen, start: str) -> str:
    """The next line of the process's stderr that begins with ``start`` (a warning may come
    before it)."""
    for line in process.stderr:
        if line.startswith(start):
            return line
    raise AssertionError(f"no line begins with {start!r}")


def test_reproduce_view_shows_the_run_live(browser, tmp_path) -> None:
    """``ilic reproduce tt3000 --view``: the page is up before the first trial (the run is
    held with SIGSTOP while the page loads), receives the trials as they finish, and stays
    after the last until Ctrl-C."""
    port = free_port()
    run = subprocess.Popen(
        [sys.executable, "-m", "ilic.cli", "reproduce", "tt3000", "--trials", "4", "--view",
         "--port", str(port), "--out", str(tmp_path / "out"), "--no-progress", "--json"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
        preexec_fn=default_signals,
    )  # fmt: skip
    try:
        line = next_line(run, "live view at ")
        assert line == f"live view at http://127.0.0.1:{port}/static/\n", line
        run.send_signal(signal.SIGSTOP)  # the run waits while the page loads
        browser.load(f"http://127.0.0.1:{port}/static/")
        settled(browser)
        before = int(browser.evaluate("document.body.dataset.ilicTrials || '0'"))
        run.send_signal(signal.SIGCONT)
        browser.wait_for("document.body.dataset.ilicTrials === '4'", 300)
        browser.wait_for("!document.querySelector('[data-mode=pair]').disabled", 120)
        assert before < 4  # so at least one trial came while the page was open
        assert browser.errors == []
        rows = browser.evaluate("document.querySelectorAll('#ilic-list tbody tr').length")
        assert rows == 4 and browser.evaluate("document.body.dataset.ilicPlotted") == "3"
        stays = next_line(run, "the live page stays at ")
        assert stays == f"the live page stays at http://127.0.0.1:{port}/static/; Ctrl-C stops it\n"
    finally:
        run.send_signal(signal.SIGCONT)
        run.send_signal(signal.SIGINT)
        out, err = run.communicate(timeout=60)
    assert run.returncode == 0, err
    assert json.loads(out)["trials"][-1]["trial"] == 3 and err.endswith("viewer stopped\n")
    assert len(History.load(tmp_path / "out" / "history")) == 4

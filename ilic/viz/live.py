"""A learning run watched in the browser as it goes (:class:`LiveView`): the viewer's page,
served on localhost before the first trial, receives each trial as it finishes.

    with LiveView(port=7000) as view:        # fails here, before learning, if 7000 is taken
        print(view.url)
        history = learn(setup, law, 25, on_trial=view.add)
        view.finish(history)                 # adds the first-vs-last view
        view.wait()                          # serve until Ctrl-C

Each :meth:`LiveView.add` sends only what changed: the new trial's key frames (the arm's
meshes go once), the trial list and the new trial's traces. The camera, the arms' place and
the force arrow's scale are fixed by the first trial, so the picture does not jump.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import time
import warnings
import webbrowser
from typing import Any

from ilic.errors import IlicError, InputError, ViewerError
from ilic.io.history import History
from ilic.robot import RobotModel
from ilic.viz.builder import Builder, Ghost, animate, companion_trials
from ilic.viz.camera import View
from ilic.viz.server import MeshcatServer, is_loopback, start_server
from ilic.viz.source import robot_for_history
from ilic.viz.traces import data_command, envelope_index, reference_traces, trial_traces


class LiveView:
    """The viewer's page for a learning run in progress, on ``host:port`` (the first free
    port from 7000 when None; 127.0.0.1 unless told otherwise).

    :meth:`open` starts the server (a taken port is a ViewerError, raised before any
    trial), :meth:`add` is the ``on_trial`` callback of :func:`ilic.learn`, :meth:`finish`
    says the run is over (and adds the first and the last trial side by side), :meth:`wait`
    serves until Ctrl-C or SIGTERM, :meth:`close` stops the server. Options as
    :func:`ilic.viz.animate`. A viewer that fails while learning goes on warns once and
    stops updating: it never stops the run.
    """

    def __init__(
        self,
        port: int | None = None,
        *,
        host: str = "127.0.0.1",
        open_browser: bool = False,
        ghost: Ghost = "auto",
        fps: float = 30.0,
        robot: str | os.PathLike | RobotModel | None = None,
        contact_frame: str | None = None,
    ) -> None:
        if port is not None and (isinstance(port, bool) or not isinstance(port, int)
                                 or not 0 <= port <= 65535):  # fmt: skip
            raise InputError(f"port must be an integer in 0..65535 or None (the first free "
                             f"port from 7000), got {port!r}")  # fmt: skip
        if not isinstance(host, str) or not host:
            raise InputError(f"host must be a host name or address, got {host!r}")
        if not isinstance(open_browser, bool):
            raise InputError(f"open_browser must be True or False, got {open_browser!r}")
        if ghost not in ("auto", "ideal", "reference", "none"):
            raise InputError(f"ghost must be 'auto', 'ideal', 'reference' or 'none', got {ghost!r}")
        if isinstance(fps, bool) or not (isinstance(fps, int | float) and 0 < fps < float("inf")):
            raise InputError(f"fps must be a positive number [Hz], got {fps!r}")
        if robot is not None and not isinstance(robot, str | os.PathLike | RobotModel):
            raise InputError(f"robot must be a robot's name, a URDF path or a RobotModel, got "
                             f"{type(robot).__name__} {robot!r}")  # fmt: skip
        if contact_frame is not None and not isinstance(contact_frame, str):
            raise InputError(f"contact_frame must be a frame's name, got {contact_frame!r}")
        self.port, self.host, self.open_browser = port, host, open_browser
        self.options = {"ghost": ghost, "fps": fps, "contact_frame": contact_frame}
        self.robot = robot
        self.server: MeshcatServer | None = None
        self.model: RobotModel | None = None
        self.view: View | None = None
        self.cache: dict[int, Any] = {}
        self.sent_objects: dict[str, bytes] = {}
        self.sent_traces: set[int] = set()
        self.trials = 0
        self.failed: str | None = None

    @property
    def url(self) -> str:
        """The page's address (ViewerError if the view is not open)."""
        if self.server is None:
            raise ViewerError("the live view is not open")
        return self.server.url

    @property
    def loopback(self) -> bool:
        """Whether the page is reachable from this machine only."""
        return is_loopback(self.host)

    def open(self) -> str:
        """Start the server and return the page's URL; a taken port is a ViewerError."""
        if self.server is None:
            self.server = start_server(self.port, host=self.host)
            status = {"state": "waiting", "message": "waiting for the first trial"}
            self._send([data_command("status", status)])
            if self.open_browser:
                webbrowser.open(self.server.url, new=2)
        return self.server.url

    def add(self, history: History) -> None:
        """Show every trial of ``history`` (called after each trial: only the new ones are
        sent)."""
        if self.server is None:
            self.open()
        if self.failed is not None or not len(history):
            return
        try:
            self._add(history)
        except (IlicError, OSError) as e:
            self.failed = str(e)
            warnings.warn(f"the live view stopped updating: {e}", stacklevel=2)

    def _add(self, history: History) -> None:
        if self.model is None:
            self.model = robot_for_history(history, self.robot)
        options = self.options
        ghost, fps, frame = options["ghost"], options["fps"], options["contact_frame"]
        trials = list(range(len(history)))
        builder = Builder(history, self.model, trials, "sequence", ghost, float(fps), frame,
                          cache=self.cache, view=self.view, with_data=False)  # fmt: skip
        scene = builder.build()
        self.view = self.view or scene.view
        commands = []
        for command in scene.commands:
            kind, path, data = command
            if kind == "set_object":
                if self.sent_objects.get(path) == data:
                    continue  # the same object, already on the page (the arm's meshes)
                self.sent_objects[path] = data
            commands.append(command)
        edges = envelope_index(len(history.time))
        if not self.sent_traces:
            commands.append(data_command("reference", reference_traces(history, edges)))
        for k in trials:
            if k not in self.sent_traces:
                commands.append(data_command(f"trace/{k}", trial_traces(history, k, edges)))
                self.sent_traces.add(k)
        commands.append(data_command("info", {**scene.info, "live": True}))
        commands.append(
            data_command(
                "status",
                {"state": "learning", "message": f"learning: trial {len(history) - 1} finished"},
            )
        )
        self._send(commands)
        self.trials = len(history)

    def finish(self, history: History | None = None, message: str = "the run has finished") -> None:
        """Say the run is over; with ``history``, add its first and last trials side by side
        (the page's "first vs last")."""
        if self.server is None or self.failed is not None:
            return
        try:
            commands = []
            if history is not None and len(history) and self.model is not None:
                trials = list(range(len(history)))
                pair = companion_trials(trials, "sequence")
                if pair is not None:
                    scene = animate(history, pair, layout="side-by-side", robot=self.model,
                                    modes=False, **self.options)  # fmt: skip
                    commands += scene.as_companion()
            commands.append(data_command("status", {"state": "finished", "message": message}))
            self._send(commands)
        except (IlicError, OSError) as e:
            self.failed = str(e)
            warnings.warn(f"the live view stopped updating: {e}", stacklevel=2)

    def wait(self) -> None:
        """Serve until Ctrl-C or SIGTERM (or until the server stops)."""
        if self.server is None:
            return

        def stop(signum: int, frame: Any) -> None:
            raise KeyboardInterrupt

        # SIGINT too: a shell's background job starts with SIGINT ignored
        previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
        try:
            while self.server.running:
                time.sleep(0.2)
            print("error: the viewer's server stopped", file=sys.stderr)
        except KeyboardInterrupt:
            pass
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

    def close(self) -> None:
        """Stop the server (idempotent)."""
        if self.server is not None:
            with contextlib.suppress(Exception):
                self.server.close()

    def _send(self, commands: list[tuple[str, str, bytes]]) -> None:
        assert self.server is not None
        self.server.send(commands)

    def __enter__(self) -> LiveView:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        where = self.server.url if self.server is not None else "not open"
        return f"LiveView({where}, trials={self.trials})"

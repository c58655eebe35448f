"""A scene of learning trials (:class:`Scene`): the Meshcat commands that draw and animate
it, what the page shows beside it (overlay, trial list, plots), and optionally the same
trials in the other layout (its ``companion``), which the page switches to.
:func:`ilic.viz.animate` builds one from a history.

A scene is written as one self-contained HTML file (:meth:`Scene.save_html`: no server and
no network, see :mod:`ilic.viz.document`) or served on localhost (:meth:`Scene.serve`, see
:mod:`ilic.viz.server`); both pages are the same page, fed the same :meth:`Scene.stream`.
"""

from __future__ import annotations

import html as html_text
import os
import webbrowser
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ilic.errors import InputError
from ilic.viz.camera import View
from ilic.viz.document import page_html
from ilic.viz.server import MeshcatServer, start_server
from ilic.viz.traces import data_command

Command = tuple[str, str, bytes]


@dataclass(frozen=True)
class Scene:
    """A Meshcat scene of trials: the commands that draw it and the animation that plays it.

    ``camera_position`` and ``view_center`` are world points [m] (z up): the camera looks
    from the first at the second, with a vertical field of view of :data:`CAMERA_FOV`.
    ``offsets`` gives each arm's displacement in the world [m] (side by side), ``info``
    what the page shows beside the scene, ``stats`` the sizes (key frames, tracks,
    duration). ``data`` holds the page's plotted signals (:mod:`ilic.viz.traces`), ``view``
    the camera and arms' placement, ``companion`` the other layout's scene, if any.
    """

    commands: tuple[Command, ...] = field(repr=False)
    info: dict[str, Any] = field(repr=False)
    camera_position: np.ndarray
    view_center: np.ndarray
    offsets: dict[str, np.ndarray]
    stats: dict[str, Any]
    data: tuple[Command, ...] = field(default=(), repr=False)
    view: View | None = field(default=None, repr=False)
    companion: Scene | None = field(default=None, repr=False)

    def with_companion(self, companion: Scene | None) -> Scene:
        """This scene with ``companion`` as its other layout."""
        return replace(self, companion=companion)

    def stream(self, *, info: bool = False) -> list[Command]:
        """What a page receives, in order: the drawing commands, the page's data (with
        ``info``, the overlay's information too) and the companion: its arms' drawing
        commands, then one data command with its information and its view's commands
        (camera, floor, animation), which the page applies when it switches to it."""
        commands = [*self.commands]
        if info:
            commands.append(data_command("info", self.info))
        commands += self.data
        if self.companion is not None:
            commands += self.companion.as_companion()
        return commands

    def as_companion(self) -> list[Command]:
        """This scene as another one's companion: its arms' drawing commands, then one
        data command with its information and its view's commands."""
        arms, views = self.split()
        bundle = {"info": self.info, "commands": [data for _, _, data in views]}
        return [*arms, data_command("companion", bundle)]

    def split(self) -> tuple[list[Command], list[Command]]:
        """The drawing commands of the arms (under ``/meshcat/ilic/<copy>``) and the others
        (background, camera, floor, the recentring, the animation)."""
        roots = [f"/meshcat/ilic/{copy}" for copy in self.info["copies"]]
        arms, views = [], []
        for command in self.commands:
            path = command[1]
            inside = any(path == root or path.startswith(root + "/") for root in roots)
            (arms if inside else views).append(command)
        return arms, views

    def html(self, title: str | None = None) -> str:
        """One self-contained HTML page that plays the scene offline, with no server.

        Meshcat's viewer bundle (three.js included) and uPlot are inlined; the scene's
        commands are embedded gzip-compressed and unpacked by the browser
        (``DecompressionStream``). URL fragment options: ``#trial=K`` plays trial K,
        ``#mode=trial|sequence|pair`` picks one trial, all in sequence or the companion
        side by side, ``#t=SECONDS`` pauses at that time (within the trial when one is
        picked), ``#axis=NAME`` the plotted axis, ``#plots=0`` hides the plots,
        ``#hide=robot,ghost`` hides parts (robot, ghost, surface, force, paths, labels).
        """
        info = dict(self.info)
        if self.companion is not None:
            info["companion"] = self.companion.info
        return page_html(self.stream(), info, title or self.info["title"])

    def save_html(self, path: str | os.PathLike, title: str | None = None) -> Path:
        """Write :meth:`html` to ``path`` atomically (temp file + rename); returns the path."""
        from ilic.io.files import write_text_atomically

        if not isinstance(path, str | os.PathLike):
            raise InputError(f"path must be a file's path, got {type(path).__name__} {path!r}")
        path = Path(path)
        if path.is_dir():
            raise InputError(f"the HTML output must be a file, {path} is a directory")
        return write_text_atomically(path, self.html(title))

    def serve(
        self, port: int | None = None, *, host: str = "127.0.0.1", open_browser: bool = False
    ) -> MeshcatServer:
        """Start a Meshcat server on ``host:port`` (the first free port from 7000 when None),
        send it the scene and return it; ``server.url`` is the page, ``server.close()`` stops
        it (it also stops when Python exits)."""
        server = start_server(port, host=host)
        try:
            server.send(self.stream(info=True))
        except BaseException:
            server.close()
            raise
        if open_browser:
            webbrowser.open(server.url, new=2)
        return server

    def _repr_html_(self) -> str:
        """The scene inline in a notebook (an iframe holding :meth:`html`)."""
        document = html_text.escape(self.html(), quote=True)
        return (
            '<div style="height: 480px; width: 100%; resize: both; overflow: hidden">'
            f'<iframe srcdoc="{document}" style="width: 100%; height: 100%; border: none">'
            "</iframe></div>"
        )

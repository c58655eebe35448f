"""``--view`` for the commands that learn (``reproduce``, ``run``): the live page opens
before the first trial (a taken port fails there, exit 2), each finished trial is added, and
after the last the page stays until Ctrl-C."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from ilic.cli.common import BadInput
from ilic.cli.view import add_server_options, check_server_options


def add_view_options(parser: argparse.ArgumentParser) -> None:
    """``--view`` and the server's ``--port``, ``--host``, ``--open``."""
    parser.add_argument(
        "--view",
        action="store_true",
        help="watch the trials in the browser as they are learned: the page opens before "
        "the first trial and stays after the last until Ctrl-C",
    )
    add_server_options(parser, prefix="with --view: ")


@contextmanager
def live_view(args: argparse.Namespace) -> Iterator[Any]:
    """The open :class:`ilic.viz.live.LiveView` of ``--view`` (None without it), closed on
    exit. Call :func:`finish` with the summary once learning is done."""
    if not args.view:
        if args.port is not None and not 1 <= args.port <= 65535:  # ignored, but still wrong
            raise BadInput(f"--port must be in 1..65535, got {args.port}")
        yield None
        return
    check_server_options(args)
    from ilic.viz.live import LiveView

    view = LiveView(args.port, host=args.host, open_browser=args.open)
    view.open()
    print(f"live view at {view.url}", file=sys.stderr, flush=True)
    try:
        yield view
    finally:
        view.close()


def on_trial(view: Any) -> Callable[[Any], None] | None:
    """What :func:`ilic.learn` calls after each trial: add it to the live page."""
    return None if view is None else view.add


def finish(view: Any, summary: dict[str, Any]) -> None:
    """Show the finished run and keep the page until Ctrl-C."""
    if view is None:
        return
    from ilic.io.history import History

    view.finish(History.load(summary["history"]))
    print(f"the live page stays at {view.url}; Ctrl-C stops it", file=sys.stderr, flush=True)
    view.wait()
    print("viewer stopped", file=sys.stderr)

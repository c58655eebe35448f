"""Watch trials in a browser: a page served on localhost, or one offline HTML file.

Usage: ``ilic view HISTORY``. The page plays one trial, all of them in sequence, or the
first and the last side by side; it lists every trial with its figures and plots the
selected one's signals. The server listens on 127.0.0.1 unless --host says otherwise.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ilic.cli.common import (
    EXIT_OK,
    BadInput,
    check_outputs,
    command_parser,
    print_json,
    robot_input,
)
from ilic.errors import ViewerError

NAME = "view"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``ilic view``."""
    parser = command_parser(subparsers, NAME, __doc__)
    parser.add_argument("history", help="a history file, e.g. out/tt3000/history.npz")
    parser.add_argument("--trials", help="trials to show, e.g. 0,5,-1 (default: all, or "
                        "the first and the last side by side)")  # fmt: skip
    parser.add_argument("--side-by-side", action="store_true",
                        help="play the trials at once, on arms next to each other")  # fmt: skip
    parser.add_argument(
        "--ghost",
        choices=["auto", "ideal", "reference", "none"],
        default="auto",
        help="translucent ghost of X_e or of the reference (default auto)",
    )
    parser.add_argument("--robot", help="the robot (name or URDF) if not the history's own")
    parser.add_argument("--frame", help="frame of the force arrow and paths")
    parser.add_argument("--fps", type=float, default=30.0, help="display rate [Hz] (default 30)")
    parser.add_argument("--html", help="write one self-contained offline HTML file instead")
    add_server_options(parser)
    parser.add_argument("--json", action="store_true", help="print JSON")
    return parser


def add_server_options(parser: argparse.ArgumentParser, prefix: str = "") -> None:
    """``--port``, ``--host`` and ``--open`` of a command that serves the viewer's page."""
    parser.add_argument("--port", type=int, help=f"{prefix}web port (default: the first free "
                        "from 7000)")  # fmt: skip
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help=f"{prefix}address to listen on; anything but a loopback address lets other "
        "machines watch (a warning says so)",
    )
    parser.add_argument("--open", action="store_true", help=f"{prefix}open the page in the "
                        "web browser")  # fmt: skip


def check_server_options(args: argparse.Namespace) -> None:
    """Bad ``--port`` or ``--host``: one line, exit 2; a host other machines reach: a
    warning on stderr."""
    if args.port is not None and not 1 <= args.port <= 65535:
        raise BadInput(f"--port must be in 1..65535, got {args.port}")
    from ilic.viz.server import addresses, is_loopback, port_in_use

    port_in_use(0, args.host)  # a host this machine cannot listen on: one line, exit 2
    if not is_loopback(args.host):
        print(
            f"warning: --host {args.host} ({', '.join(addresses(args.host))}) is not a loopback "
            "address: anyone who can reach this machine can open the page and watch",
            file=sys.stderr,
        )


def run(args: argparse.Namespace) -> int:
    """Run ``ilic view`` with parsed arguments."""
    trials = None
    if args.trials is not None and not args.trials.strip():
        raise BadInput("--trials must name trials (e.g. 0,-1), got ''")
    if args.trials:
        try:
            trials = [int(k) for k in args.trials.split(",")]
        except ValueError:
            raise BadInput(
                f"--trials must be comma-separated trial numbers (e.g. 0,5,-1), got {args.trials!r}"
            ) from None
    check_outputs({"HISTORY": args.history, "--robot": robot_input(args.robot)},
                  {"--html": args.html})  # fmt: skip
    if not args.html:
        check_server_options(args)
    import signal
    import time
    import webbrowser

    from ilic import viz

    layout = "side-by-side" if args.side_by_side else "sequence"
    scene = viz.animate(
        args.history,
        trials,
        layout=layout,
        ghost=args.ghost,
        fps=args.fps,
        robot=args.robot,
        contact_frame=args.frame,
    )
    stats = scene.stats
    summary = {"history": args.history, "robot": scene.info["robot"], **stats}
    shown = ", ".join(str(k) for k in stats["trials"])
    what = (
        f"{summary['robot']}, trials {shown} "
        + ("one after another" if layout == "sequence" else "side by side")
        + f", {scene.info['trial_duration']:.2f} s each at {stats['sampling_rate']:g} Hz, shown "
        f"at {stats['display_fps']:.3g} fps ({stats['frames_per_trial']} of "
        f"{stats['samples_per_trial']} samples)"
    )
    if args.html:
        path = scene.save_html(args.html)
        summary.update(html=str(path), bytes=path.stat().st_size)
        if args.json:
            print_json(summary)
        else:
            print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB): {what}; it plays offline")
        if args.open:
            webbrowser.open(path.resolve().as_uri())
        return EXIT_OK
    server = scene.serve(args.port, host=args.host, open_browser=args.open)

    def stop(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    # SIGINT too: a shell's background job starts with SIGINT ignored, and Python then
    # installs no KeyboardInterrupt handler of its own
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        summary.update(url=server.url)
        if args.json:
            print_json(summary)
        else:
            print(f"viewer at {server.url}  ({what}); Ctrl-C stops it", flush=True)
        while server.running:
            time.sleep(0.2)
        raise ViewerError("the viewer's server stopped")
    except KeyboardInterrupt:
        print("viewer stopped", file=sys.stderr)
        return EXIT_OK
    finally:
        server.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)

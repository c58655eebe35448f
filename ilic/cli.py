"""The ``ilic`` command: a thin layer over the API.

Every subcommand is a function taking ``argv``; it prints a readable table by
default and JSON with ``--json``, and exits 0 (holds), 1 (a check fails), or
2 (bad input: one clear line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ilic.errors import IlicError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    """argparse that exits 2 with one line, like every other bad input."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise _BadInput(f"{self.prog}: {message}")


class _BadInput(Exception):
    pass


# -- robot-info ----------------------------------------------------------------
def robot_info(argv: Sequence[str]) -> int:
    """``ilic robot-info NAME|PATH``: joints, frames and masses, with the URDF checks."""
    parser = _Parser(prog="ilic robot-info", description=robot_info.__doc__)
    parser.add_argument("robot", help="tt3000, an example-robot-data name, or a URDF path")
    parser.add_argument("--lock", default="", help="comma-separated joints to lock")
    parser.add_argument("--json", action="store_true", help="print JSON")
    args = parser.parse_args(argv)
    from ilic.robot import load_robot

    locked = [j for j in args.lock.split(",") if j]
    robot = load_robot(args.robot, locked_joints=locked)
    report = robot.report
    model = robot.model
    joints = []
    for index in range(1, model.njoints):
        joint = model.joints[index]
        info = next((j for j in report.joints if j.name == model.names[index]), None)
        joints.append({
            "name": model.names[index],
            "type": info.type if info else joint.shortname(),
            "axis": list(info.axis) if info else None,
            "lower": float(model.lowerPositionLimit[joint.idx_q]),
            "upper": float(model.upperPositionLimit[joint.idx_q]),
            "effort": float(model.effortLimit[joint.idx_v]),
        })  # fmt: skip
    masses = [{"link": link.name, "mass": link.mass} for link in report.links]
    summary = {
        "robot": robot.name,
        "urdf": str(robot.urdf_path),
        "nq": robot.nq,
        "locked_joints": locked,
        "joints": joints,
        "frames": robot.frame_names,
        "masses": masses,
        "total_mass": float(sum(m["mass"] or 0.0 for m in masses)),
        "errors": list(report.errors),
        "warnings": list(report.warnings),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
        return EXIT_OK
    print(f"robot {robot.name}  ({robot.urdf_path})")
    print(f"{robot.nq} movable joints" + (f", locked: {', '.join(locked)}" if locked else ""))
    print(f"\n{'joint':<24}{'type':<12}{'axis':<18}{'lower':>10}{'upper':>10}{'effort':>10}")
    for j in joints:
        axis = " ".join(f"{a:g}" for a in j["axis"]) if j["axis"] else "-"
        print(
            f"{j['name']:<24}{j['type']:<12}{axis:<18}"
            f"{j['lower']:>10.4g}{j['upper']:>10.4g}{j['effort']:>10.4g}"
        )
    print(f"\n{'link':<32}{'mass [kg]':>10}")
    for m in masses:
        print(f"{m['link']:<32}{'-' if m['mass'] is None else format(m['mass'], '.4g'):>10}")
    print(f"{'total':<32}{summary['total_mass']:>10.4g}")
    print(f"\nframes ({len(robot.frame_names)}): {', '.join(robot.frame_names)}")
    for warning in report.warnings:
        print(f"warning: {warning}")
    print("URDF checks: ok" if report.ok else "URDF checks: FAILED")
    return EXIT_OK


# -- reproduce -------------------------------------------------------------------
def reproduce(argv: Sequence[str]) -> int:
    """``ilic reproduce tt3000``: the paper's Section 5 experiment, with figures and summary."""
    parser = _Parser(prog="ilic reproduce", description=reproduce.__doc__)
    parser.add_argument("experiment", choices=["tt3000"])
    parser.add_argument("--trials", type=int, default=25, help="learning trials (default 25)")
    parser.add_argument("--out", default="out/tt3000", help="output directory")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    args = parser.parse_args(argv)
    if args.trials < 1:
        raise _BadInput(f"--trials must be >= 1, got {args.trials}")
    from ilic.experiments import tt3000_paper
    from ilic.experiments.reproduction import run_reproduction

    summary = run_reproduction(
        tt3000_paper(), args.trials, Path(args.out), progress=not args.no_progress
    )
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        _print_reproduction(summary)
    return EXIT_OK


def _print_reproduction(summary: dict[str, Any]) -> None:
    axes = summary["axes"]
    print(summary["notes"])
    print(f"\npaper's gains (eq. 63) on the SI model: {summary['paper_gains']['verdict']}")
    header = "".join(f"{'sup|w| ' + a:>18}" for a in axes)
    header += "".join(f"{'sup|Xe-X| ' + a:>20}" for a in axes)
    print(f"\n{'trial':>5}{header}{'peak F [N]':>12}")
    for row in summary["trials"]:
        cells = "".join(f"{v:>18.4g}" for v in row["sup_w"])
        cells += "".join(f"{v:>20.4g}" for v in row["sup_ideal_error"])
        print(f"{row['trial']:>5}{cells}{row['peak_force']:>12.4g}")
    print(
        "\nreduction of sup|w| from trial 0 to the last: "
        + ", ".join(f"{a} {r:.3g}x" for a, r in zip(axes, summary["w_reduction"], strict=True))
    )
    print(f"ideal peak force F_e = {summary['ideal_peak_force']:.4g} N")
    print(f"\nwrote {summary['history']}, figures and summary.json in {summary['out']}")


COMMANDS: dict[str, Callable[[Sequence[str]], int]] = {
    "robot-info": robot_info,
    "reproduce": reproduce,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ilic`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: ilic {" + ",".join(COMMANDS) + "} ...\n")
        for name, command in COMMANDS.items():
            print(f"  {name:<14}{(command.__doc__ or '').splitlines()[0]}")
        return EXIT_OK if argv else EXIT_BAD_INPUT
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"ilic: unknown command {name!r}; commands: {', '.join(COMMANDS)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return COMMANDS[name](rest)
    except (_BadInput, IlicError) as e:
        print("error: " + "; ".join(str(e).splitlines()), file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

"""One learning update from a logged trial: the next feedforward m_{k+1}.

Usage: ``ilic learn-step --log TRIAL.csv --state LEARNER.npz --out NEXT.csv``. The log's
format is in ilic.io.logs (time, q_*, F_*, m_* and optionally u_*). The learner estimates
Ẋ, Ẍ off-line, forms ŵ (eq. 13), updates by its law and writes m_{k+1}; a failed step leaves
the state and --out as they were. A learner with limits (learn-init's limit options,
docs/limits.md) predicts trial k + 1 first and prints the verdict; where it would cross a limit
the step exits 1, naming the limit, the joint and the time, and writes nothing, unless
``--override-limits``.

The state holds m_{k+1}, and saving it commits the step: m_{k+1} goes to a temporary file
beside --out first, then the state is replaced, then the temporary is renamed to --out. A
step killed at any point (SIGKILL, power loss) is completed by running it again:

- the log of the state's latest trial again (same content, whatever its name): nothing is
  learned twice; where --out is missing or holds other bytes than that trial's m_{k+1}, it
  is written again from the state (and the step says so), else nothing is written; exit 0;
- a log of an earlier trial is refused: its update was applied, and the state's m_{k+1} is
  not that log's.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ilic.cli.common import EXIT_OK, check_outputs, command_parser, print_json
from ilic.cli.log_source import add_log_options, read_trial_log

NAME = "learn-step"

#: A log whose m differs from the learner's last m_{k+1} by more than this (relative to
#: its largest |m|) is reported: the rig did not run the feedforward the learner proposed.
APPLIED_TOLERANCE = 1e-6


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``ilic learn-step``."""
    parser = command_parser(subparsers, NAME, __doc__)
    parser.add_argument("--log", required=True, help="the logged trial (CSV, or a ROS 2 bag "
                        "folder or .mcap file with --joint-states and --wrench)")  # fmt: skip
    add_log_options(parser)
    parser.add_argument("--state", required=True, help="learner state (.npz), updated in place")
    parser.add_argument("--out", required=True, help="next feedforward m_{k+1} (CSV)")
    parser.add_argument("--resample", action="store_true", help="interpolate onto the grid")
    parser.add_argument("--override-limits", action="store_true",
                        help="write m_{k+1} even where its predicted trial crosses a limit")
    parser.add_argument("--json", action="store_true", help="print JSON")
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``ilic learn-step`` with parsed arguments.

    The step holds the state's lock (``STATE.lock``), so two steps on one state cannot both
    read it and one update be lost. The new m_{k+1} is staged beside --out, the state saved,
    then --out committed; where committing fails the state is put back as it was: either
    both change or neither (a kill between the two: module docstring).
    """
    from dataclasses import replace

    import numpy as np

    from ilic.errors import HistoryError
    from ilic.io.files import (
        check_regular_file,
        exclusive_lock,
        read_regular_file,
        staged_write,
        write_atomically,
    )
    from ilic.io.logs import feedforward_csv
    from ilic.learner import LearnerState

    check_outputs({"--log": args.log, "--state": args.state}, {"--out": args.out})
    out, log_path, state_path = Path(args.out), Path(args.log), Path(args.state)
    check_regular_file(state_path, "learner state", HistoryError, factor=1)
    with exclusive_lock(state_path, "learner state"):
        before = read_regular_file(state_path, "learner state", HistoryError, factor=1)
        state = LearnerState.load(state_path)
        if state.robot.urdf_path is not None:
            check_outputs({"the state's robot": state.robot.urdf_path}, {"--out": args.out})
        log = read_trial_log(args, state)
        if state.trials and state.learned_from(log) == state.trials - 1:
            return write_again(state, args.out, args.json)
        if args.override_limits:
            state.learner = replace(state.learner, override_limits=True)
        previous = state.feedforward.copy()
        step = state.step(log, resample=args.resample, source=log_path.name)
        data = feedforward_csv(out, state.time, state.rig_feedforward(step.feedforward),
                               state.robot.joint_names)  # fmt: skip
        with staged_write(out, data) as commit:
            try:
                state.save(state_path)
                commit()
            except BaseException:
                write_atomically(state_path, lambda stream: stream.write(before))
                raise
    applied = state.norms["applied_feedforward_error"][-1]
    scale = max(float(np.abs(previous).max()), 1.0)
    report = trial_report(state, args.out) | {"already_learned": False, "written": True}
    if args.json:
        print_json(report, indent=None)
        return EXIT_OK
    axes = state.task.axis_names
    cells = ", ".join(f"{a} {v:.4g}" for a, v in zip(axes, report["rms_w"], strict=True))
    print(f"trial {report['trial']}: RMS ŵ {cells}; peak |F| {report['peak_force']:.4g}; "
          f"{report['contact_samples']} samples in contact; wrote {args.out}")  # fmt: skip
    if step.measured.surface is not None:
        print(f"surface: {step.measured.surface.summary()}")
    action = report["safeguard"]
    if action is not None:
        print(f"safeguard: learning grew ({action['reason']}): {action['action']}")
    if report["limits"] is not None:
        print(limits_verdict(report["limits"], state.trials, state.robot.joint_names))
    if state.trials > 1 and applied > APPLIED_TOLERANCE * scale:
        print(f"note: the log's m differs from the last feedforward written by up to "
              f"{applied:.4g}; the update adds to the m the log says was applied")  # fmt: skip
    return EXIT_OK


def trial_report(state: Any, out: str) -> dict[str, Any]:
    """The state's latest trial as ``--json`` reports it: its norms, review and log."""
    norms = state.norms
    keys = ("sup_w", "rms_w", "peak_force", "contact_samples", "surface", "rate", "safeguard",
            "limits", "applied_feedforward_error")  # fmt: skip
    return {"trial": state.trials - 1, **{key: norms[key][-1] for key in keys},
            "log_sha256": state.logs[-1]["sha256"], "feedforward": out}  # fmt: skip


def write_again(state: Any, out: str, as_json: bool) -> int:
    """The state's latest trial learned from the log again: write its m_{k+1} to ``out``
    where ``out`` is missing or holds other bytes (a step killed before it wrote ``out``),
    else nothing; say which."""
    from ilic.io.files import write_atomically
    from ilic.io.logs import feedforward_csv

    trial, path = state.trials - 1, Path(out)
    data = feedforward_csv(path, state.time, state.rig_feedforward(state.feedforward),
                           state.robot.joint_names)  # fmt: skip
    try:  # a regular file of another size differs unread; a FIFO or a device is never read
        same = path.is_file() and path.stat().st_size == len(data) and path.read_bytes() == data
    except OSError:
        same = False
    if not same:
        write_atomically(path, lambda stream: stream.write(data))
    if as_json:
        print_json(trial_report(state, out) | {"already_learned": True, "written": not same},
                   indent=None)  # fmt: skip
    elif same:
        print(f"trial {trial} was already learned from this log; {out} holds its m_{{k+1}}: "
              "nothing to do")  # fmt: skip
    else:
        print(f"trial {trial} was already learned from this log; wrote its m_{{k+1}} again "
              f"to {out}")  # fmt: skip
    return EXIT_OK


def limits_verdict(limits: dict[str, Any], trial: int, joints: list[str]) -> str:
    """The predicted trial's one-line verdict (docs/limits.md)."""
    if "stopped" in limits:
        return f"limits: OVERRIDDEN: {limits['stopped']}"
    peaks = limits["predicted"]
    rate = max(zip(peaks["rate"], joints, strict=True))
    effort = max(zip(peaks["u"], joints, strict=True))
    active = [a for a in limits["active"] if a != "planned"]
    how = "kept by the plan (" + ", ".join(active) + " active)" if active else "kept"
    if limits["crossings"]:
        how = "crossed, overridden: " + limits["crossings"][0]["limit"]
    return (f"limits: predicted trial {trial}: peak |u| {effort[0]:.4g} ({effort[1]}), "
            f"|du/dt| {rate[0]:.4g} ({rate[1]}), |F| {peaks['force']:.4g} N: {how}")

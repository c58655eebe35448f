"""Export a trial's feedforward m_k and the joint reference q_d for the rig (CSV and npz).

Usage: ``ilic export HISTORY --trial -1 [--next] [--rate HZ] [--out STEM]``: m_k of trial k
(``--next``: m_{k+1}, the learner's update from trial k, what the rig runs next: the history's
trials replayed through the experiment's learner, its limits checked on the predicted trial)
and q_d, q̇_d on the controller's grid, or resampled to ``--rate`` (m interpolated between the
samples' midpoints, no steps; q_d by cubic spline; ilic.io.export). Rig conventions
(docs/rigs.md): ``--torque-rate`` checks the exported m's rate at ``--rate`` (exit 1 where it
is exceeded, unless ``--override-limits``), ``--ramp-in`` ramps m in from zero before the
trial within it, ``--gravity-compensated`` exports m − g(q_d) for a controller that adds g(q).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from ilic.cli.common import EXIT_OK, BadInput, check_outputs, command_parser, print_json

NAME = "export"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``ilic export``."""
    parser = command_parser(subparsers, NAME, __doc__)
    parser.add_argument("history", help="a history, e.g. out/panda_table/history")
    parser.add_argument("--trial", type=int, default=-1, help="trial k (negative: from the end)")
    parser.add_argument("--next", action="store_true",
                        help="export m_{k+1}, the learner's update from trial k")
    parser.add_argument("--rate", type=float, default=None,
                        help="resample to this rate [Hz] (default: the history's f_s)")  # fmt: skip
    parser.add_argument("--torque-rate", default=None, metavar="R|R1,R2,...",
                        help="the rig's limit on |dm/dt| per joint [N m/s or N/s], checked at "
                        "--rate (default: the experiment's limits, if any)")  # fmt: skip
    parser.add_argument("--ramp-in", action="store_true",
                        help="ramp m in from zero before the trial, within half the rate limit")
    parser.add_argument("--gravity-compensated", action="store_true",
                        help="export m - g(q_d): the rig's controller adds g(q) itself")
    parser.add_argument("--override-limits", action="store_true",
                        help="write even where a limit is crossed")
    parser.add_argument("--out", default=None,
                        help="output stem: writes STEM.csv and STEM.npz (default: "
                        "HISTORY's folder/feedforward_trialK)")  # fmt: skip
    parser.add_argument("--json", action="store_true", help="print JSON")
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``ilic export`` with parsed arguments."""
    from ilic.errors import LimitError
    from ilic.io.export import ExportedFeedforward, export_files
    from ilic.io.history import History

    if args.torque_rate is not None and args.rate is None:
        raise BadInput("--torque-rate needs --rate: the rig's rate the limit holds at")
    source = Path(args.history)
    history = History.load(source)
    record = history[args.trial]
    k = args.trial % len(history)
    which = f"trial{k + 1}_next" if args.next else f"trial{k}"
    stem = Path(args.out) if args.out else source.parent / f"feedforward_{which}"
    check_outputs(
        {"HISTORY": source},
        dict(zip(("--out's .csv", "--out's .npz"), export_files(stem), strict=True)),
    )
    experiment = None
    if args.next or args.gravity_compensated or (args.ramp_in and args.torque_rate is None):
        from ilic.experiments.source import experiment_from_history

        experiment = experiment_from_history(history, str(source))
    m = record.m
    if args.next:
        from ilic.learning import next_feedforward

        m = next_feedforward(history, experiment, k, args.override_limits).feedforward
    joints = tuple(history.metadata["joint_names"])
    rate_limit = torque_rate(args, experiment, len(joints))
    if args.ramp_in and rate_limit is None:
        raise BadInput("--ramp-in needs a rate limit: --torque-rate, or the experiment's "
                       "[limits] torque_rate")  # fmt: skip
    exported = ExportedFeedforward(
        history.time, m, history.reference["q_ref"], history.reference["v_ref"], joints
    )
    if args.rate is not None:
        exported = exported.resampled(args.rate)
    if args.gravity_compensated:
        exported = exported.without_gravity(experiment.setup.robot)
    if args.ramp_in:
        exported = exported.ramped_in(rate_limit)
    crossing = None if rate_limit is None else exported.rate_crossing(rate_limit)
    if crossing is not None and not args.override_limits:
        joint, time, value, bound = crossing
        raise LimitError(f"the exported m changes at {value:.4g} N m/s on {joint} at t = "
                         f"{time:.4f} s, above the rate limit {bound:.4g} N m/s; nothing "
                         "written (override: --override-limits)")  # fmt: skip
    csv_path, npz_path = exported.write(stem)
    rate = args.rate or history.metadata["sampling_rate"]
    steps = np.abs(np.diff(exported.m, axis=0)).max(axis=0)
    report = {"history": str(source), "trial": k, "next": args.next, "rate": rate,
              "samples": int(len(exported.time)), "csv": str(csv_path), "npz": str(npz_path),
              "columns": exported.columns(), "start_time": float(exported.time[0]),
              "max_step": steps.tolist(), "gravity_compensated": args.gravity_compensated,
              "torque_rate": None if rate_limit is None else rate_limit.tolist()}  # fmt: skip
    if args.json:
        print_json(report, indent=None)
    else:
        what = f"m_{k + 1} (the update from trial {k})" if args.next else f"m_{k} of trial {k}"
        if args.gravity_compensated:
            what += " − g(q_d)"
        print(f"wrote {csv_path} and {npz_path}: {what} and q_d, q̇_d, {report['samples']} "
              f"samples at {rate:g} Hz")  # fmt: skip
        j = int(np.argmax(steps * rate))
        line = f"largest change of m per sample: {steps[j]:.4g} on {joints[j]} "
        line += f"({steps[j] * rate:.4g} N m/s)"
        if rate_limit is not None:
            line += "; rate limit crossed (overridden)" if crossing else (
                f"; rate limit {rate_limit[j]:.4g} N m/s kept")  # fmt: skip
        if args.ramp_in:
            line += f"; ramp-in from t = {exported.time[0]:.3f} s"
        print(line)
    return EXIT_OK


def torque_rate(args: argparse.Namespace, experiment: Any, n: int) -> np.ndarray | None:
    """The rate limit per joint: --torque-rate, else the experiment's [limits], else None."""
    if args.torque_rate is not None:
        try:
            values = np.array([float(v) for v in args.torque_rate.split(",")])
        except ValueError:
            raise BadInput(f"--torque-rate: cannot read {args.torque_rate!r}") from None
        if values.size not in (1, n) or not np.all(values > 0):
            raise BadInput(f"--torque-rate must be one positive value or one per joint ({n}), "
                           f"got {args.torque_rate}")  # fmt: skip
        return np.broadcast_to(values, (n,)).astype(float)
    limits = None if experiment is None else experiment.limits
    if limits is None or limits.torque_rate is None:
        return None
    return limits.resolve(experiment.setup.robot).torque_rate

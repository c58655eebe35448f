"""Simulate one trial of an experiment and write its log, as the rig would log it.

Usage: ``ilic simulate EXPERIMENT --feedforward ff.csv --log-out trial.csv``: the trial runs
the experiment's PD loop (eq. 7) with the feedforward m_k of ``ff.csv`` (what ``learn-step``
writes; default m = 0, trial 0) and writes ``time,q_<joint>...,F_<axis>...`` as measured —
through the experiment's sensing (quantised encoders, force-sensor noise) when it has one.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from ilic.cli.common import (
    EXIT_OK,
    BadInput,
    add_engine_option,
    check_outputs,
    command_parser,
    print_json,
    with_engine_option,
)

NAME = "simulate"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``ilic simulate``."""
    parser = command_parser(subparsers, NAME, __doc__)
    parser.add_argument("experiment", help="an experiment file (.toml) or a bundled name")
    parser.add_argument("--feedforward", default=None,
                        help="feedforward m_k (CSV time,m_<joint>...; default: m = 0)")  # fmt: skip
    parser.add_argument("--log-out", required=True, help="the trial's log (CSV) to write")
    parser.add_argument("--trial", type=int, default=0,
                        help="trial number k (its draw of sensor noise)")  # fmt: skip
    add_engine_option(parser)
    parser.add_argument("--json", action="store_true", help="print JSON")
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``ilic simulate`` with parsed arguments."""
    if args.trial < 0:
        raise BadInput(f"--trial must be >= 0, got {args.trial}")
    out = Path(args.log_out)
    from ilic.experiments.simulation import simulate_log
    from ilic.experiments.source import experiment_path, load_source
    from ilic.io.logs import read_feedforward, write_log

    check_outputs({"EXPERIMENT": experiment_path(args.experiment),
                   "--feedforward": args.feedforward}, {"--log-out": out})  # fmt: skip
    experiment = with_engine_option(load_source(args.experiment), args.engine)
    if experiment.setup.robot.urdf_path is not None:
        check_outputs({"the experiment's robot": experiment.setup.robot.urdf_path},
                      {"--log-out": out})  # fmt: skip
    setup = experiment.setup
    joints = setup.robot.joint_names
    feedforward = None
    if args.feedforward:
        time, feedforward = read_feedforward(args.feedforward, joints)
        grid = setup.settings.time
        if len(time) != len(grid) or not np.allclose(time, grid, atol=1e-9, rtol=0):
            raise BadInput(
                f"{args.feedforward}: {len(time)} samples from t = {time[0]:g} s, the "
                f"experiment's grid is {len(grid)} samples at {setup.settings.sampling_rate:g} Hz"
                " from 0 s (ilic export --rate resamples)"
            )
    record, log = simulate_log(setup, feedforward, args.trial)
    write_log(out, log, joints, setup.task.axis_names)
    report = {
        "experiment": experiment.name, "trial": args.trial, "log": str(out),
        "samples": int(len(log.time)), "sup_w": np.abs(record.w).max(axis=0).tolist(),
        "peak_force": float(np.abs(record.force).max()),
        "contact_samples": int(record.contact.sum()),
    }  # fmt: skip
    if args.json:
        print_json(report, indent=None)
    else:
        cells = ", ".join(f"{a} {v:.4g}" for a, v in zip(setup.task.axis_names, report["sup_w"],
                                                         strict=True))  # fmt: skip
        print(f"trial {args.trial} of {experiment.name}: sup|w| {cells}; peak |F| "
              f"{report['peak_force']:.4g}; wrote {out}")  # fmt: skip
    return EXIT_OK

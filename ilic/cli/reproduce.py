"""The paper's Section 5 experiment on the TT3000 model, with figures and summary.

Usage: ``ilic reproduce tt3000``: ``ilic run`` on the bundled experiment file
``ilic/experiments/files/tt3000.toml`` (``tt3000_eq16.toml`` with ``--law eq16``), with the
paper's own gains of eq. 63 checked beside the designed ones.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ilic.cli.common import (
    EXIT_OK,
    BadInput,
    add_engine_option,
    add_precision_option,
    check_outputs,
    command_parser,
    print_json,
    print_learning_summary,
    with_engine_option,
)
from ilic.cli.live_view import add_view_options, finish, live_view, on_trial

NAME = "reproduce"

#: The choices of ``--law``: ``ilic.experiments.tt3000.LAWS``, written out so that building
#: the parser imports no experiment (tests/test_cli.py checks they agree).
LAWS = ("plant_inversion", "eq16")
#: ``ilic.experiments.scenarios.SCENARIOS``, written out for the same reason.
SCENARIOS = ("realistic", "ideal")
DEFAULT_SCENARIO = "realistic"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``ilic reproduce``."""
    parser = command_parser(subparsers, NAME, __doc__)
    parser.add_argument("experiment", choices=["tt3000"])
    parser.add_argument("--trials", type=int, default=25, help="learning trials (default 25)")
    parser.add_argument("--out", default="out/tt3000", help="output directory")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument(
        "--scenario",
        choices=SCENARIOS,
        default=DEFAULT_SCENARIO,
        help="the plant the trials run on (docs/plant.md): 'realistic' (an arm that is not its "
        "model, sensed like a real one) or 'ideal' (the model itself, exact sensing: the "
        "noise-free limit)",
    )
    add_engine_option(parser)
    add_view_options(parser)
    add_precision_option(parser)
    parser.add_argument(
        "--law",
        choices=LAWS,
        default=LAWS[0],
        help="learning law: L inverting the nominal loop (default) or a constant, "
        "Q-filtered L (ilic.experiments.tt3000)",
    )
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``ilic reproduce`` with parsed arguments."""

    if args.trials < 1:
        raise BadInput(f"--trials must be >= 1, got {args.trials}")
    from ilic.experiments.experiment_file import bundled_experiment, load_experiment
    from ilic.experiments.reproduction import experiment_outputs, run_reproduction
    from ilic.experiments.scenarios import with_scenario

    name = "tt3000" if args.law == "plant_inversion" else "tt3000_eq16"
    experiment = with_scenario(load_experiment(bundled_experiment(name)), args.scenario)
    experiment = with_engine_option(experiment, args.engine)
    check_outputs({}, *experiment_outputs(experiment, args.out))
    precision = "single" if args.single_precision else "double"
    with live_view(args) as view:  # a taken port fails here, before learning
        summary = run_reproduction(
            experiment, args.trials, Path(args.out), progress=not args.no_progress,
            on_trial=on_trial(view), precision=precision,
        )  # fmt: skip
        if args.json:
            print_json(summary)
        else:
            print(summary["notes"])
            print(f"\npaper's gains (eq. 63) on the SI model: {summary['paper_gains']['verdict']}")
            print_learning_summary(summary)
        finish(view, summary)
    return EXIT_OK

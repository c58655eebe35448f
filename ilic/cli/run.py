"""Run an experiment file: learn, then write the history, figures, trials.html, summary.json.

Usage: ``ilic run EXPERIMENT.toml [--out DIR]`` (docs/experiment_files.md); EXPERIMENT may
also name a bundled file: tt3000, tt3000_eq16, panda_table, ur5_table.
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

NAME = "run"

#: ``ilic.experiments.scenarios.SCENARIOS``, written out so that building the parser imports
#: no experiment (tests/test_cli.py checks they agree); None keeps the file's own plant.
SCENARIOS = ("realistic", "ideal")
DEFAULT_SCENARIO = None


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``ilic run``."""
    parser = command_parser(subparsers, NAME, __doc__)
    parser.add_argument("experiment", help="an experiment file (.toml) or a bundled name")
    parser.add_argument("--out", default=None, help="output directory (default: out/NAME)")
    parser.add_argument("--trials", type=int, default=None,
                        help="learning trials (default: the file's trials, else 25)")  # fmt: skip
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--no-viewer", action="store_true", help="skip trials.html")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument(
        "--scenario",
        choices=SCENARIOS,
        default=DEFAULT_SCENARIO,
        help="the plant the trials run on (docs/plant.md): 'realistic' (an arm that is not its "
        "model, sensed like a real one) or 'ideal' (the model itself, exact sensing: the "
        "noise-free limit); default: the file's own plant",
    )
    add_engine_option(parser)
    add_view_options(parser)
    add_precision_option(parser)
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``ilic run`` with parsed arguments."""
    if args.trials is not None and args.trials < 1:
        raise BadInput(f"--trials must be >= 1, got {args.trials}")
    from ilic.experiments.experiment_file import load_experiment
    from ilic.experiments.reproduction import experiment_outputs, run_experiment
    from ilic.experiments.source import experiment_path

    path = experiment_path(args.experiment)
    experiment = load_experiment(path)
    if args.scenario is not None:
        from ilic.experiments.scenarios import with_scenario

        experiment = with_scenario(experiment, args.scenario)
    experiment = with_engine_option(experiment, args.engine)
    out = Path(args.out) if args.out else Path("out") / experiment.name
    check_outputs({"EXPERIMENT": path}, *experiment_outputs(experiment, out))
    with live_view(args) as view:  # a taken port fails here, before learning
        summary = run_experiment(
            experiment, out, trials=args.trials, progress=not args.no_progress,
            figures=not args.no_figures, viewer=not args.no_viewer, on_trial=on_trial(view),
            precision="single" if args.single_precision else "double",
        )  # fmt: skip
        if args.json:
            print_json(summary)
        else:
            print(summary["notes"])
            print_learning_summary(summary)
        finish(view, summary)
    return EXIT_OK

"""Run a sweep file: every point a learning run, on a local Dask cluster or a scheduler.

Usage: ``ilic sweep SWEEP.toml [--results FILE] [--workers N | --scheduler ADDRESS]``
(docs/sweeps.md); SWEEP may also name a bundled sweep: tt3000_map. Points already in the
results file are skipped, so an interrupted sweep resumes where it stopped. Exit 0 when
every point ran (diverging is a result), 1 when some point could not be computed.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ilic.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    BadInput,
    check_outputs,
    command_parser,
    print_json,
)

NAME = "sweep"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``ilic sweep``."""
    parser = command_parser(subparsers, NAME, __doc__)
    parser.add_argument("sweep", help="a sweep file (.toml) or a bundled sweep's name")
    parser.add_argument("--results", default=None,
                        help="the results file (.parquet or .csv; default: the sweep file's "
                             "results, else out/NAME.parquet)")  # fmt: skip
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="worker processes of the local cluster (default: this machine's "
                            "cores)")  # fmt: skip
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on the Dask scheduler at ADDRESS (tcp://HOST:8786) instead of "
                            "a local cluster")  # fmt: skip
    parser.add_argument("--histories", default=None, metavar="DIR",
                        help="keep each point's learning history in DIR (a folder the "
                             "workers can write; default: the sweep file's histories, else "
                             "none)")  # fmt: skip
    parser.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE",
                        help="change a field of the base experiment after the file's [set] "
                             "(VALUE in TOML: 0.5, \"ideal\" or ideal, [1, 2]); repeatable; "
                             "the results then belong to another sweep")  # fmt: skip
    parser.add_argument("--dry-run", action="store_true",
                        help="check the sweep and say what would run, run nothing")  # fmt: skip
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``ilic sweep`` with parsed arguments."""
    if args.workers is not None and args.workers < 1:
        raise BadInput(f"--workers must be >= 1, got {args.workers}")
    from ilic.sweep import design, read_sweep_file, run_sweep
    from ilic.sweep.maps import LABELS
    from ilic.sweep.runner import (
        check_outputs_places,
        check_scheduler_address,
        default_results,
        results_metadata,
    )
    from ilic.sweep.spec import BUNDLED_SWEEPS, bundled_sweep
    from ilic.sweep.store import ResultsStore, check_format

    sweep = read_sweep_file(args.sweep, fixed=parse_settings(args.set))
    results = check_format(args.results) if args.results else default_results(sweep)
    source = bundled_sweep(args.sweep) if args.sweep in BUNDLED_SWEEPS else args.sweep
    check_outputs({"SWEEP": source}, {"--results": results},
                  {"--histories": args.histories})  # fmt: skip
    if args.dry_run:  # what the run checks before any point runs, without writing
        if args.scheduler is not None:
            check_scheduler_address(args.scheduler)
        histories = args.histories if args.histories is not None else sweep.histories
        check_outputs_places(Path(results), None if histories is None else Path(histories))
        sweep.check_budget()
        sweep.check_values_build()
        store = ResultsStore.open(results, results_metadata(sweep))
        points = design(sweep)
        todo = [p for p in points if p.key not in store.keys]
        plan = {"name": sweep.name, "results": str(results), "points": len(points),
                "skipped": len(points) - len(todo), "to_run": len(todo),
                "axes": [axis.describe() for axis in sweep.axes],
                "first": [p.values for p in todo[:5]]}  # fmt: skip
        if args.json:
            print_json(plan)
        else:
            _print_header(sweep, len(points))
            print(f"{len(todo)} points to run, {plan['skipped']} already in {results}")
            for p in todo[:5]:
                print("  " + ", ".join(f"{k} = {_shown(v)}" for k, v in p.values.items()))
        return EXIT_OK
    report = run_sweep(sweep, results=results, histories=args.histories,
                       scheduler=args.scheduler, workers=args.workers,
                       progress=not args.no_progress)  # fmt: skip
    if args.json:
        print_json(report.to_dict())
    else:
        _print_header(sweep, report.points)
        plural = "" if report.workers == 1 else "s"
        where = f" on {report.workers} worker{plural}" if report.ran else ""
        print(f"ran {report.ran} points (skipped {report.skipped} already in {report.results})"
              f"{where} in {report.seconds:.1f} s")  # fmt: skip
        print(f"\n{'outcome':<28}{'now':>6}{'in the file':>13}")
        for outcome, words in LABELS.items():
            print(f"{words:<28}{report.outcomes.get(outcome, 0):>6}"
                  f"{report.totals.get(outcome, 0):>13}")  # fmt: skip
        for error in report.errors:
            print(f"error at {error}")
        print(f"\nwrote {report.results}")
    return EXIT_FAILED if report.failed else EXIT_OK


def parse_settings(items: list[str]) -> dict[str, Any]:
    """``--set FIELD=VALUE`` options as ``{field: value}``, VALUE read as a TOML value (a
    bare word that is not one is a string)."""
    import tomllib

    from ilic.io.strict_json import toml_loads

    settings = {}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            raise BadInput(f"--set must be FIELD=VALUE, got {item!r}")
        try:
            value = toml_loads(f"value = {text.strip()}")["value"]
        except tomllib.TOMLDecodeError:
            value = text.strip()
        settings[name.strip()] = value
    return settings


def _print_header(sweep, points: int) -> None:
    base = sweep.describe()["base"]
    axes = ", ".join(axis.name for axis in sweep.axes)
    print(f"sweep {sweep.name}: {sweep.experiment} ({base['law']} law, "
          f"{base['scenario'] or 'model'} plant), K = {sweep.trials} trials, {points} points "
          f"over {axes} ({sweep.sampling})")  # fmt: skip


def _shown(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)

"""Compare learning laws on one experiment and plant: one table, one figure.

Usage: ``ilic compare EXPERIMENT [--laws pd,tracking,...] [--trials K] [--scenario S]
[--q-cutoff HZ]``
(:func:`ilic.experiments.compare.compare`). EXPERIMENT is an experiment file (.toml), a
bundled name (tt3000, tt3000_eq16, panda_table, ur5_table) or a history (.npz). Per law:
trials to a 10x and a 100x RMS reduction of the learner's impedance error, the final RMS,
sup|X_e - X_k|, sup|X_d - X_k|, sup|F_e - F_k| and peak force, the largest trial-to-trial
growth and the time of one update. Writes compare.md (the table) and compare.png (RMS per
trial for every law, the last trial's contact force against F_e) in --out.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ilic.cli.common import (
    EXIT_OK,
    BadInput,
    add_engine_option,
    check_outputs,
    command_parser,
    print_json,
)

NAME = "compare"

#: ``ilic.experiments.compare.LAWS`` and ``TT3000_LAWS``, written out so that building the
#: parser imports no experiment (tests/test_compare.py checks they agree).
LAWS = ("pd", "tracking", "eq16", "eq16_constant", "plant_inversion", "norm_optimal")
DEFAULT_LAWS = "pd,tracking,eq16,plant_inversion,norm_optimal"
#: ``ilic.experiments.scenarios.SCENARIOS``; None keeps the experiment's own plant.
SCENARIOS = ("realistic", "ideal")


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``ilic compare``."""
    parser = command_parser(subparsers, NAME, __doc__)
    parser.add_argument("experiment", help="an experiment file (.toml), a bundled name or a .npz")
    parser.add_argument(
        "--laws",
        default=DEFAULT_LAWS,
        help=f"comma-separated laws, each once, from: {', '.join(LAWS)}",
    )
    parser.add_argument("--trials", type=int, default=25, help="trials per law")
    parser.add_argument(
        "--scenario",
        choices=SCENARIOS,
        default=None,
        help="the plant every law runs on (docs/plant.md): 'realistic' or 'ideal'; default: the "
        "experiment's own plant",
    )
    add_engine_option(parser)
    parser.add_argument(
        "--q-cutoff",
        type=float,
        default=None,
        help="one zero-phase Q-filter cutoff [Hz] on every law's update (order 4); default none",
    )
    parser.add_argument(
        "--out",
        default=None,
        help="folder for compare.md and compare.png (default out/compare_NAME)",
    )
    parser.add_argument("--json", action="store_true", help="print the table as JSON")
    return parser


def parse_laws(text: str) -> list[str]:
    """``--laws`` text: known names, each once."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise BadInput(f"--laws: give at least one law; laws: {', '.join(LAWS)}")
    unknown = [name for name in names if name not in LAWS]
    if unknown:
        raise BadInput(f"--laws: unknown law {unknown[0]!r}; laws: {', '.join(LAWS)}")
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise BadInput(f"--laws: each law once, got {', '.join(repeated)} more than once")
    return names


def outputs(out: Path) -> dict[str, Path]:
    """The files this command writes in ``out``."""
    return {"table": out / "compare.md", "figure": out / "compare.png"}


def write_outputs(comparison: Any, out: Path) -> dict[str, str]:
    """Write the table (compare.md) and the figure (compare.png) in ``out``, atomically;
    returns their paths. The one place this command writes files."""
    from ilic.io.files import write_text_atomically

    paths = outputs(out)
    write_text_atomically(paths["table"], comparison.markdown() + "\n")
    figure = comparison.plot(paths["figure"])
    return {"table": str(paths["table"]), "figure": str(figure)}


def print_result(comparison: Any, written: dict[str, str], as_json: bool) -> None:
    """The table on stdout: readable, or strict JSON with ``--json``."""
    if as_json:
        print_json({**comparison.to_dict(), "written": written})
        return
    print(comparison.text())
    print(f"\nF_e peak {comparison.ideal_peak_force:.4g} N; wrote {written['table']} and "
          f"{written['figure']}")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    """Run ``ilic compare`` with parsed arguments."""
    laws = parse_laws(args.laws)
    if args.trials < 1:
        raise BadInput(f"--trials must be >= 1, got {args.trials}")
    if args.q_cutoff is not None and not args.q_cutoff > 0:
        raise BadInput(f"--q-cutoff must be > 0 Hz, got {args.q_cutoff}")
    from ilic.experiments.compare import compare
    from ilic.experiments.source import experiment_path, load_source

    experiment = load_source(args.experiment)
    out = Path(args.out) if args.out else Path("out") / f"compare_{experiment.name}"
    files = {f"--out's {name}": path for name, path in outputs(out).items()}
    check_outputs({"EXPERIMENT": experiment_path(args.experiment)}, files)
    comparison = compare(
        experiment, laws, args.trials, scenario=args.scenario, engine=args.engine,
        q_cutoff_hz=args.q_cutoff,
    )  # fmt: skip
    written = write_outputs(comparison, out)
    print_result(comparison, written, args.json)
    return EXIT_OK

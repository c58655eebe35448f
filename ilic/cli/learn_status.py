"""Every logged trial's error norms, from a learner state.

Usage: ``ilic learn-status LEARNER.npz``.
"""

from __future__ import annotations

import argparse
from typing import Any

from ilic.cli.common import EXIT_OK, check_outputs, command_parser, print_json

NAME = "learn-status"


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``ilic learn-status``."""
    parser = command_parser(subparsers, NAME, __doc__)
    parser.add_argument("state")
    parser.add_argument("--json", action="store_true", help="print JSON")
    return parser


def run(args: argparse.Namespace) -> int:
    """Run ``ilic learn-status`` with parsed arguments."""
    from ilic.learner import LearnerState

    check_outputs({"state": args.state}, {})
    state = LearnerState.load(args.state)
    learner = state.learner
    if args.json:
        print_json({"robot": state.robot.name, "task": state.task.label,
                    "axes": list(state.task.axis_names),
                    "measurement": learner.measurement.describe(), "law": state.law_spec,
                    "identification": learner.identification.describe(),
                    "safeguard": learner.safeguard.describe(),
                    **state.norms, "logs": state.logs}, indent=None)  # fmt: skip
        return EXIT_OK
    axes = state.task.axis_names
    measurement = learner.measurement.describe()
    guard = learner.safeguard
    print(f"robot {state.robot.name}, task {state.task.label}, {state.trials} trials; "
          f"law {state.law_spec['kind']} (delay {state.law_spec.get('delay_samples', 0)} "
          f"samples); derivatives {measurement['differentiation']}"
          + (f" at {measurement['cutoff_hz']} Hz" if measurement["cutoff_hz"] else "")
          + f"; contact |F| > {measurement['contact_threshold']:g}; surface "
          f"{learner.identification.mode}; safeguard "
          + (f"on (growth {guard.growth:g}x, {guard.patience} trials)" if guard.enabled
             else "off"))  # fmt: skip
    print(f"{'trial':>5}" + "".join(f"{'RMS ŵ ' + a:>14}{'sup ŵ ' + a:>14}" for a in axes)
          + f"{'peak |F|':>10}{'contact':>9}{'k̂ [N/m]':>10}  {'from':<11}{'rate':>6}  "
          "safeguard / log sha256")  # fmt: skip
    norms = state.norms
    for k, row in enumerate(norms["sup_w"]):
        entry = state.logs[k] if k < len(state.logs) else None
        digest = entry["sha256"][:12] if entry else "-"
        count = "-" if norms["contact_samples"][k] is None else str(norms["contact_samples"][k])
        rms = norms["rms_w"][k]
        peak = norms["peak_force"][k]
        surface = norms["surface"][k]
        rate = norms["rate"][k]
        action = norms["safeguard"][k]
        cells = "".join(f"{r:>14.4g}{v:>14.4g}" for r, v in zip(rms, row, strict=True))
        stiffness = "-" if surface is None else f"{surface['stiffness']:.4g}"
        source = "-" if surface is None else surface["source"]
        print(f"{k:>5}{cells}{'-' if peak is None else format(peak, '.4g'):>10}{count:>9}"
              f"{stiffness:>10}  {source:<11}{'-' if rate is None else format(rate, '.3g'):>6}  "
              + (f"{action['action']} ({action['reason']})" if action else digest))  # fmt: skip
    return EXIT_OK

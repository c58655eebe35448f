"""Per-trial time of batched TT3000 trials (a sweep of PD gains) against running them one
by one with ilic.run_trial, measured in the same run. One JSON line per batch size.

    python benchmarks/batch_tt3000.py
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import replace

from ilic.batch import run_trials
from ilic.experiments import tt3000_paper
from ilic.setup import FeedbackGains
from ilic.simulator import run_trial


def main() -> None:
    base = tt3000_paper().setup
    for size in (4, 16, 64, 256):
        setups = [
            replace(
                base, gains=FeedbackGains(base.gains.stiffness * (1 + 0.01 * b), base.gains.damping)
            )  # fmt: skip
            for b in range(size)
        ]
        sample = setups[: min(size, 4)]
        start = time.perf_counter()
        for setup in sample:
            run_trial(setup)
        sequential = (time.perf_counter() - start) / len(sample)
        start = time.perf_counter()
        run_trials(setups)
        batched = (time.perf_counter() - start) / size
        print(json.dumps({
            "case": "tt3000_batch", "batch": size, "threads": os.cpu_count(),
            "sequential_per_trial_s": round(sequential, 4),
            "batched_per_trial_s": round(batched, 4),
            "speedup": round(sequential / batched, 2),
        }))  # fmt: skip


if __name__ == "__main__":
    main()

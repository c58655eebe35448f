"""Learn the paper's TT3000 experiment (Section 5) from Python and print the convergence.

python examples/tt3000_learning.py [trials]
"""

from __future__ import annotations

import sys

import numpy as np

import ilic
from ilic.experiments import tt3000_paper


def main(trials: int = 10) -> None:
    experiment = tt3000_paper()
    ideal = experiment.ideal()  # X_e, F_e of eqs. 21-22
    history = ilic.learn(experiment.setup, experiment.law, trials, path="tt3000_history.npz")
    sup_w = history.error_norms("w", "sup")
    for k, row in enumerate(sup_w):
        force_error = np.abs(history[k].force[:, 0] - ideal.force[:, 0]).max()
        cells = "  ".join(f"{v:10.3g}" for v in row)
        print(f"trial {k:2d}  sup|w| {cells}   sup|F_e - F_k| {force_error:8.3g} N")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10)

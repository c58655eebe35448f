"""
A rig's learning loop, through logs
===================================

What ``ilic learn-init``, ``ilic simulate`` and ``ilic learn-step`` do on a rig: the learner
state holds the nominal robot, task, target, reference and law; each trial is a CSV log of
what a controller records (time, q, the force sensor's F, the feedforward m applied); the
learner reads the log and writes the next feedforward. Here the rig is ilic's simulator of
the Panda table task, so that the learner's figures can be set beside the truth.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from ilic.cli.main import main

folder = Path(tempfile.mkdtemp())
state, feedforward = folder / "learner.npz", None
assert main(["learn-init", "--from", "panda_table", "--out", str(state)]) == 0
for k in range(6):
    log = folder / f"trial{k}.csv"
    command = ["simulate", "panda_table", "--trial", str(k), "--log-out", str(log)]
    assert main(command + (["--feedforward", feedforward] if feedforward else [])) == 0
    feedforward = str(folder / f"m{k + 1}.csv")
    assert main(["learn-step", "--log", str(log), "--state", str(state), "--out",
                 feedforward]) == 0

from ilic.learner import LearnerState  # noqa: E402

learned = LearnerState.load(state)
rms = learned.norms["rms_w"]
figure, axis = plt.subplots(figsize=(7, 4))
for j, name in enumerate(learned.task.axis_names):
    axis.semilogy([row[j] for row in rms], marker="o", label=name)
axis.set(xlabel="trial k", ylabel="RMS ŵ [N]", title="learned from CSV logs only")
axis.legend()
figure.tight_layout()

"""
Your own arm from an experiment file
====================================

An experiment file names the robot (a URDF path or an example-robot-data name), the task
space, the reference, the target impedance (eq. 9), the PD gains, the environment and the
law; ``ilic run FILE`` runs it, and so does ``load_experiment``. Here: a UR5's tool presses
on a compliant table and slides on it (X = the full pose of ``tool0``), written as a file,
learned for ten trials.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt

from ilic.experiments.experiment_file import bundled_experiment, load_experiment

text = Path(bundled_experiment("ur5_table")).read_text()
print(text.split("[target]")[0])  # the robot, the task and the reference, as a user writes them
path = Path(tempfile.mkdtemp()) / "my_ur5.toml"
path.write_text(text)

experiment = load_experiment(path)
history = experiment.learn(10, progress=False)
rms = history.error_norms("w_measured", "rms")

figure, axis = plt.subplots(figsize=(7, 4))
for j, name in enumerate(experiment.setup.task.axis_names):
    axis.semilogy(rms[:, j], marker="o", label=name)
axis.set(xlabel="trial k", ylabel="RMS ŵ [N | N m]", title="UR5, X = pose of tool0")
axis.legend(ncol=2)
figure.tight_layout()

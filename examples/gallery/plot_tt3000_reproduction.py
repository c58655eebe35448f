"""
The TT3000 reproduction (Section 5)
===================================

The paper's experiment on the SEIKO TT3000 SCARA: the tip presses on a surface and moves along
it while a PD loop plus a learned feedforward drives the arm (eqs. 7, 16). The plant is the
``realistic`` one — mass errors, joint friction, saturation, a sample of delay, the rig's
encoders and force sensor — and the learner reads only each trial's log. It plots RMS ŵ per
trial (the measured impedance error of eq. 13 the learner reduces) and the last trial's
contact force against F_e, the force of the ideal response (eqs. 21–22).
"""

import matplotlib.pyplot as plt
import numpy as np

from ilic.experiments import tt3000_paper
from ilic.experiments.scenarios import with_scenario

experiment = with_scenario(tt3000_paper(), "realistic")
history = experiment.learn(25, progress=False)
ideal = experiment.ideal()

rms = history.error_norms("w_measured", "rms")  # (trials, joints): what the learner sees
print("RMS ŵ, trial 0 → 24:", ", ".join(f"{a:.3g} → {b:.3g}" for a, b in zip(rms[0], rms[-1])))
print(f"peak force {np.abs(history[-1].force[:, 0]).max():.2f} N, F_e's "
      f"{np.abs(ideal.force[:, 0]).max():.2f} N")

figure, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
for j, name in enumerate(experiment.setup.task.axis_names):
    left.semilogy(rms[:, j], marker="o", label=name)
left.set(xlabel="trial k", ylabel="RMS ŵ [N m]", title="measured impedance error")
left.legend()
right.plot(history.time, ideal.force[:, 0], "k--", label="F_e (ideal response)")
right.plot(history.time, history[-1].force[:, 0], label="trial 24")
right.set(xlabel="t [s]", ylabel="F [N m]", title="contact force, joint 1")
right.legend()
figure.tight_layout()

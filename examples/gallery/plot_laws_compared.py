"""
Learning laws side by side
==========================

The same task — the TT3000 of Section 5 on the ideal plant, 15 trials — under three laws that
read the same measured trial and write the next feedforward: eq. 16 with the plant-inversion
operator (the bundled default), norm-optimal ILC on the nominal loop linearised along the
trial, and the PD loop alone (no learning: the floor every law starts from). The figure shows
RMS ŵ on joint 1, the contact axis (``ilic compare`` sets every law side by side on any
experiment; docs/compare.md).
"""

import matplotlib.pyplot as plt

import ilic
from ilic.experiments import tt3000_paper
from ilic.laws.norm_optimal import NormOptimalLaw
from ilic.laws.pd_only import PDOnlyLaw
from ilic.laws.safeguard import Safeguard

experiment = tt3000_paper()
setup = experiment.setup
laws = {
    "plant inversion, γ = 0.5": experiment.law,
    "norm-optimal": NormOptimalLaw.for_setup(setup),
    "PD alone": PDOnlyLaw(),
}
figure, axis = plt.subplots(figsize=(7, 4))
for label, law in laws.items():
    history = ilic.learn(setup, law, 15, progress=False, safeguard=Safeguard(enabled=False))
    rms = history.error_norms("w_measured", "rms")[:, 0]
    print(f"{label:26s} RMS ŵ on joint 1: {rms[0]:.3g} → {rms[-1]:.3g} N m")
    axis.semilogy(rms, marker="o", label=label)
axis.set(xlabel="trial k", ylabel="RMS ŵ, joint 1 [N m]", title="TT3000, ideal plant")
axis.legend()
figure.tight_layout()

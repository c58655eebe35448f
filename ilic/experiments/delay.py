"""A control delay of d samples, and the lead of a delay-aware law, on the TT3000.

With a delay the feedforward m_k(t_i) the controller commands acts on the arm at t_{i+d}, so
the impedance error it leaves is w_k(t_{i+d}). A law that updates m_{k+1}(t_i) from
w_k(t_i) then corrects each instant with an error d samples late: per trial and frequency
the linearised error is multiplied by 1 − γ e^{−jωdΔt}, above 1 wherever
cos(ωdΔt) < γ/2 (for γ = ½ and d = 3 at 244 Hz: above 17 Hz), so learning first converges
and then grows at those frequencies. A law told the delay applies its update d samples
earlier (``delay_samples``, :func:`ilic.laws.base.apply_lead`), which removes e^{−jωdΔt}.

Here the delay is simulated on the feedforward path only (:func:`feedforward_delay`: the
plant receives m(t_{i−d}), the PD loop acts undelayed), and the log holds what the
controller commanded, as a rig's would. The learner is told d; it never reads it from the
plant. ``python -m ilic.experiments.delay`` writes docs/delay_lead.md and
docs/figures/delay_lead.png.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ilic.errors import IlicError, InputError
from ilic.experiments.experiment import Experiment
from ilic.laws.plant_inversion import PlantInversionLaw
from ilic.laws.safeguard import Safeguard
from ilic.learning import learn, new_history
from ilic.sim.record import TrialRecord
from ilic.sim.setup import Setup
from ilic.sim.trial import run_trial

DELAY_SAMPLES = 3  # [samples]: 12 ms at 244 Hz
TRIALS = 20


def delayed(m: np.ndarray, delay_samples: int) -> np.ndarray:
    """m(t_{i−d}) at every sample, m(t_0) held over the first d samples."""
    if delay_samples == 0:
        return m
    if not 0 < delay_samples < len(m):
        raise InputError(f"delay_samples must be in 0..{len(m) - 1}, got {delay_samples}")
    out = np.empty_like(m)
    out[delay_samples:] = m[:-delay_samples]
    out[:delay_samples] = m[0]
    return out


def feedforward_delay(delay_samples: int) -> Callable[[Setup, np.ndarray, int], TrialRecord]:
    """A trial runner for :func:`ilic.learn` whose plant receives the feedforward
    ``delay_samples`` late; the record keeps the commanded m and u (what the rig logs)."""

    def runner(setup: Setup, m: np.ndarray, trial: int) -> TrialRecord:
        applied = delayed(m, delay_samples)
        record = run_trial(setup, applied, trial=trial)
        return replace(record, m=m, u=record.u - applied + m)

    return runner


@dataclass(frozen=True)
class DelayCase:
    """One learning run: the delay on the plant, the lead the law was told, RMS and sup of
    ŵ and sup|X_e − X_k| per trial and axis (up to the failure, if the run diverged)."""

    delay_samples: int
    lead_samples: int
    rms_seen: np.ndarray  # (K, m)
    sup_seen: np.ndarray  # (K, m)
    motion: np.ndarray  # (K, m) sup|X_e − X_k|
    failure: str | None

    @property
    def label(self) -> str:
        if self.delay_samples == 0:
            return "no delay"
        lead = "no lead" if self.lead_samples == 0 else f"lead {self.lead_samples}"
        return f"delay {self.delay_samples}, {lead}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "delay_samples": self.delay_samples,
            "lead_samples": self.lead_samples,
            "rms_seen": self.rms_seen.tolist(),
            "sup_seen": self.sup_seen.tolist(),
            "motion": self.motion.tolist(),
            "failure": self.failure,
        }


def learn_with_delay(
    experiment: Experiment, delay_samples: int, lead_samples: int, trials: int
) -> DelayCase:
    """Learn with the experiment's plant-inversion law (γ of its law), told a delay of
    ``lead_samples``, on a plant whose feedforward arrives ``delay_samples`` late."""
    law = experiment.law
    if not isinstance(law, PlantInversionLaw):
        raise InputError(f"the delay study needs a PlantInversionLaw, got {type(law).__name__}")
    led = replace(law, delay_samples=lead_samples)
    setup = experiment.setup
    history = new_history(setup, led)  # keeps the finished trials if a run diverges
    failure = None
    try:
        learn(setup, led, trials, progress=False, history=history,
              trial_runner=feedforward_delay(delay_samples),
              safeguard=Safeguard(enabled=False))  # fmt: skip  # the law's own behaviour
    except IlicError as error:  # a run without the lead may diverge
        failure = str(error)
    ideal = experiment.ideal().position
    motion = np.array([np.abs(ideal - r.x).max(axis=0) for r in history.trials])
    return DelayCase(
        delay_samples, lead_samples, history.error_norms("w_measured", "rms"),
        history.error_norms("w_measured", "sup"), motion, failure,
    )  # fmt: skip


def delay_study(
    experiment: Experiment, delay_samples: int = DELAY_SAMPLES, trials: int = TRIALS
) -> list[DelayCase]:
    """No delay; the delay without the lead; the delay with the lead d."""
    return [
        learn_with_delay(experiment, 0, 0, trials),
        learn_with_delay(experiment, delay_samples, 0, trials),
        learn_with_delay(experiment, delay_samples, delay_samples, trials),
    ]


def markdown(
    cases: list[DelayCase], axes: list[str], units: list[str], sampling_rate: float
) -> str:
    """docs/delay_lead.md: what the study shows, its table and figure; ``units`` are the
    task axes' position units (m or rad)."""
    delay = cases[1].delay_samples
    force_units = ["N" if u == "m" else "N m" for u in units]
    rows = []
    for case in cases:
        k = len(case.rms_seen) - 1
        first, last = case.rms_seen[0], case.rms_seen[-1]
        lowest = case.rms_seen.min(axis=0)
        triples = zip(first, last, lowest, strict=True)
        cells = " | ".join(f"{a:.3g} → {b:.3g} (lowest {c:.3g})" for a, b, c in triples)
        motion = " | ".join(f"{v:.2g}" for v in case.motion[-1])
        end = f"trial {k}" + ("" if case.failure is None else f", then failed: {case.failure}")
        rows.append(f"| {case.label} | {end} | {cells} | {motion} |")
    header = " | ".join(
        f"RMS ŵ {a} [{u}], trial 0 → last" for a, u in zip(axes, force_units, strict=True)
    )
    motion_header = " | ".join(
        f"sup\\|X_e − X_k\\| {a} [{u}], last" for a, u in zip(axes, units, strict=True)
    )
    separator = "|".join(["---"] * (2 + 2 * len(axes)))
    grows_above = np.degrees(np.arccos(0.25)) / 360 * sampling_rate / delay
    return f"""# A control delay and the lead of ILC

Written by `python -m ilic.experiments.delay` (module `ilic/experiments/delay.py`); do not
edit by hand.

On the TT3000 reproduction (noise-free, the plant-inversion law with γ = ½, the learner's
default measurement), the feedforward reaches the arm {delay} samples
({1e3 * delay / sampling_rate:.3g} ms) late. The delay is simulated on the feedforward path
(`feedforward_delay`: the plant receives m(t_(i−{delay})); the PD loop acts undelayed), and the
log holds what the controller commanded. The law is told the delay (`delay_samples`) and
applies its update that many samples earlier: m_(k+1)(t_i) = m_k(t_i) + Δ_k(t_(i+d)).

Without the lead the linearised update multiplies the error by 1 − γ e^(−jωdΔt) per trial,
above 1 wherever cos(ωdΔt) < γ/2, that is above {grows_above:.3g} Hz here: learning first
converges, then the error grows at those frequencies. With the lead it converges as without a
delay on joint 1; on joints 2–3 it levels off where the error left sits in the first samples
of the trial, which the delayed feedforward reaches only with m(t_0) held (what came before
the trial), so no update reaches them.

| run | trials | {header} | {motion_header} |
|{separator}|
{chr(10).join(rows)}

![RMS of ŵ per trial, with and without the lead](figures/delay_lead.png)
"""


def plot(cases: list[DelayCase], axes: list[str], path: Path) -> Path:
    """RMS ŵ per trial and axis, one line per case (log scale)."""
    from ilic.viz.plots import pyplot, save_figure

    figure, panels = pyplot().subplots(1, len(axes), figsize=(4.2 * len(axes), 3.4))
    for j, panel in enumerate(np.atleast_1d(panels)):
        for case in cases:
            panel.semilogy(case.rms_seen[:, j], marker="o", markersize=3, label=case.label)
        panel.set_title(axes[j])
        panel.set_xlabel("trial k")
        panel.set_ylabel("RMS ŵ_k")
        panel.grid(alpha=0.3, which="both")
    np.atleast_1d(panels)[0].legend(fontsize=8)
    return save_figure(figure, path)


def main(argv: list[str] | None = None) -> int:
    """Run the study and write docs/delay_lead.md and docs/figures/delay_lead.png."""
    from ilic.experiments.tt3000 import tt3000_paper

    args = sys.argv[1:] if argv is None else argv
    docs = Path(args[0]) if args else Path("docs")
    experiment = tt3000_paper()
    cases = delay_study(experiment)
    axes = list(experiment.setup.task.axis_names)
    plot(cases, axes, docs / "figures" / "delay_lead.png")
    units = list(experiment.setup.task.units)
    text = markdown(cases, axes, units, experiment.setup.settings.sampling_rate)
    (docs / "delay_lead.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""What the TT3000 reproduction gives when the learner sees only the log.

The learner (:class:`ilic.learner.Learner`) gets, from each trial, the positions, the force
and the feedforward a controller logs, and estimates Ẋ and Ẍ off-line. On the noise-free
plant this study measures, with :func:`ilic.learner.default_measurement` (the FFT filter at
the Nyquist frequency):

- the reproduction's figures after 25 trials, for both laws of :mod:`ilic.experiments.tt3000`;
- where the true w at the samples stops: the record's w uses Ẍ(t_i⁺), the acceleration just
  after the controller's new u_i; under a zero-order hold Ẍ steps at every sample, and sampled
  positions show only the mean of the two sides, so the learner drives to zero the w of that
  mean (:func:`zero_order_hold_split`);
- a long run (100 trials), where the part of m_k above what the measurement resolves grows
  unseen at the start of the trial, and the same run with a Q-filter that keeps the update
  below it;
- the rig's sensors (:mod:`ilic.experiments.robustness`).

``python -m ilic.experiments.learning_from_logs`` writes docs/learning_from_logs.md.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ilic.experiments.experiment import Experiment
from ilic.experiments.robustness import learn_with_sensing, rig_measurement, rig_sensing
from ilic.io.history import History
from ilic.laws.q_filter import QFilter
from ilic.laws.safeguard import Safeguard
from ilic.learning import learn, new_history
from ilic.sim.arm_in_contact import ArmInContact

TRIALS = 25
LONG_TRIALS = 100
#: The Q-filter of the long run [Hz]: a sixth of f_s, below the FFT filter's roll-off
LONG_RUN_Q_CUTOFF = 40.0


def learn_noise_free(experiment: Experiment, trials: int, law=None) -> History:
    """The experiment's learning, noise-free, with the learner's default measurement."""
    law = experiment.law if law is None else law
    history = new_history(experiment.setup, law, experiment.ideal())
    return learn(experiment.setup, law, trials, history=history, progress=False,
                 safeguard=Safeguard(enabled=False))  # fmt: skip


def zero_order_hold_split(experiment: Experiment, history: History, k: int) -> dict[str, Any]:
    """sup|w| of trial k with Ẍ at t_i⁺ (the record's), at t_i⁻ (the previous u) and their
    mean, beside sup|ŵ|: the learner's ŵ estimates the mean's."""
    setup, record = experiment.setup, history[k]
    arm = ArmInContact(setup)
    before = record.xdd.copy()
    for i in range(1, record.samples):
        before[i] = arm.acceleration(record.q[i], record.v[i], record.u[i - 1], record.time[i])[3]
    reference = setup.task_samples

    def sup_w(acceleration: np.ndarray) -> list[float]:
        w = setup.impedance.error(
            record.x, record.xd, acceleration, record.force, reference.position,
            reference.velocity, reference.acceleration, form=setup.error_form,
            desired_force=setup.desired_force,
        )  # fmt: skip
        return np.abs(w).max(axis=0).tolist()

    return {
        "after": sup_w(record.xdd),
        "before": sup_w(before),
        "mean": sup_w(0.5 * (before + record.xdd)),
        "seen": np.abs(record.w_measured).max(axis=0).tolist(),
    }


def figures(history: History) -> dict[str, Any]:
    """Per axis, trial 0 and the last: sup|w|, sup|ŵ|, RMS ŵ, sup|X_e − X_k|; the force."""
    out = {
        "sup_w": history.error_norms("w"),
        "sup_seen": history.error_norms("w_measured"),
        "rms_seen": history.error_norms("w_measured", "rms"),
        "motion": history.error_norms("ideal_error"),
    }
    ideal = history.reference["force_ideal"][:, 0]
    last = history[-1].force[:, 0]
    return {
        **{name: (values[0], values[-1]) for name, values in out.items()},
        "peak_force": (float(np.abs(history[0].force[:, 0]).max()), float(np.abs(last).max())),
        "ideal_peak_force": float(np.abs(ideal).max()),
        "force_error": float(np.abs(last - ideal).max()),
    }


def _cell(first: float, last: float, unit: str) -> str:
    return f"{first:.3g} → {last:.2g} {unit} ({first / last:.3g}×)"


def _rows(result: dict[str, Any], units: list[str], trials: int) -> list[str]:
    force = ["N" if u == "m" else "N m" for u in units]
    labels = {
        "sup_w": ("sup\\|w\\| (true state, Ẍ at t_i⁺)", force),
        "sup_seen": ("sup\\|ŵ\\| (what the learner computes)", force),
        "rms_seen": ("RMS ŵ", force),
        "motion": ("sup\\|X_e − X_k\\|", units),
    }
    rows = []
    for key, (label, unit) in labels.items():
        first, last = result[key]
        cells = " | ".join(_cell(a, b, u) for a, b, u in zip(first, last, unit, strict=True))
        rows.append(f"| {label}, trial 0 → {trials - 1} | {cells} |")
    peak0, peak = result["peak_force"]
    rows.append(
        f"| contact force | peak {peak0:.3g} N (trial 0) → {peak:.4g} N; F_e peak "
        f"{result['ideal_peak_force']:.4g} N; sup\\|F_e − F_k\\| = {result['force_error']:.2g} N"
        " | | |"
    )
    return rows


def markdown(report: dict[str, Any]) -> str:
    """docs/learning_from_logs.md."""
    axes, units = report["axes"], report["units"]
    force = ["N" if u == "m" else "N m" for u in units]
    head = "| | " + " | ".join(axes) + " |\n|" + "|".join(["---"] * (len(axes) + 1)) + "|"
    split = report["zero_order_hold"]
    split_rows = "\n".join(
        f"| {label} | " + " | ".join(f"{v:.3g} {u}" for v, u in zip(split[key], force,
                                                                       strict=True)) + " |"
        for key, label in (("after", "Ẍ at t_i⁺ (the record's w)"),
                           ("before", "Ẍ at t_i⁻ (the previous u_(i−1))"),
                           ("mean", "mean of the two"), ("seen", "ŵ, from the log"))
    )  # fmt: skip
    long_rows = []
    for name, runs in report["long"].items():
        for k, sup_w, seen, motion in runs:
            cells = " | ".join(
                f"{a:.2g} / {b:.2g} / {c:.2g}" for a, b, c in zip(sup_w, seen, motion, strict=True)
            )
            long_rows.append(f"| {name} | {k} | {cells} |")  # fmt: skip
    rig_rows = []
    for method, values in report["rig"].items():
        for which, label in (("seen", "sup\\|ŵ\\|"), ("true", "sup\\|w\\| (true state)"),
                             ("motion", "sup\\|X_e − X_k\\|")):  # fmt: skip
            first, last, reduction = values[which]
            unit = units if which == "motion" else force
            cells = " | ".join(
                f"{a:.3g} → {b:.3g} {u} ({r:.3g}×)"
                for a, b, u, r in zip(first, last, unit, reduction, strict=True)
            )
            rig_rows.append(f"| {method} | {label} | {cells} |")  # fmt: skip
    rig_trials = report["rig_trials"]
    q_cutoff = report["q_cutoff_hz"]
    return f"""# Learning from the log alone: the noise-free TT3000

Written by `python -m ilic.experiments.learning_from_logs`
(`ilic/experiments/learning_from_logs.py`); do not edit by hand.

Every learning update in ilic reads a log: time, the joint positions after the encoders, the
force after the sensor and the feedforward m_k applied (`ilic.io.logs.TrialLog`). The learner
(`ilic.learner.Learner`) forms X̂ = h(q̂) on the nominal task, Ẋ̂ and Ẍ̂ off-line
(`ilic.laws.measurement.Measurement`), ŵ (eq. 13) and contact where |F̂| exceeds a threshold,
and hands that measured trial to the law. `ilic.learn` does this on each simulated trial's
log, `ilic learn-step` on a CSV file, with the same code. Below, the TT3000 reproduction of
Section 5 on the noise-free plant, with `ilic.learn`'s default measurement: the FFT filter
at the Nyquist frequency ({report["sampling_rate"] / 2:g} Hz; pass band to
{report["sampling_rate"] / 4:g} Hz), contact where F̂ ≠ 0.

## The reproduction, {report["trials"]} trials

Plant-inversion law (the default, γ = ½):

{head}
{chr(10).join(_rows(report["plant_inversion"], units, report["trials"]))}

Constant L of eq. 16, Q-filtered on joint 1 (`ilic reproduce tt3000 --law eq16`):

{head}
{chr(10).join(_rows(report["eq16"], units, report["trials"]))}

ŵ is what the learner drives to zero, and the motion follows: X_k reaches the ideal response
X_e of eqs. 21–22 closely. The true w at the samples falls less, for the reason below.

## Where the true w at the samples stops

The simulator's w at t_i uses Ẍ(t_i⁺), the acceleration just after the controller applied its
new u_i. Under the zero-order hold Ẍ steps at every sample (by J M⁻¹ (u_i − u_(i−1))), and the
sampled positions, the only thing a log holds of the motion, show the mean of the two sides.
Trial {report["trials"] - 1} of the plant-inversion run, sup\\|w\\| per joint with each Ẍ:

{head}
{split_rows}

Most of the true w at the samples on joints 2–3 is that step, M_m ΔẌ / 2, which no learner
of sampled positions sees: with the mean of the two accelerations sup\\|w\\| is several times
smaller. What is left there lies above the FFT filter's band, which ŵ does not resolve either;
on joint 1 the sharp release at t = 0 and the contact onsets keep more of it. A learner that
read the simulator's Ẍ(t_i⁺) zeroed w at the samples instead, and its motion settled further
from X_e: the learned motion was a first-order discretisation of the target.

## A long run, and a Q-filter

What the measurement does not resolve, the law does not see: m_k's content near the Nyquist
frequency moves ŵ little and the true w at the samples much. Over {report["long_trials"]}
trials it grows at the start of the trial (t = 0, where the arm is released) on joint 1.
A Q-filter at {q_cutoff:g} Hz on the plant-inversion law's update (order 4, zero phase) keeps
m_k within what the learner sees. Per joint, sup\\|w\\| / sup\\|ŵ\\| / sup\\|X_e − X_k\\|
[N or N m, N or N m, m or rad]:

| law | trial | {" | ".join(axes)} |
|{"|".join(["---"] * (len(axes) + 2))}|
{chr(10).join(long_rows)}

## With the rig's sensors

The TT3000 rig's sensors (`ilic.experiments.robustness.rig_sensing`: quantised encoders in
the PD loop and in the log, 0.5 N force noise) and the learner's measurement for them
(`rig_measurement`: FFT cutoffs 40, 2, 2 Hz, or central differences; contact where
\\|F̂\\| > 2 N). sup per joint, trial 0 → mean of the last 3 of {rig_trials["fft"]} trials
(FFT) and {rig_trials["central"]} (central differences):

| derivatives | | {" | ".join(axes)} |
|{"|".join(["---"] * (len(axes) + 2))}|
{chr(10).join(rig_rows)}
"""


def study() -> dict[str, Any]:
    """Every figure of docs/learning_from_logs.md."""
    from ilic.experiments.tt3000 import tt3000_paper

    experiment = tt3000_paper()
    constant = tt3000_paper(law="eq16")
    history = learn_noise_free(experiment, TRIALS)
    report: dict[str, Any] = {
        "axes": list(experiment.setup.task.axis_names),
        "units": list(experiment.setup.task.units),
        "sampling_rate": experiment.setup.settings.sampling_rate,
        "trials": TRIALS,
        "long_trials": LONG_TRIALS,
        "q_cutoff_hz": LONG_RUN_Q_CUTOFF,
        "plant_inversion": figures(history),
        "eq16": figures(learn_noise_free(constant, TRIALS)),
        "zero_order_hold": zero_order_hold_split(experiment, history, TRIALS - 1),
        "long": {},
    }
    filtered = replace(experiment.law, q_filter=QFilter(LONG_RUN_Q_CUTOFF, 4))
    runs = (("plant inversion", experiment.law),
            (f"plant inversion, Q-filter {LONG_RUN_Q_CUTOFF:g} Hz", filtered))  # fmt: skip
    for name, law in runs:
        long = learn_noise_free(experiment, LONG_TRIALS, law)
        sup_w, seen = long.error_norms("w"), long.error_norms("w_measured")
        motion = long.error_norms("ideal_error")
        report["long"][name] = [
            (k, sup_w[k].tolist(), seen[k].tolist(), motion[k].tolist())
            for k in (TRIALS - 1, LONG_TRIALS // 2 - 1, LONG_TRIALS - 1)
        ]
    report["rig"], report["rig_trials"] = {}, {"fft": TRIALS, "central": 12}
    for method, trials in report["rig_trials"].items():
        result = learn_with_sensing(experiment, rig_sensing(), trials, rig_measurement(method))
        report["rig"][method] = {
            which: (getattr(result, which)[0].tolist(),
                    getattr(result, which)[-3:].mean(axis=0).tolist(),
                    result.reduction(which).tolist())
            for which in ("seen", "true", "motion")
        }  # fmt: skip
    return report


def main(argv: list[str] | None = None) -> int:
    """Run :func:`study` and write docs/learning_from_logs.md (or DIR/learning_from_logs.md)."""
    args = sys.argv[1:] if argv is None else argv
    docs = Path(args[0]) if args else Path("docs")
    text = markdown(study())
    (docs / "learning_from_logs.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

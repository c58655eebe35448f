"""Section 4 shown by simulation: the final impedance error rises with each bound of
Theorem 2 (b_q0, b_d, b_n; eq. 47) and falls back to the noise-free level as the bounds
shrink (Remark 6); and quantised encoders need the off-line FFT filter (Remark 3).

The rig is two parts: its sensors (:func:`rig_sensing`, what the simulator models: encoder
counts, force-sensor noise, the PD loop's velocity filter) and what the learner does with
the log (:func:`rig_measurement`: the off-line derivatives and the contact threshold)."""

from __future__ import annotations

import os
from dataclasses import dataclass, replace

import numpy as np

from ilic.errors import InputError
from ilic.experiments.tt3000 import Experiment
from ilic.io.history import History
from ilic.laws.measurement import Measurement
from ilic.laws.safeguard import Safeguard
from ilic.learning import learn
from ilic.sim.perturbations import Perturbations
from ilic.sim.sensing import EncoderQuantizer, ForceSensorNoise, Sensing

#: TT3000 rig sensing (assumed): the Section 5.1 encoders on the motor side of a 50:1 gear,
#: read with ×4 quadrature decoding, so 600·200 and 800·200 counts per joint revolution on
#: joints 2 and 3 (5.2·10⁻⁵ and 3.9·10⁻⁵ rad); joint 1 at 0.01044 mm per count as stated.
GEAR_RATIO = 50
QUADRATURE = 4
FORCE_NOISE_STD = 0.5  # [N], Gaussian, on the contact axis (joint 1)
#: FFT cutoffs per joint [Hz]: joint 1's 10 µm counts allow 40 Hz, which resolves the release
#: at t = 0 and the contact onset; joints 2–3 (5·10⁻⁵ rad counts) move below 0.2 Hz
RIG_DERIVATIVE_CUTOFF_HZ = (40.0, 2.0, 2.0)
RIG_VELOCITY_CUTOFF_HZ = 30.0  # the PD loop's on-line velocity filter
#: The FFT filter's end fits: joint 1 the default (quartics over 1.5 cutoff periods, 37 ms);
#: joints 2–3, whose 2 Hz cutoff lies far below the PD loop's quantisation chatter, cubics over 3
#: cutoff periods (1.5 s), which pass less of the chatter into the last samples' ŵ, where it
#: varied 3× from trial to trial (docs/fft_derivatives.md, "Chatter at the ends").
RIG_END_WINDOW = (1.5, 3.0, 3.0)
RIG_END_DEGREE = (4, 3, 3)
#: |F̂| above it is contact [N]: 4 standard deviations of the force noise (a false contact
#: in about 6·10⁻⁵ of the free samples)
RIG_CONTACT_THRESHOLD = 4 * FORCE_NOISE_STD

BOUNDS = ("initial_state", "dynamics", "noise")
UNITS = {"initial_state": "rad | m, rad/s | m/s", "dynamics": "N | N m", "noise": "units of w"}


@dataclass(frozen=True)
class SweepPoint:
    """Final level of one learning run: sup|w| per axis, averaged over the last trials."""

    bound: str
    value: float
    final_sup_w: np.ndarray  # true impedance error (m,)
    final_sup_w_measured: np.ndarray  # what the learning law saw (m,)
    first_sup_w: np.ndarray  # trial 0 (m,)


def final_level(history, last: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(sup|w|, sup|ŵ|) per axis averaged over the last ``last`` trials."""
    return (
        history.error_norms("w")[-last:].mean(axis=0),
        history.error_norms("w_measured")[-last:].mean(axis=0),
    )


def sweep_bound(
    experiment: Experiment,
    bound: str,
    values,
    trials: int = 15,
    seed: int = 0,
    sensing: Sensing | None = None,
    measurement: Measurement | None = None,
) -> list[SweepPoint]:
    """Learn ``trials`` trials for each value of one bound of Theorem 2 (the others 0);
    the learner estimates with ``measurement`` (default: :func:`ilic.learn`'s)."""
    if bound not in BOUNDS:
        raise InputError(f"bound must be one of {', '.join(BOUNDS)}, got {bound!r}")
    points = []
    for value in values:
        setup = replace(
            experiment.setup,
            perturbations=Perturbations(**{bound: float(value)}, seed=seed),
            sensing=sensing,
        )
        history = learn(setup, experiment.law, trials, progress=False, measurement=measurement,
                        safeguard=Safeguard(enabled=False))  # fmt: skip
        final, measured = final_level(history)
        points.append(SweepPoint(bound, float(value), final, measured, history.error_norms("w")[0]))
    return points


def rig_sensing(*, gear_ratio: int = GEAR_RATIO) -> Sensing:
    """The TT3000 rig's sensors (module constants): quantised encoders, read by the PD loop
    and logged, and force-sensor noise; ``gear_ratio=1`` with no quadrature takes the paper's
    counts as per joint revolution."""
    if not isinstance(gear_ratio, int) or gear_ratio < 1:
        raise InputError(f"gear_ratio must be an integer >= 1, got {gear_ratio!r}")
    multiplier = gear_ratio * QUADRATURE if gear_ratio > 1 else 1
    encoders = EncoderQuantizer.from_counts(
        [None, 600 * multiplier, 800 * multiplier], [0.01044e-3, None, None]
    )
    return Sensing(
        encoders,
        ForceSensorNoise([FORCE_NOISE_STD, 0.0, 0.0], [0.0, 0.0, 0.0]),
        velocity_cutoff_hz=RIG_VELOCITY_CUTOFF_HZ,
    )


def rig_measurement(differentiation: str = "fft") -> Measurement:
    """What the learner does with the rig's logs: derivatives by the FFT filter at
    :data:`RIG_DERIVATIVE_CUTOFF_HZ` with the force through the same low-pass (``"fft"``),
    or by ``"central"`` differences, and contact where |F̂| > :data:`RIG_CONTACT_THRESHOLD`."""
    if differentiation != "fft":
        return Measurement(None, differentiation, RIG_CONTACT_THRESHOLD)  # type: ignore[arg-type]
    return Measurement(RIG_DERIVATIVE_CUTOFF_HZ, "fft", RIG_CONTACT_THRESHOLD, filter_force=True,
                       end_window=RIG_END_WINDOW, end_degree=RIG_END_DEGREE)  # fmt: skip


@dataclass(frozen=True)
class SensedLearning:
    """Learning with rig sensing, per trial and axis.

    ``seen``: sup|ŵ|, the impedance error the learning law computes from the sensors (what
    the paper's Figs. 5–7 show); ``true``: sup|w| of the true state at the samples, which
    also holds the PD loop's quantisation chatter (non-repetitive: no feedforward removes
    it);
    ``motion``: sup|X_e − X_k|, the true motion against the ideal response (eqs. 21–22).
    """

    history: History
    seen: np.ndarray  # (K, m)
    true: np.ndarray  # (K, m)
    motion: np.ndarray  # (K, m)

    def reduction(self, which: str = "seen") -> np.ndarray:
        """First trial over the mean of the last three, per axis."""
        values = getattr(self, which)
        return values[0] / values[-3:].mean(axis=0)


def learn_with_sensing(
    experiment: Experiment, sensing: Sensing, trials: int, measurement: Measurement | None = None
) -> SensedLearning:
    """Learn ``trials`` trials of an experiment with the sensors ``sensing``, the learner
    estimating with ``measurement`` (default :func:`rig_measurement`), and report ŵ, w and
    X_e − X_k."""
    setup = replace(experiment.setup, sensing=sensing)
    measurement = rig_measurement() if measurement is None else measurement
    history = learn(setup, experiment.law, trials, progress=False, measurement=measurement,
                    safeguard=Safeguard(enabled=False))  # fmt: skip
    ideal = experiment.ideal().position
    motion = np.array([np.abs(ideal - record.x).max(axis=0) for record in history.trials])
    return SensedLearning(
        history, history.error_norms("w_measured"), history.error_norms("w"), motion
    )


def plot_sweeps(sweeps: dict[str, list[SweepPoint]], axes: list[str], path: str | os.PathLike):
    """Final sup|w| against each bound, one panel per bound (log-log, zero shown at left)."""
    from ilic.viz.plots import pyplot, save_figure

    figure, panels = pyplot().subplots(1, len(sweeps), figsize=(4.3 * len(sweeps), 3.6))
    for panel, (bound, points) in zip(np.atleast_1d(panels), sweeps.items(), strict=True):
        values = np.array([p.value for p in points])
        finals = np.array([p.final_sup_w_measured for p in points])
        positive = values > 0
        smallest = values[positive].min() if positive.any() else 1.0
        shown = np.where(positive, values, smallest / 10)
        for j, name in enumerate(axes):
            panel.loglog(shown, finals[:, j], marker="o", label=name)
        panel.set_xlabel(f"bound {bound} [{UNITS[bound]}] (leftmost: 0)")
        panel.set_ylabel("final sup |ŵ| (last 3 trials)")
        panel.set_title(f"b_{ {'initial_state': 'q0', 'dynamics': 'd', 'noise': 'n'}[bound] }")
        panel.grid(alpha=0.3, which="both")
        panel.legend(fontsize=8)
    return save_figure(figure, path)

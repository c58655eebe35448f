"""Beyond eq. 17: will the impedance error fall monotonically from trial to trial?

Eq. 17 guarantees convergence in the α-norm (eq. 35), which allows the sup-norm of w to grow
by orders of magnitude first (docs/eq17_long_trials.md). Here the update
m_{k+1} = m_k + Q[L w_k] (eq. 16, optional zero-phase Q-filter) gives, on the loop
linearised along the trajectory (:mod:`ilic.analysis.linearization`),
δw_{k+1} = (I + H_s Q L_s) δw_k with H_s = ∂w/∂m (at high frequency H_s → −(M_m + M_E)
J R⁻¹, the matrix of eq. 17), so at each frequency ω the error is multiplied per trial by
ρ_s(ω) = ‖I + H_s(e^{jωΔt}) Q(ω) L_s‖₂ (spectral norm).

The error falls monotonically (to this frozen-time approximation) when ρ_s(ω) < 1 at every
segment and frequency up to Nyquist; max ρ is the predicted worst per-trial factor, and the
frequencies with ρ ≥ 1 are the band responsible. Why frozen-time frequency responses rather
than the lifted N×N map: the lifted matrix of a 3600-sample, 7-joint trial has 6·10⁸
entries, whereas the robot's dynamics change slowly compared with the loop's bandwidth, so
per-segment responses capture the same sign changes of H that drive growth
(docs/eq17_long_trials.md), at the cost of ignoring the finite horizon.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic.analysis.linearization import Linearization, linearize
from ilic.errors import InputError
from ilic.laws.eq16 import LearningLaw
from ilic.sim.record import TrialRecord
from ilic.sim.setup import Setup


def q_filter_gain(law: LearningLaw, joints: int, frequencies_hz: np.ndarray, fs: float):
    """|Q(ω)|² per joint (zero-phase: forwards and backwards), shape (F, n); 1 without Q."""
    from scipy import signal

    gain = np.ones((len(frequencies_hz), joints))
    if law.q_filter is None:
        return gain
    for j, cutoff in enumerate(law.q_filter.cutoffs(joints)):
        if cutoff is None:
            continue
        if cutoff >= fs / 2:
            raise InputError(
                f"cutoff_hz must be below the Nyquist frequency {fs / 2:g} Hz, got {cutoff}"
            )
        sos = signal.butter(law.q_filter.order, cutoff, fs=fs, output="sos")
        _, response = signal.sosfreqz(sos, worN=np.asarray(frequencies_hz), fs=fs)
        gain[:, j] = np.abs(response) ** 2
    return gain


@dataclass(frozen=True)
class MonotonicityReport:
    """ρ_s(ω) = ‖I + H_s Q L_s‖₂ per segment and frequency, and its verdict."""

    frequencies_hz: np.ndarray  # (F,)
    time: np.ndarray  # (S,) [s]
    contact: np.ndarray  # (S,)
    factor: np.ndarray  # (S, F) per-trial factor

    @property
    def worst(self) -> tuple[int, int]:
        """(segment, frequency) indices of the largest factor."""
        s, f = np.unravel_index(int(np.argmax(self.factor)), self.factor.shape)
        return int(s), int(f)

    @property
    def worst_factor(self) -> float:
        """The predicted worst per-trial growth (> 1) or slowest decay (< 1) factor."""
        return float(self.factor.max())

    @property
    def worst_time(self) -> float:
        """The time [s] of the worst factor."""
        return float(self.time[self.worst[0]])

    @property
    def worst_frequency_hz(self) -> float:
        """The frequency [Hz] of the worst factor."""
        return float(self.frequencies_hz[self.worst[1]])

    #: Factors up to 1 + tolerance count as "no growth" (frequencies a Q-filter stops
    #: have a factor of exactly 1 up to rounding).
    tolerance: float = 1e-6

    @property
    def holds(self) -> bool:
        """No growth predicted: every factor ≤ 1 (+ tolerance)."""
        return self.worst_factor <= 1.0 + self.tolerance

    def bad_band_hz(self) -> tuple[float, float] | None:
        """(lowest, highest) frequency [Hz] where some segment has a factor > 1 + tolerance."""
        bad = np.flatnonzero((self.factor > 1.0 + self.tolerance).any(axis=0))
        if bad.size == 0:
            return None
        return float(self.frequencies_hz[bad[0]]), float(self.frequencies_hz[bad[-1]])

    def slowest_learned_factor(self) -> float:
        """Largest factor below 0.999: the slowest decay among the frequencies the law
        actually learns (NaN if it learns none)."""
        learned = self.factor[self.factor < 0.999]
        return float(learned.max()) if learned.size else float("nan")

    def factor_at(self, frequency_hz: float) -> np.ndarray:
        """Per-segment factor at the grid frequency nearest ``frequency_hz``."""
        return self.factor[:, int(np.argmin(np.abs(self.frequencies_hz - frequency_hz)))]


def default_frequencies(setup: Setup, count: int = 240) -> np.ndarray:
    """Log-spaced from one cycle per trial to just below Nyquist [Hz]."""
    settings = setup.settings
    return np.geomspace(1.0 / settings.duration, 0.499 * settings.sampling_rate, count)


def monotonic_convergence(
    setup: Setup,
    law: LearningLaw,
    record: TrialRecord | None = None,
    *,
    segments: int = 48,
    frequencies_hz: ArrayLike | None = None,
    linearization: Linearization | None = None,
) -> MonotonicityReport:
    """Predict whether eq. 16 (with its Q-filter) makes w fall monotonically."""
    from ilic.analysis.eq17 import check_analysis

    check_analysis(setup)
    if not callable(getattr(law, "gain_at", None)):
        raise InputError(f"law must be an ilic.LearningLaw, got {type(law).__name__} {law!r}")
    if record is not None:
        check.instance(record, TrialRecord, "record", "an ilic.TrialRecord or None")
    segments = check.integer(segments, "segments", 1)
    if frequencies_hz is not None:
        frequencies_hz = check.finite_array(frequencies_hz, "frequencies_hz")
    lin = linearization or linearize(setup, record, segments=segments)
    freqs = default_frequencies(setup) if frequencies_hz is None else np.asarray(frequencies_hz)
    n, m_dim = setup.robot.nv, setup.task.dim
    response = lin.frequency_response(freqs)  # (S, F, m, n)
    q_gain = q_filter_gain(law, n, freqs, setup.settings.sampling_rate)  # (F, n)
    gains = np.stack([law.gain_at(q, n, m_dim) for q in lin.q])  # (S, n, m)
    with np.errstate(over="ignore", invalid="ignore"):  # refused below
        loop = np.einsum("sfmn,fn,snk->sfmk", response, q_gain, gains)
    if not np.all(np.isfinite(loop)):
        f = int(np.argwhere(~np.isfinite(loop))[0][1])
        raise InputError(
            f"the monotonic check's loop I + P(jω) Q L is not finite at {freqs[f]:.4g} Hz: the "
            "PD gains or the learning gain are beyond double precision"
        )
    factor = np.linalg.norm(np.eye(m_dim) + loop, ord=2, axis=(-2, -1))
    return MonotonicityReport(freqs, lin.time, lin.contact, factor)

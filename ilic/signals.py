"""Signals over a trial: off-line differentiation of sampled positions (Remark 3,
Section 5.2) and per-axis norms (sup, RMS, the alpha-norm of eq. 19).

On the TT3000 the velocities and accelerations the learning law needs come from an off-line
FFT filter (Zhang 1996), which removes the severe noise of a second numerical
differentiation: :func:`fft_derivatives`. :func:`central_differences` is there for
comparison. How the FFT filter treats the ends of a non-periodic record, and the accuracy it
reaches, is in docs/fft_derivatives.md.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic._validation import finite_array
from ilic.errors import InputError

#: Fewest samples fft_derivatives accepts.
MIN_FFT_SAMPLES = 8


#: The low-pass gain is 1 up to PASS_FRACTION * cutoff_hz, then a raised cosine to 0 at
#: cutoff_hz (gain 0.5 at 0.75 * cutoff_hz).
PASS_FRACTION = 0.5


#: End fits: a least-squares polynomial of this degree ...
_END_FIT_DEGREE = 4


#: ... over this many periods of the cutoff frequency at each end of the record.
_END_FIT_CUTOFF_PERIODS = 1.5


# Relative slack on the cutoff range checks, so that 1 / (2 dt) itself is accepted.
_RANGE_RTOL = 1e-12


def _sample_period(dt: object) -> float:
    """The sample period dt [s]: finite and > 0."""
    value = check.scalar(dt, "dt")
    if value <= 0.0:
        raise InputError(f"dt must be > 0 s, got {value}")
    return value


def _signal(x: ArrayLike, min_samples: int) -> np.ndarray:
    """Samples x as a finite float array of shape (N,) or (N, dim), N >= min_samples."""
    array = finite_array(x, "x")
    if array.ndim not in (1, 2):
        raise InputError(f"x must have shape (N,) or (N, dim), got shape {array.shape}")
    if array.shape[0] < min_samples:
        raise InputError(f"x must have at least {min_samples} samples, got {array.shape[0]}")
    return array


def _low_pass(f: np.ndarray, cutoff_hz: float) -> np.ndarray:
    """Zero-phase gain: 1 below PASS_FRACTION * cutoff_hz, raised cosine to 0 at cutoff_hz."""
    f_pass = PASS_FRACTION * cutoff_hz
    phase = np.clip((f - f_pass) / (cutoff_hz - f_pass), 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * phase))


def _end_fits(
    x: np.ndarray,
    dt: float,
    cutoff_hz: float,
    periods: float = _END_FIT_CUTOFF_PERIODS,
    degree: int = _END_FIT_DEGREE,
) -> tuple[np.ndarray, ...]:
    """Values and curvatures at both ends of x (N, dim), by least-squares end polynomials of
    ``degree`` over ``periods`` / ``cutoff_hz`` seconds."""
    n = x.shape[0]
    window = round(periods / (cutoff_hz * dt)) + 1
    window = min(n, max(degree + 2, window))
    span = (window - 1) * dt
    vander = np.vander(np.linspace(0.0, 1.0, window), degree + 1, increasing=True)
    fit = np.linalg.pinv(vander)[[0, 2]]  # rows: value, half the curvature (in span units)
    head = fit @ x[:window]
    tail = fit @ x[: -window - 1 : -1]  # time reversed: the curvature keeps its sign
    scale = np.array([[1.0], [2.0 / span**2]])
    (value_0, curv_0), (value_1, curv_1) = head * scale, tail * scale
    return value_0, curv_0, value_1, curv_1


def fft_derivatives(
    x: ArrayLike,
    dt: float,
    cutoff_hz: float,
    end_window: float = _END_FIT_CUTOFF_PERIODS,
    end_degree: int = _END_FIT_DEGREE,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Off-line zero-phase low-pass filtering and differentiation in the frequency domain.

    Arguments:

    - ``x``: positions sampled every ``dt``, shape (N,) or (N, dim), N >= 8, finite;
    - ``dt``: sample period [s], > 0;
    - ``cutoff_hz``: the gain falls from 1 at ``cutoff_hz / 2`` along a raised cosine to 0 at
      ``cutoff_hz`` [Hz]; between one cycle per record, 1 / (N dt), and the Nyquist
      frequency, 1 / (2 dt);
    - ``end_window``: the end fits' window in periods of the cutoff (``end_window / cutoff_hz``
      seconds at each end; docs/fft_derivatives.md: a longer window passes less of what lies
      above the cutoff into the end samples, and is biased for content near it);
    - ``end_degree``: the end fits' polynomial degree, 2 to 6 (a lower one passes less noise
      and chatter into the end estimates, and follows less motion near the ends).

    Returns ``(x_filtered, x_dot, x_ddot)``, each shaped like ``x``.

    Method: subtract the cubic that matches the end values and curvatures (estimated by
    least-squares polynomials of ``end_degree`` (quartics) over ``end_window / cutoff_hz`` s at
    each end), extend the residual
    oddly about both end samples to a period of 2 (N - 1) samples, ``numpy.fft.rfft``,
    multiply by the low-pass gain and by (j w) and (j w)^2, invert, and add back the
    cubic and its derivatives. The module docstring compares end treatments and gives
    the accuracy reached.
    """
    step = _sample_period(dt)
    samples = _signal(x, MIN_FFT_SAMPLES)
    cutoff = check.scalar(cutoff_hz, "cutoff_hz")
    n = samples.shape[0]
    nyquist = 1.0 / (2.0 * step)
    lowest = 1.0 / (n * step)
    if cutoff > nyquist * (1.0 + _RANGE_RTOL):
        raise InputError(
            f"cutoff_hz must not exceed the Nyquist frequency {nyquist:g} Hz (1/(2 dt)), "
            f"got {cutoff}"
        )
    if cutoff < lowest * (1.0 - _RANGE_RTOL):
        raise InputError(
            f"cutoff_hz must be at least one cycle per record, 1/(N dt) = {lowest:g} Hz, "
            f"got {cutoff}"
        )

    columns = samples.reshape(n, -1)
    duration = (n - 1) * step
    s = np.linspace(0.0, 1.0, n)[:, None]
    periods = check.positive(end_window, "end_window")
    degree = check.integer(end_degree, "end_degree", 2, 6)
    value_0, curv_0, value_1, curv_1 = _end_fits(columns, step, cutoff, periods, degree)
    # Cubic g: g(0) = value_0, g(T) = value_1, g''(0) = curv_0, g''(T) = curv_1, with the
    # spline basis phi(s) = (s^3 - s) / 6 (phi(0) = phi(1) = 0, phi'' = s).
    phi_0, phi_1 = ((1.0 - s) ** 3 - (1.0 - s)) / 6.0, (s**3 - s) / 6.0
    dphi_0, dphi_1 = (1.0 - 3.0 * (1.0 - s) ** 2) / 6.0, (3.0 * s**2 - 1.0) / 6.0
    trend = value_0 * (1.0 - s) + value_1 * s + duration**2 * (curv_0 * phi_0 + curv_1 * phi_1)
    trend_dot = (value_1 - value_0) / duration + duration * (curv_0 * dphi_0 + curv_1 * dphi_1)
    trend_ddot = curv_0 * (1.0 - s) + curv_1 * s

    residual = columns - trend
    residual[[0, -1]] = 0.0  # the end samples are represented by the end fits
    extended = np.concatenate([residual, -residual[-2:0:-1]], axis=0)
    period = extended.shape[0]
    spectrum = np.fft.rfft(extended, axis=0)
    f = np.fft.rfftfreq(period, step)
    gain = _low_pass(f, cutoff)[:, None]  # 0 at the Nyquist bin: cutoff <= Nyquist
    jw = (2j * np.pi * f)[:, None]
    filtered = spectrum * gain
    outputs = (
        np.fft.irfft(filtered, n=period, axis=0)[:n] + trend,
        np.fft.irfft(filtered * jw, n=period, axis=0)[:n] + trend_dot,
        np.fft.irfft(filtered * jw**2, n=period, axis=0)[:n] + trend_ddot,
    )
    x_filtered, x_dot, x_ddot = (out.reshape(samples.shape) for out in outputs)
    return x_filtered, x_dot, x_ddot


def central_differences(x: ArrayLike, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(x_dot, x_ddot)`` by second-order central differences, for comparison.

    ``np.gradient(..., edge_order=2)`` applied once and twice along axis 0 (so the
    interior acceleration is (x[i+2] - 2 x[i] + x[i-2]) / (4 dt^2)). ``x`` has shape
    (N,) or (N, dim), N >= 3; ``dt`` [s] > 0.
    """
    step = _sample_period(dt)
    samples = _signal(x, 3)
    x_dot = np.gradient(samples, step, axis=0, edge_order=2)
    x_ddot = np.gradient(x_dot, step, axis=0, edge_order=2)
    return x_dot, x_ddot


NormKind = Literal["sup", "rms", "alpha"]


def norms(signal: np.ndarray, time: np.ndarray, kind: NormKind = "sup", alpha: float = 1.0):
    """Per-axis norm over a trial: sup |b|, RMS, or the α-norm sup e^{−αt}|b(t)| of eq. 19."""
    signal = np.asarray(signal, dtype=float)
    if kind == "sup":
        return np.abs(signal).max(axis=-2)
    if kind == "rms":
        return np.sqrt(np.mean(signal**2, axis=-2))
    if kind == "alpha":
        if not alpha > 0:
            raise InputError(f"alpha must be > 0, got {alpha}")
        weight = np.exp(-alpha * np.asarray(time))[:, None]
        return np.abs(signal * weight).max(axis=-2)
    raise InputError(f"norm kind must be 'sup', 'rms' or 'alpha', got {kind!r}")

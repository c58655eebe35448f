"""Sensing: off-line FFT differentiation, encoder quantisation and force-sensor noise.

Remark 3 of Wang & Cheah: the learning law (eqs. 13, 16) needs positions and forces
measured on-line, and velocities and accelerations computed off-line. Section 5.2: on the
TT3000 these come from an off-line FFT filter (Zhang 1996), which removes the severe noise
of a second numerical differentiation. Section 5.1: the joints are read by incremental
encoders (joint 1 prismatic, 0.01044 mm per pulse; joints 2 and 3, 600 and 800 pulses per
revolution) and the contact force by a Lord force sensor.

End treatment of :func:`fft_derivatives`. A trial is not periodic, but the FFT treats it
as periodic, so a mismatch at the ends leaks into every frequency. Six treatments were
compared on x = sin(2 pi t + 0.4) plus a quartic trend, 3600 samples, dt = 1/244 s, cutoff
10 Hz (end derivatives estimated as below); worst error within 1 s of an end, relative to
the largest true value:

===================================================================  =======  =======
treatment of the ends                                                 x_dot    x_ddot
===================================================================  =======  =======
mirror (even) extension to 2N, no trend                               0.88     4.6
subtract the line through the end values, periodic                    0.34     1.9
subtract that line, odd extension about the end samples               0.078    0.92
subtract the cubic Hermite (end values and slopes), periodic          0.047    0.60
subtract the quintic Hermite (values, slopes, curvatures), periodic   0.0014   0.021
**subtract the cubic matching values and curvatures, odd extension**  0.00096  0.0081
===================================================================  =======  =======

The last is used. An odd extension about an end sample, r(-t) = -r(t), continues every odd
derivative (slope, third derivative) by itself, so only the even ones must be made to
vanish: after subtracting the cubic that matches the end values and curvatures, the
extended residual is continuous up to its third derivative (the quintic Hermite with a
periodic extension only up to the second, and it needs end slopes as well). End values
and curvatures are estimated by least-squares quartics over the first and last
1.5 / cutoff_hz seconds (at least 6 samples): a shorter window is noisier, a longer one
is biased for content approaching the pass-band edge.

What is left at the ends is that estimate: by symmetry, the filtered position and
acceleration at the first and last samples are the end fit's value and curvature, and the
fit's error fades over about 1 / cutoff_hz into the record. Measured on the signal above
with the sine at frequency f, worst relative error more than 1 s from the ends / within
1 s of an end:

- f = 0.5 Hz: x_dot 4e-8 / 8e-5,  x_ddot 6e-7 / 1.2e-3;
- f = 1 Hz:   x_dot 6e-7 / 1e-3,  x_ddot 4e-6 / 8e-3;
- f = 2.5 Hz: x_dot 6e-6 / 1.1e-2, x_ddot 2e-5 / 3.6e-2;
- f = 4 Hz:   x_dot 3e-5 / 7.5e-2, x_ddot 4e-5 / 0.25 (near the pass-band edge, 5 Hz).

A cubic is reproduced exactly, ends included. The price is paid by noise and by content
above the cutoff, both of which the end fits pass more than the filter does: white noise
on x gives a derivative noise whose standard deviation at the end samples is about 11
(x_dot) and 17 (x_ddot) times the interior one (which is still 28 and 170 times below that
of :func:`central_differences`); a sinusoid above the cutoff, cut to 8e-4 (12 Hz) or
1.3e-4 (30 Hz) of its amplitude more than 1 s from the ends, survives in the first and
last few samples (at 12 Hz fully; at 30 Hz 0.6 of its amplitude in x, and 0.06 of its
second derivative in x_ddot).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from numbers import Real

import numpy as np
from numpy.typing import ArrayLike

from ilic._validation import finite_array
from ilic.errors import InputError

__all__ = [
    "EncoderQuantizer",
    "ForceSensorNoise",
    "central_differences",
    "fft_derivatives",
    "tt3000_encoders",
]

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


# --------------------------------------------------------------------------- helpers


def _show(value: object) -> str:
    """A value as it should appear in a message (numpy scalars shown as Python ones)."""
    if isinstance(value, np.generic):
        value = value.item()
    return str(value)


def _scalar(value: object, name: str) -> float:
    """A finite real scalar, or InputError naming ``name``."""
    if isinstance(value, bool | np.bool_):
        raise InputError(f"{name} must be a real number, got {value!r}")
    array = finite_array(value, name)  # type: ignore[arg-type]
    if array.ndim != 0:
        raise InputError(f"{name} must be a scalar, got shape {array.shape}")
    return float(array)


def _sample_period(dt: object) -> float:
    """The sample period dt [s]: finite and > 0."""
    value = _scalar(dt, "dt")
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


def _end_fits(x: np.ndarray, dt: float, cutoff_hz: float) -> tuple[np.ndarray, ...]:
    """Values and curvatures at both ends of x (N, dim), by least-squares end polynomials."""
    n = x.shape[0]
    window = round(_END_FIT_CUTOFF_PERIODS / (cutoff_hz * dt)) + 1
    window = min(n, max(_END_FIT_DEGREE + 2, window))
    span = (window - 1) * dt
    vander = np.vander(np.linspace(0.0, 1.0, window), _END_FIT_DEGREE + 1, increasing=True)
    fit = np.linalg.pinv(vander)[[0, 2]]  # rows: value, half the curvature (in span units)
    head = fit @ x[:window]
    tail = fit @ x[: -window - 1 : -1]  # time reversed: the curvature keeps its sign
    scale = np.array([[1.0], [2.0 / span**2]])
    (value_0, curv_0), (value_1, curv_1) = head * scale, tail * scale
    return value_0, curv_0, value_1, curv_1


# --------------------------------------------------------------------------- derivatives


def fft_derivatives(
    x: ArrayLike, dt: float, cutoff_hz: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Off-line zero-phase low-pass filtering and differentiation in the frequency domain.

    Args:
        x: positions sampled every ``dt``, shape (N,) or (N, dim), N >= 8, finite.
        dt: sample period [s], > 0.
        cutoff_hz: the gain falls from 1 at ``cutoff_hz / 2`` along a raised cosine to 0 at
            ``cutoff_hz`` [Hz]; between one cycle per record, 1 / (N dt), and the Nyquist
            frequency, 1 / (2 dt).

    Returns:
        ``(x_filtered, x_dot, x_ddot)``, each shaped like ``x``.

    Method: subtract the cubic that matches the end values and curvatures (estimated by
    least-squares quartics over ``1.5 / cutoff_hz`` s at each end), extend the residual
    oddly about both end samples to a period of 2 (N - 1) samples, ``numpy.fft.rfft``,
    multiply by the low-pass gain and by (j w) and (j w)^2, invert, and add back the
    cubic and its derivatives. The module docstring compares end treatments and gives
    the accuracy reached.
    """
    step = _sample_period(dt)
    samples = _signal(x, MIN_FFT_SAMPLES)
    cutoff = _scalar(cutoff_hz, "cutoff_hz")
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
    value_0, curv_0, value_1, curv_1 = _end_fits(columns, step, cutoff)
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


# --------------------------------------------------------------------------- sensors


def _positive_entry(value: object, name: str) -> float:
    """One finite entry > 0 of a per-joint list, or InputError naming ``name``."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, Real):
        raise InputError(f"{name} must be a real number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise InputError(f"{name} must be finite, got {_show(value)}")
    if number <= 0.0:
        raise InputError(f"{name} must be > 0, got {_show(value)}")
    return number


def _read_only(array: np.ndarray) -> np.ndarray:
    copy = np.array(array, dtype=float)
    copy.setflags(write=False)
    return copy


@dataclass(frozen=True)
class EncoderQuantizer:
    """Incremental-encoder quantisation, one resolution per joint.

    A revolute joint with ``counts_per_rev`` counts per revolution of the joint has
    resolution 2 pi / counts_per_rev [rad]; a prismatic joint has ``resolution`` [m] per
    count. The measured position is what an up/down counter zeroed at q = 0 holds,
    ``resolution * floor(q / resolution)``: the reading changes only when an edge at a
    multiple of the resolution is crossed, so q - measure(q) lies in [0, resolution)
    (mean resolution / 2, standard deviation resolution / sqrt(12)), not in
    [-resolution / 2, resolution / 2) as rounding would give.
    """

    resolution: np.ndarray  # (n,) [rad or m] per count, > 0

    def __post_init__(self) -> None:
        res = finite_array(self.resolution, "resolution")
        if res.ndim != 1 or res.size == 0:
            raise InputError(
                f"resolution must have shape (n,) with n >= 1 (one per joint), got shape "
                f"{res.shape}"
            )
        bad = np.flatnonzero(res <= 0.0)
        if bad.size:
            j = int(bad[0])
            raise InputError(f"resolution[{j}] must be > 0, got {res[j]}")
        object.__setattr__(self, "resolution", _read_only(res))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, EncoderQuantizer):
            return NotImplemented
        return bool(np.array_equal(self.resolution, other.resolution))

    def __hash__(self) -> int:
        return hash(self.resolution.tobytes())

    @property
    def n_joints(self) -> int:
        """Number of joints n."""
        return int(self.resolution.size)

    @classmethod
    def from_counts(
        cls,
        counts_per_rev: Sequence[float | None],
        metres_per_count: Sequence[float | None],
    ) -> EncoderQuantizer:
        """Per joint exactly one of: counts per joint revolution (revolute) or metres per
        count (prismatic); the other entry is None."""
        counts, metres = list(counts_per_rev), list(metres_per_count)
        if len(counts) != len(metres):
            raise InputError(
                "counts_per_rev and metres_per_count must have the same length (one entry "
                f"per joint), got {len(counts)} and {len(metres)}"
            )
        if not counts:
            raise InputError("counts_per_rev must have at least one joint, got 0")
        resolution = []
        for j, (c, m) in enumerate(zip(counts, metres, strict=True)):
            if (c is None) == (m is None):
                got = "neither" if c is None else f"both ({_show(c)} and {_show(m)})"
                raise InputError(
                    f"joint {j} must have exactly one of counts_per_rev[{j}] and "
                    f"metres_per_count[{j}], got {got}"
                )
            if c is not None:
                resolution.append(2.0 * math.pi / _positive_entry(c, f"counts_per_rev[{j}]"))
            else:
                resolution.append(_positive_entry(m, f"metres_per_count[{j}]"))
        return cls(np.array(resolution))

    def measure(self, q: ArrayLike) -> np.ndarray:
        """Quantised positions of q, shape (n,) or (..., n): resolution * floor(q / res)."""
        positions = finite_array(q, "q")
        n = self.resolution.size
        if positions.ndim == 0 or positions.shape[-1] != n:
            raise InputError(
                f"q must have shape ({n},) or (..., {n}) (one entry per joint), got shape "
                f"{positions.shape}"
            )
        res = self.resolution
        counts = np.floor(positions / res)
        # Make the result the largest computed multiple counts * res that is <= q, so
        # that measure is idempotent despite rounding in q / res.
        counts += (counts + 1.0) * res <= positions
        counts -= counts * res > positions
        return counts * res


def tt3000_encoders() -> EncoderQuantizer:
    """The TT3000 encoders of Section 5.1: joint 1 prismatic, 0.01044 mm per pulse; joints 2
    and 3, 600 and 800 pulses per revolution, taken as counts per revolution of the joint
    itself (the paper states no gearing, and no quadrature multiplication)."""
    return EncoderQuantizer.from_counts([None, 600, 800], [0.01044e-3, None, None])


@dataclass(frozen=True)
class ForceSensorNoise:
    """Additive force-sensor error per axis: Gaussian noise of standard deviation ``std``
    [N] (>= 0) plus a constant ``bias`` [N]; both of shape (m,)."""

    std: np.ndarray
    bias: np.ndarray

    def __post_init__(self) -> None:
        std = finite_array(self.std, "std")
        bias = finite_array(self.bias, "bias")
        if std.ndim != 1 or std.size == 0:
            raise InputError(
                f"std must have shape (m,) with m >= 1 (one per axis), got shape {std.shape}"
            )
        if bias.shape != std.shape:
            raise InputError(
                f"bias must have the same shape as std {std.shape}, got shape {bias.shape}"
            )
        bad = np.flatnonzero(std < 0.0)
        if bad.size:
            j = int(bad[0])
            raise InputError(f"std[{j}] must be >= 0 N, got {std[j]}")
        object.__setattr__(self, "std", _read_only(std))
        object.__setattr__(self, "bias", _read_only(bias))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ForceSensorNoise):
            return NotImplemented
        return bool(np.array_equal(self.std, other.std) and np.array_equal(self.bias, other.bias))

    def __hash__(self) -> int:
        return hash((self.std.tobytes(), self.bias.tobytes()))

    def measure(self, force: ArrayLike, rng: np.random.Generator) -> np.ndarray:
        """Measured force ``force + bias + std * N(0, 1)``, force of shape (m,) or (..., m)."""
        true = finite_array(force, "force")
        m = self.std.size
        if true.ndim == 0 or true.shape[-1] != m:
            raise InputError(
                f"force must have shape ({m},) or (..., {m}) (one entry per axis), got shape "
                f"{true.shape}"
            )
        if not isinstance(rng, np.random.Generator):
            raise InputError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        return true + self.bias + self.std * rng.standard_normal(true.shape)


@dataclass(frozen=True)
class Sensing:
    """How the controller senses the arm; every part is off by default.

    - ``encoders``: the PD loop (eq. 7) then sees quantised positions, and a velocity from
      their backward difference, low-passed on-line (first order, ``velocity_cutoff_hz``;
      None: raw difference). Without encoders the loop sees the true state.
    - ``force_noise``: the force used by the learning law is F + bias + noise.
    - ``derivative_cutoff_hz``: the learning law's Ẋ and Ẍ (and X) come off-line from the
      sampled positions, by ``differentiation`` = ``"fft"`` (:func:`fft_derivatives`, the
      paper's method) or ``"central"`` (:func:`central_differences`, no filtering);
      one cutoff for every axis or a tuple of one per task axis; None: the simulator's
      exact values (only without encoders).
    - ``seed``: the force noise of trial k is drawn from ``default_rng([seed, k])``.
    """

    encoders: EncoderQuantizer | None = None
    force_noise: ForceSensorNoise | None = None
    derivative_cutoff_hz: float | tuple[float, ...] | None = None
    differentiation: str = "fft"
    velocity_cutoff_hz: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if self.differentiation not in ("fft", "central"):
            raise InputError(
                f"differentiation must be 'fft' or 'central', got {self.differentiation!r}"
            )
        for name in ("derivative_cutoff_hz", "velocity_cutoff_hz"):
            value = getattr(self, name)
            if value is None:
                continue
            per_axis = name == "derivative_cutoff_hz" and isinstance(value, tuple | list)
            if per_axis and any(v is None for v in value):
                raise InputError(f"{name} must give a cutoff for every axis, got {value!r}")
            numbers = [_scalar(v, name) for v in (value if per_axis else [value])]
            for number in numbers:
                if not number > 0:
                    raise InputError(f"{name} must be > 0 Hz, got {number}")
            object.__setattr__(self, name, tuple(numbers) if per_axis else numbers[0])
        if self.encoders is not None and self.derivative_cutoff_hz is None:
            if self.differentiation == "fft":
                raise InputError(
                    "derivative_cutoff_hz is required with encoders: the learning law must "
                    "differentiate the measured positions off-line"
                )

    @property
    def active(self) -> bool:
        """Whether anything differs from exact sensing."""
        return (
            self.encoders is not None
            or self.force_noise is not None
            or self.derivative_cutoff_hz is not None
            or self.differentiation == "central"
        )

    def rng(self, trial: int) -> np.random.Generator:
        """The reproducible generator of trial ``trial``."""
        return np.random.default_rng([self.seed, trial])

    def derivatives(self, x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(X, Ẋ, Ẍ) estimated off-line from sampled positions x (N, m)."""
        if self.differentiation == "central":
            xd, xdd = central_differences(x, dt)
            return x, xd, xdd
        cutoff = self.derivative_cutoff_hz
        assert cutoff is not None  # checked in __post_init__
        if not isinstance(cutoff, tuple):
            return fft_derivatives(x, dt, cutoff)
        if len(cutoff) != x.shape[1]:
            raise InputError(
                f"derivative_cutoff_hz has {len(cutoff)} values, the task space {x.shape[1]} axes"
            )
        columns = [fft_derivatives(x[:, j], dt, c) for j, c in enumerate(cutoff)]
        return tuple(np.column_stack(parts) for parts in zip(*columns, strict=True))  # type: ignore[return-value]


class OnlineVelocity:
    """The PD loop's velocity estimate: backward difference of measured positions,
    optionally low-passed (first order, cutoff ``cutoff_hz``)."""

    def __init__(self, v0: np.ndarray, q0: np.ndarray, dt: float, cutoff_hz: float | None):
        self.previous = q0.copy()
        self.estimate = v0.copy()
        self.dt = dt
        self.alpha = 1.0 if cutoff_hz is None else 1.0 - np.exp(-2 * np.pi * cutoff_hz * dt)

    def update(self, q_measured: np.ndarray) -> np.ndarray:
        raw = (q_measured - self.previous) / self.dt
        self.previous = q_measured
        self.estimate = self.estimate + self.alpha * (raw - self.estimate)
        return self.estimate

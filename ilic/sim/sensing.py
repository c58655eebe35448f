"""What the simulated controller senses: encoder quantisation, force-sensor noise and the
PD loop's on-line velocity estimate.

Section 5.1: the TT3000's joints are read by incremental encoders (joint 1 prismatic,
0.01044 mm per pulse; joints 2 and 3, 600 and 800 pulses per revolution) and the contact
force by a Lord force sensor. Remark 3: positions and forces are measured on-line; the
velocities and accelerations are computed off-line by the learner, from the log
(:mod:`ilic.laws.measurement`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic._validation import finite_array
from ilic.errors import InputError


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
        object.__setattr__(self, "resolution", check.read_only(res))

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
                got = "neither" if c is None else f"both ({check.shown(c)} and {check.shown(m)})"
                raise InputError(
                    f"joint {j} must have exactly one of counts_per_rev[{j}] and "
                    f"metres_per_count[{j}], got {got}"
                )
            if c is not None:
                resolution.append(2.0 * math.pi / check.positive_entry(c, f"counts_per_rev[{j}]"))
            else:
                resolution.append(check.positive_entry(m, f"metres_per_count[{j}]"))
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
        return self.quantize(positions)

    def quantize(self, positions: np.ndarray) -> np.ndarray:
        """:meth:`measure` without its checks, for a trial loop's own finite state (n,)."""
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
        object.__setattr__(self, "std", check.read_only(std))
        object.__setattr__(self, "bias", check.read_only(bias))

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
    """The controller's sensors; every part is off by default (the readings are then exact).

    - ``encoders``: the PD loop (eq. 7) sees quantised positions, and a velocity from
      their backward difference, low-passed on-line (first order, ``velocity_cutoff_hz``;
      None: raw difference); the log holds the quantised positions. Without encoders the
      loop sees the true state and the log the true q.
    - ``force_noise``: the logged force is F + bias + noise.
    - ``seed``: the force noise of trial k is drawn from ``default_rng([seed, k])``.

    What the learner does after the sensors (off-line derivatives, the contact threshold) is
    :class:`ilic.laws.measurement.Measurement`, not part of the simulated rig.
    """

    encoders: EncoderQuantizer | None = None
    force_noise: ForceSensorNoise | None = None
    velocity_cutoff_hz: float | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        for name, kind in (("encoders", EncoderQuantizer), ("force_noise", ForceSensorNoise)):
            value = getattr(self, name)
            if value is not None:
                check.instance(value, kind, name, f"an ilic.sim.{kind.__name__} or None")
        object.__setattr__(self, "seed", check.integer(self.seed, "seed", 0))
        if self.velocity_cutoff_hz is not None:
            value = check.positive(self.velocity_cutoff_hz, "velocity_cutoff_hz", "Hz")
            object.__setattr__(self, "velocity_cutoff_hz", value)

    @property
    def active(self) -> bool:
        """Whether any reading differs from the true state."""
        return self.encoders is not None or self.force_noise is not None

    def rng(self, trial: int) -> np.random.Generator:
        """The reproducible generator of trial ``trial``."""
        return np.random.default_rng([self.seed, trial])

    def readings(
        self, q: np.ndarray, force: np.ndarray, trial: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q after the encoders (N, n), F after the force sensor (N, m)) of trial ``trial``."""
        q_measured = q.copy() if self.encoders is None else self.encoders.measure(q)
        if self.force_noise is None:
            return q_measured, force.copy()
        return q_measured, self.force_noise.measure(force, self.rng(trial))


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

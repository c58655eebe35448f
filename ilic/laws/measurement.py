"""What the learner makes of a logged trial: the measured trial every law's update reads.

A log holds what a real controller records (:class:`ilic.io.logs.TrialLog`): time, the
joint positions after the encoders, the force after the sensor, the feedforward m_k it
applied and optionally the commanded u. Remark 3: positions and forces are measured on-line,
velocities and accelerations are computed off-line. From a log and what the learner was
built with (the nominal task X = h(q), the target impedance, the reference X_d) the
:class:`Measurement` estimates

- X̂ = h(q̂) on the nominal model's task, and Ẋ̂, Ẍ̂ off-line: the FFT filter
  (:func:`ilic.signals.fft_derivatives`, one cutoff per task axis) or central differences;
- ŵ, the impedance error of eq. 13 (or eq. 44) from X̂, Ẋ̂, Ẍ̂ and the measured F̂: the ŵ_k
  of eq. 46, whatever noise the sensors add;
- with ``filter_force``, F̂ through the same zero-phase low-pass as X̂ (the FFT filter at each
  axis's cutoff), so that every term of ŵ has the same bandwidth and the force sensor's
  broadband noise does not pass into ŵ unfiltered;
- contact: the samples where |F̂| (Euclidean norm over the task axes) exceeds
  ``contact_threshold``. The learner is never told where the surface is.

Nothing here reads a simulator's state: a :class:`MeasuredTrial` is made from a log alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ilic import _validation as check
from ilic.errors import InputError, LogError
from ilic.impedance import ErrorForm, TargetImpedance
from ilic.io.logs import TrialLog
from ilic.laws.surface_identification import SurfaceEstimate
from ilic.signals import central_differences, fft_derivatives
from ilic.sim.setup import SampledReference
from ilic.tasks.base import TaskSpace
from ilic.tasks.joint_space import JointSpace

Differentiation = Literal["fft", "central"]
DIFFERENTIATIONS = ("fft", "central")


@dataclass(frozen=True)
class MeasuredTrial:
    """One trial as the learner sees it, every array estimated from the log.

    Joint space (N, n): ``q`` the measured positions, ``m`` the feedforward m_k applied,
    ``u`` the commanded input (None when the log has none). Task space (N, m): ``x``, ``xd``,
    ``xdd`` the off-line estimates of X, Ẋ, Ẍ; ``force`` the measured F; ``w`` the measured
    impedance error ŵ (eq. 13 or 44). ``contact`` (N,): |F̂| above the threshold.
    ``reference``: the learner's X_d, Ẋ_d, Ẍ_d on the same grid (None when the trial was
    built without one), which a law that tracks X_d reads. ``surface``: what the learner
    identified of the surface from this log (:mod:`ilic.laws.surface_identification`; None
    where no learner did), which the laws that invert the loop in contact read.
    """

    time: np.ndarray
    q: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    force: np.ndarray
    contact: np.ndarray
    w: np.ndarray
    m: np.ndarray
    u: np.ndarray | None = None
    reference: SampledReference | None = None
    surface: SurfaceEstimate | None = None

    @property
    def samples(self) -> int:
        """N, the trial's samples."""
        return int(self.time.shape[0])

    @property
    def dt(self) -> float:
        """Sample period [s] of the log's uniform grid."""
        return float(self.time[1] - self.time[0])

    @property
    def sampling_rate(self) -> float:
        """f_s [Hz]."""
        return 1.0 / self.dt


@dataclass(frozen=True)
class Measurement:
    """How the learner estimates a trial from its log (module docstring).

    ``differentiation``: ``"fft"`` (the paper's off-line FFT filter) or ``"central"``
    (second-order central differences, no filtering). ``cutoff_hz`` [Hz]: the FFT filter's
    cutoff, one for every task axis or a tuple of one per axis (required with ``"fft"``,
    unused with ``"central"``). ``contact_threshold`` [N or N m]: a sample is in contact
    when |F̂| exceeds it; 0 suits an exact force, a noisy sensor needs a few of its
    standard deviations. ``filter_force`` low-passes F̂ like X̂ (FFT differentiation only).
    ``end_window``, ``end_degree``: the FFT filter's end fits, polynomials of ``end_degree``
    over ``end_window / cutoff`` seconds, one for every axis or one per task axis
    (:func:`ilic.signals.fft_derivatives`; docs/fft_derivatives.md).
    """

    cutoff_hz: float | tuple[float, ...] | None = None
    differentiation: Differentiation = "fft"
    contact_threshold: float = 0.0
    filter_force: bool = False
    end_window: float | tuple[float, ...] = 1.5
    end_degree: int | tuple[int, ...] = 4

    def __post_init__(self) -> None:
        if self.differentiation not in DIFFERENTIATIONS:
            raise InputError(
                f"differentiation must be 'fft' or 'central', got {self.differentiation!r}"
            )
        cutoff = self.cutoff_hz
        if cutoff is None:
            if self.differentiation == "fft":
                raise InputError(
                    "cutoff_hz is required with differentiation 'fft' (the FFT filter's "
                    "cutoff [Hz], one for every axis or one per task axis)"
                )
        elif isinstance(cutoff, tuple | list):
            if not cutoff:
                raise InputError("cutoff_hz must give one cutoff per task axis, got ()")
            values = tuple(check.positive(c, f"cutoff_hz[{j}]", "Hz") for j, c in enumerate(cutoff))
            object.__setattr__(self, "cutoff_hz", values)
        else:
            object.__setattr__(self, "cutoff_hz", check.positive(cutoff, "cutoff_hz", "Hz"))
        threshold = check.scalar(self.contact_threshold, "contact_threshold", "N")
        if threshold < 0:
            raise InputError(f"contact_threshold must be >= 0 N, got {threshold}")
        object.__setattr__(self, "contact_threshold", threshold)
        if not isinstance(self.filter_force, bool | np.bool_):
            raise InputError(f"filter_force must be True or False, got {self.filter_force!r}")
        if self.filter_force and self.differentiation != "fft":
            raise InputError("filter_force needs differentiation 'fft' (the filter it shares)")
        window, degree = self.end_window, self.end_degree
        if isinstance(window, tuple | list):
            window = tuple(check.positive(w, f"end_window[{j}]") for j, w in enumerate(window))
        else:
            window = check.positive(window, "end_window")
        if isinstance(degree, tuple | list):
            degree = tuple(check.integer(d, f"end_degree[{j}]", 2, 6) for j, d in enumerate(degree))
        else:
            degree = check.integer(degree, "end_degree", 2, 6)
        object.__setattr__(self, "end_window", window)
        object.__setattr__(self, "end_degree", degree)

    def cutoffs(self, axes: int) -> tuple[float, ...]:
        """The FFT cutoff of each of ``axes`` task axes [Hz]."""
        cutoff = self.cutoff_hz
        if cutoff is None:
            raise InputError("cutoff_hz is not set (differentiation 'central' needs none)")
        if not isinstance(cutoff, tuple):
            return (cutoff,) * axes
        if len(cutoff) != axes:
            raise InputError(f"cutoff_hz has {len(cutoff)} values, the task space {axes} axes")
        return cutoff

    def check_grid(self, axes: int, samples: int, sampling_rate: float) -> None:
        """Raise unless every cutoff lies between one cycle per trial and Nyquist."""
        if self.differentiation != "fft":
            return
        lowest, nyquist = sampling_rate / samples, sampling_rate / 2
        for j, cutoff in enumerate(self.cutoffs(axes)):
            if not lowest * (1 - 1e-12) <= cutoff <= nyquist * (1 + 1e-12):
                where = "" if not isinstance(self.cutoff_hz, tuple) else f"[{j}]"
                raise InputError(
                    f"cutoff_hz{where} must lie between one cycle per trial {lowest:.4g} Hz "
                    f"and the Nyquist frequency {nyquist:g} Hz, got {cutoff}"
                )

    def derivatives(self, x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(X̂, Ẋ̂, Ẍ̂) off-line from sampled positions x (N, m): the FFT filter per axis
        at its cutoff (X̂ filtered too), or central differences (X̂ = x)."""
        if self.differentiation == "central":
            xd, xdd = central_differences(x, dt)
            return x, xd, xdd
        axes = x.shape[1]
        windows = _per_axis(self.end_window, axes, "end_window")
        degrees = _per_axis(self.end_degree, axes, "end_degree")
        settings = list(zip(self.cutoffs(axes), windows, degrees, strict=True))
        if len(set(settings)) == 1:
            return fft_derivatives(x, dt, *settings[0])
        columns = [fft_derivatives(x[:, j], dt, *setting) for j, setting in enumerate(settings)]
        x_f, xd, xdd = (np.column_stack(parts) for parts in zip(*columns, strict=True))
        return x_f, xd, xdd

    def estimate(
        self,
        log: TrialLog,
        task: TaskSpace,
        impedance: TargetImpedance,
        reference: SampledReference,
        *,
        error_form: ErrorForm = "eq13",
        desired_force: np.ndarray | None = None,
    ) -> MeasuredTrial:
        """The measured trial of a log on the learner's grid: X̂ = h(q̂) on the nominal
        ``task``, Ẋ̂ and Ẍ̂ off-line, ŵ against the ``reference`` X_d (eq. 13 or 44), and
        contact from |F̂|. The log's rows must be the reference's samples."""
        n, m = task.robot.nv, task.dim
        if log.q.shape[1] != n or log.force.shape[1] != m:
            raise LogError(
                f"log has {log.q.shape[1]} joints and {log.force.shape[1]} force axes, the "
                f"learner {n} and {m}"
            )
        if log.samples != reference.position.shape[0]:
            raise LogError(
                f"log has {log.samples} samples, the learner's reference "
                f"{reference.position.shape[0]}"
            )
        dt = float(log.time[1] - log.time[0])
        x = positions_along(task, log.q)
        x_f, xd, xdd = self.derivatives(x, dt)
        force = self.derivatives(log.force, dt)[0] if self.filter_force else log.force
        w = impedance.error(
            x_f, xd, xdd, force, reference.position, reference.velocity,
            reference.acceleration, form=error_form, desired_force=desired_force,
        )  # fmt: skip
        contact = np.linalg.norm(force, axis=1) > self.contact_threshold
        return MeasuredTrial(
            log.time, log.q, x_f, xd, xdd, force, contact, w, log.m, log.u, reference
        )

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description (histories, learner states)."""
        cutoff = self.cutoff_hz
        return {
            "differentiation": self.differentiation,
            "cutoff_hz": list(cutoff) if isinstance(cutoff, tuple) else cutoff,
            "contact_threshold": self.contact_threshold,
            "filter_force": self.filter_force,
            "end_window": list(self.end_window) if isinstance(self.end_window, tuple)
            else self.end_window,
            "end_degree": list(self.end_degree) if isinstance(self.end_degree, tuple)
            else self.end_degree,
        }  # fmt: skip

    @classmethod
    def from_description(cls, spec: dict[str, Any]) -> Measurement:
        """The measurement :meth:`describe` wrote."""
        cutoff = spec.get("cutoff_hz")
        return cls(
            tuple(cutoff) if isinstance(cutoff, list) else cutoff,
            spec.get("differentiation", "fft"),
            spec.get("contact_threshold", 0.0),
            bool(spec.get("filter_force", False)),
            _tuple(spec.get("end_window", 1.5)),
            _tuple(spec.get("end_degree", 4)),
        )


def _per_axis(value: Any, axes: int, name: str) -> tuple:
    """One value per task axis from one value or a tuple of them."""
    if not isinstance(value, tuple):
        return (value,) * axes
    if len(value) != axes:
        raise InputError(f"{name} has {len(value)} values, the task space {axes} axes")
    return value


def _tuple(value: Any) -> Any:
    """A JSON list as a tuple (a per-axis setting), anything else as it is."""
    return tuple(value) if isinstance(value, list) else value


def positions_along(task: TaskSpace, q: np.ndarray) -> np.ndarray:
    """X = h(q_i) (eq. 3) at every row of q (N, n), on the task's selected axes."""
    if isinstance(task, JointSpace):
        return np.array(q[:, list(task.axes)], dtype=float)
    return np.stack([task.position(qi) for qi in q])

"""What a simulated trial leaves behind: :class:`TrialRecord`, every signal at every sample —
the plant's true state, and what the controller's sensors measured of it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ilic.errors import InputError

#: Per-sample arrays of a trial, in the order they are saved.
TRIAL_ARRAYS = (
    "q", "v", "a", "x", "xd", "xdd", "force", "u", "m", "w", "w_measured", "contact",
    "q_measured", "force_measured", "applied", "saturated",
)  # fmt: skip
#: The arrays of a record over the joints (N, n) and over the task's axes (N, m).
_JOINT_ARRAYS = ("q", "v", "a", "u", "m", "q_measured", "applied", "saturated")
_TASK_ARRAYS = ("x", "xd", "xdd", "force", "w", "w_measured", "force_measured")
#: Arrays a record made before the plant existed lacks (filled in by TrialRecord).
OPTIONAL_ARRAYS = ("applied", "saturated")

#: The arrays a real controller logs (:meth:`ilic.io.logs.TrialLog.from_record`): the
#: sensors' outputs and the controller's own inputs. Every other array is the plant's true
#: state, or what a learner computed from the log (``w_measured``).
LOGGED_ARRAYS = ("q_measured", "force_measured", "m", "u")


@dataclass(frozen=True)
class TrialRecord:
    """One simulated trial at each sample t_i: the true state and the sensors' readings.

    True state — joint space (N, n): q [rad|m], v = q̇, a = q̈; task space (N, m): x = X,
    xd = Ẋ, xdd = Ẍ, force = F (eq. 6), w (eq. 13 or 44); ``contact`` (N,) True where the
    environment touches.

    What the controller logs: ``q_measured`` (N, n), q after the encoders; ``force_measured``
    (N, m), F after the force sensor (its noise and bias, and Section 4's n_k of eq. 46: ŵ is
    affine in F with unit weight, so noise on F̂ is noise on ŵ); ``m`` (N, n) the feedforward
    applied; ``u`` (N, n) the commanded input of eq. 7. Without sensing the readings equal
    the true q and F.

    ``w_measured`` (N, m) is ŵ, the impedance error the learner computed from the log
    (:class:`ilic.laws.measurement.Measurement`), kept beside the true w for reports; NaN
    in a record no learner has measured yet (a bare :func:`ilic.run_trial`).

    ``applied`` (N, n) is the torque the actuators gave the joints, τ_i = sat(u_{i−d})
    (:mod:`ilic.sim.plant`; u itself on the ideal plant), ``saturated`` (N, n) where u_{i−d}
    exceeded the effort limit (default: u and nowhere).
    """

    time: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    xdd: np.ndarray
    force: np.ndarray
    u: np.ndarray
    m: np.ndarray
    w: np.ndarray
    w_measured: np.ndarray
    contact: np.ndarray
    q_measured: np.ndarray
    force_measured: np.ndarray
    applied: np.ndarray | None = None
    saturated: np.ndarray | None = None

    def __post_init__(self) -> None:
        for name in ("time", *TRIAL_ARRAYS):
            value = getattr(self, name)
            if value is None and name in OPTIONAL_ARRAYS:
                continue
            if isinstance(value, np.ndarray):
                continue
            array = None
            if value is not None and not isinstance(value, str | bytes | dict):
                try:
                    array = np.asarray(value)
                except (TypeError, ValueError):
                    array = None
            if array is None or array.ndim == 0 or array.dtype.kind not in "fiub":
                raise InputError(f"TrialRecord.{name} must be an array of numbers, got "
                                 f"{type(value).__name__} {value!r}"[:200])  # fmt: skip
            object.__setattr__(self, name, array)
        if self.applied is None:
            object.__setattr__(self, "applied", self.u)
        if self.saturated is None:
            object.__setattr__(self, "saturated", np.zeros(np.shape(self.u), dtype=bool))
        self._check_shapes()

    def _check_shapes(self) -> None:
        """time (N,); the joint arrays (N, n) and the task arrays (N, m), each group of one
        width; contact (N,). Checked on every construction (``dataclasses.replace`` too)."""
        if self.time.ndim != 1:
            raise InputError(f"TrialRecord.time must be 1-D (N,), got shape {self.time.shape}")
        samples = self.time.shape[0]
        for group in (_JOINT_ARRAYS, _TASK_ARRAYS):
            width = np.shape(getattr(self, group[0]))[1:]
            for name in group:
                shape = np.shape(getattr(self, name))
                if len(shape) != 2 or shape[0] != samples or shape[1:] != width:
                    wanted = f"({samples}, {width[0]})" if len(width) == 1 else f"({samples}, k)"
                    raise InputError(f"TrialRecord.{name} must have shape {wanted} like "
                                     f"{group[0]}, got {shape}")  # fmt: skip
        if np.shape(self.contact) != (samples,):
            raise InputError(f"TrialRecord.contact must have shape ({samples},), got "
                             f"{np.shape(self.contact)}")  # fmt: skip

    @property
    def samples(self) -> int:
        """N, the trial's samples."""
        return int(self.time.shape[0])

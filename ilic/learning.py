"""The learning law m_{k+1} = m_k + L(q_k) w_k (eq. 16; eq. 46 with noisy w) and ``learn``."""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import ArrayLike
from scipy import signal

from ilic import _validation as check
from ilic.environment import CompliantSurface
from ilic.errors import IlicError, InputError
from ilic.records import Checkpoints, History, TrialRecord
from ilic.setup import Setup
from ilic.simulator import run_trial

GainFunction = Callable[[np.ndarray], ArrayLike]


@dataclass(frozen=True)
class QFilter:
    """Zero-phase low-pass Q-filter on the learning update: a Butterworth filter of
    ``order`` run forwards and backwards (scipy ``sosfiltfilt``, mirror-padded).

    ``cutoff_hz`` [Hz] is one cutoff for every joint, or one per joint where
    ``None`` (or inf) leaves that joint's update unfiltered.
    """

    cutoff_hz: float | tuple[float | None, ...]
    order: int = 4

    def __post_init__(self) -> None:
        per_joint = isinstance(self.cutoff_hz, tuple | list)
        values = self.cutoff_hz if per_joint else (self.cutoff_hz,)
        cutoffs = tuple(
            None if c is None or c == float("inf") else check.positive(c, "cutoff_hz", "Hz")
            for c in values
        )
        object.__setattr__(self, "cutoff_hz", cutoffs if per_joint else cutoffs[0])
        if not isinstance(self.order, int) or self.order < 1:
            raise InputError(f"order must be an integer >= 1, got {self.order!r}")

    def cutoffs(self, joints: int) -> tuple[float | None, ...]:
        """The cutoff of each joint."""
        if not isinstance(self.cutoff_hz, tuple):
            return (self.cutoff_hz,) * joints
        if len(self.cutoff_hz) != joints:
            raise InputError(
                f"cutoff_hz must have one value per joint ({joints}), got {len(self.cutoff_hz)}"
            )
        return self.cutoff_hz

    def apply(self, update: np.ndarray, sampling_rate: float) -> np.ndarray:
        """Filter each column of ``update`` (N, n) along time."""
        nyquist = sampling_rate / 2
        filtered = update.copy()
        for j, cutoff in enumerate(self.cutoffs(update.shape[1])):
            if cutoff is None:
                continue
            if cutoff >= nyquist:
                raise InputError(
                    f"cutoff_hz must be below the Nyquist frequency {nyquist:g} Hz, got {cutoff}"
                )
            sos = signal.butter(self.order, cutoff, fs=sampling_rate, output="sos")
            # Mirror padding: odd padding would pin the end values, where the update is
            # dominated by the direct feedthrough m → q̈ → w that the filter must remove.
            pad = min(update.shape[0] - 1, int(3 * sampling_rate / cutoff))
            filtered[:, j] = signal.sosfiltfilt(sos, update[:, j], padtype="even", padlen=pad)
        return filtered


@dataclass(frozen=True)
class LearningLaw:
    """Eq. 16, m_{k+1}(t) = m_k(t) + L(q_k(t)) w_k(t), with L ∈ R^{n×m}.

    ``gain`` is a constant (n, m) matrix (a vector is a diagonal when n = m) or a
    function q → L(q). ``q_filter`` optionally low-passes the update L w_k (zero phase)
    before it is added.
    """

    gain: np.ndarray | GainFunction
    q_filter: QFilter | None = None

    def gain_at(self, q: np.ndarray, n: int, m: int) -> np.ndarray:
        """L(q), checked to be (n, m) and finite."""
        value = self.gain(q) if callable(self.gain) else self.gain
        array = check.finite_array(value, "learning gain L")
        if array.ndim == 1 and n == m and array.shape == (n,):
            array = np.diag(array)
        if array.shape != (n, m):
            raise InputError(f"learning gain L must be ({n}, {m}), got shape {array.shape}")
        return array

    def gains_along(self, q: np.ndarray, m: int) -> np.ndarray:
        """L(q_i) at every sample, shape (N, n, m). A gain function with an ``along(q)``
        method (e.g. :class:`ilic.gains.ModelBasedGain`) is evaluated at all samples at once."""
        count, n = q.shape
        if not callable(self.gain):
            return np.broadcast_to(self.gain_at(q[0], n, m), (count, n, m))
        along = getattr(self.gain, "along", None)
        if along is None:
            return np.stack([self.gain_at(q[i], n, m) for i in range(count)])
        gains = check.finite_array(along(q), "learning gain L")
        if gains.shape != (count, n, m):
            raise InputError(
                f"learning gain L along q must be ({count}, {n}, {m}), got {gains.shape}"
            )
        return gains

    def step(self, q: np.ndarray, w: np.ndarray, m: np.ndarray, sampling_rate: float) -> np.ndarray:
        """m_{k+1} = m_k + Q[L(q_k) w_k] (eq. 16) from sampled q (N, n), w (N, m), m_k (N, n)."""
        gains = self.gains_along(q, w.shape[1])
        update = np.einsum("inm,im->in", gains, w)
        if self.q_filter is not None:
            update = self.q_filter.apply(update, sampling_rate)
        return m + update

    def update(self, record: TrialRecord, sampling_rate: float) -> np.ndarray:
        """m_{k+1} from a trial's record (uses ``w_measured``, eq. 46 when noisy)."""
        return self.step(record.q, record.w_measured, record.m, sampling_rate)

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for a history's metadata."""
        gain = "function of q" if callable(self.gain) else np.asarray(self.gain).tolist()
        q_filter = None if self.q_filter is None else vars(self.q_filter)
        return {"gain": gain, "q_filter": q_filter}


class UpdateLaw(Protocol):
    """What :func:`learn` needs of a learning law: m_{k+1} from trial k's record."""

    def update(self, record: TrialRecord, sampling_rate: float) -> np.ndarray:
        """m_{k+1} (N, n) from the record of trial k."""
        ...

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for a history's metadata."""
        ...


def warn_on_mismatch(setup: Setup, law: UpdateLaw, where: str = "") -> None:
    """Warn when a law that models its setup (``law.mismatch(setup)``, e.g.
    :class:`ilic.plant_inversion.PlantInversionLaw`) was built for another one."""
    mismatch = getattr(law, "mismatch", None)
    message = mismatch(setup) if mismatch is not None else None
    if message is not None:
        warnings.warn(f"{where}{message}", UserWarning, stacklevel=3)


def setup_metadata(setup: Setup) -> dict[str, Any]:
    """JSON-serialisable description of a setup (for histories and summaries)."""
    robot, settings = setup.robot, setup.settings
    return {
        "robot": robot.name,
        "urdf": str(robot.urdf_path) if robot.urdf_path else None,
        "locked_joints": robot.locked_joints,
        "joint_names": robot.joint_names,
        "task": setup.task.label,
        "axes": list(setup.task.axis_names),
        "units": list(setup.task.units),
        "impedance": {
            "Mm": setup.impedance.inertia.tolist(),
            "Cm": setup.impedance.damping.tolist(),
            "Km": setup.impedance.stiffness.tolist(),
        },
        "Kp": setup.gains.stiffness.tolist(),
        "Kv": setup.gains.damping.tolist(),
        "sampling_rate": settings.sampling_rate,
        "samples": settings.samples,
        "substeps": settings.substeps,
        "error_form": setup.error_form,
        "environment": repr(setup.environment),
        "environment_spec": describe_environment(setup.environment),
    }


def describe_environment(environment: Any) -> dict[str, Any]:
    """JSON-serialisable description of an environment (what a viewer needs to draw it):
    a CompliantSurface's plane and parameters, else just its type."""
    if isinstance(environment, CompliantSurface):
        return {
            "type": "CompliantSurface",
            "normal": environment.normal.tolist(),
            "offset": environment.offset,
            "stiffness": environment.stiffness,
            "damping": environment.damping,
            "mass": environment.mass,
        }
    return {"type": type(environment).__name__}


def new_history(setup: Setup, law: UpdateLaw, ideal: Any | None = None) -> History:
    """An empty history for a setup, with its references (and ideal response if given)."""
    joint, task = setup.joint_samples, setup.task_samples
    reference = {
        "time": setup.settings.time,
        "x_ref": task.position, "xd_ref": task.velocity, "xdd_ref": task.acceleration,
        "q_ref": joint.position, "v_ref": joint.velocity,
    }  # fmt: skip
    if ideal is not None:
        reference.update(x_ideal=ideal.position, xd_ideal=ideal.velocity, force_ideal=ideal.force)
    return History({**setup_metadata(setup), "law": law.describe()}, reference)


def learn(
    setup: Setup,
    law: UpdateLaw,
    trials: int,
    *,
    path: str | os.PathLike | None = None,
    feedforward: ArrayLike | None = None,
    history: History | None = None,
    progress: bool = True,
    trial_runner: Callable[[Setup, np.ndarray, int], TrialRecord] | None = None,
) -> History:
    """Run ``trials`` trials, updating m by eq. 16 after each; m_0 = ``feedforward`` (default 0).

    With ``path`` the history is saved as the run goes (:class:`ilic.records.Checkpoints`:
    after a trial, unless that would spend more than a tenth of the run saving) and on any
    exit, so a failing or interrupted (Ctrl-C) run keeps every finished trial; a trial that
    fails (e.g. diverges) is recorded in ``history.failure`` and its error re-raised after
    saving. ``history`` continues an earlier run from its last trial's update.
    ``trial_runner`` replaces :func:`run_trial` (e.g. to add sensing).
    """
    if not isinstance(trials, int) or trials < 1:
        raise InputError(f"trials must be an integer >= 1, got {trials!r}")
    runner = trial_runner or (lambda s, m, k: run_trial(s, m, trial=k))
    warn_on_mismatch(setup, law)
    if history is None:
        history = new_history(setup, law)
    if len(history):
        m_k = law.update(history.trials[-1], setup.settings.sampling_rate)
    elif feedforward is None:
        m_k = np.zeros((setup.settings.samples, setup.robot.nv))
    else:
        m_k = check.samples(feedforward, setup.settings.samples, setup.robot.nv, "feedforward")
    history.failure = None  # a continuation starts afresh
    start = len(history)
    checkpoints = None if path is None else Checkpoints([path])
    bar = _progress(trials, progress)
    try:
        for k in range(start, start + trials):
            try:
                record = runner(setup, m_k, k)
            except IlicError as e:
                history.failure = f"trial {k}: {e}"
                raise
            history.append(record)
            if checkpoints is not None:
                checkpoints.after_trial([history])
            m_k = law.update(record, setup.settings.sampling_rate)
            if bar is not None:
                bar.set_postfix_str(_postfix(record), refresh=False)
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        if checkpoints is not None:
            checkpoints.final([history])
    return history


def _postfix(record: TrialRecord) -> str:
    sup = np.abs(record.w).max(axis=0)
    return "sup|w| " + " ".join(f"{s:.3g}" for s in sup)


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="trial", desc="learning", leave=True)

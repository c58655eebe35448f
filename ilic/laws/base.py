"""The learning-law family's protocol: m_{k+1} from the measured trial k (eq. 16 and its
variants), and the lead that a known control delay asks of every law."""

from __future__ import annotations

import warnings
from typing import Any, Protocol

import numpy as np

from ilic.errors import InputError
from ilic.laws.measurement import MeasuredTrial
from ilic.sim.setup import Setup


class UpdateLaw(Protocol):
    """What a learner needs of a learning law: m_{k+1} from the measured trial k.

    ``update`` reads only the :class:`~ilic.laws.measurement.MeasuredTrial` (estimated from
    the log: measured q, off-line X̂, Ẋ̂, Ẍ̂, measured F, ŵ, contact from |F̂|, the applied
    m_k) and what the law was built with (the nominal model, gains, target): never a
    simulator's state.
    """

    def update(self, trial: MeasuredTrial) -> np.ndarray:
        """m_{k+1} (N, n) from the measured trial k."""
        ...

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for a history's metadata."""
        ...


def check_delay(delay_samples: object) -> int:
    """A control delay d: a whole number of samples >= 0."""
    if isinstance(delay_samples, bool) or not isinstance(delay_samples, int | np.integer):
        raise InputError(
            f"delay_samples must be a whole number of samples >= 0, got {delay_samples!r}"
        )
    if delay_samples < 0:
        raise InputError(
            f"delay_samples must be a whole number of samples >= 0, got {delay_samples}"
        )
    return int(delay_samples)


def apply_lead(update: np.ndarray, delay_samples: int) -> np.ndarray:
    """The update applied d = ``delay_samples`` samples earlier (the lead of ILC):
    Δm(t_i) ← Δm(t_{i+d}). With a control delay of d samples the m_k(t_i) commanded at t_i
    acts at t_{i+d}, where it left the error w_k(t_{i+d}); the last d samples act after the
    trial ends, and hold the last update (no step of m there: a step at the trial's end would
    grow from trial to trial and cross a torque-rate limit, docs/limits.md)."""
    if delay_samples == 0:
        return update
    if delay_samples >= len(update):
        raise InputError(
            f"delay_samples ({delay_samples}) must be shorter than the trial "
            f"({len(update)} samples)"
        )
    shifted = np.empty_like(update)
    shifted[:-delay_samples] = update[delay_samples:]
    shifted[-delay_samples:] = update[-1]
    return shifted


def loop_differences(setup: Setup, built_for: Any) -> list[str]:
    """What of the loop ``setup`` describes differs from the one a model-based law was built
    for (``built_for`` has ``task``, ``impedance`` and ``gains``): its task, or the names of
    the target impedance's (eq. 9) or PD gains' (eq. 7) matrices that differ."""
    differences = []
    if setup.task.label != built_for.task.label or setup.task.axes != built_for.task.axes:
        differences.append(f"task {setup.task.label} {list(setup.task.axis_names)}")
    pairs = (
        ("M_m", setup.impedance.inertia, built_for.impedance.inertia),
        ("C_m", setup.impedance.damping, built_for.impedance.damping),
        ("K_m", setup.impedance.stiffness, built_for.impedance.stiffness),
        ("K_p", setup.gains.stiffness, built_for.gains.stiffness),
        ("K_v", setup.gains.damping, built_for.gains.damping),
    )
    for name, theirs, ours in pairs:
        if np.shape(theirs) != np.shape(ours) or not np.allclose(theirs, ours):
            differences.append(name)
    return differences


def warn_on_mismatch(setup: Setup, law: UpdateLaw, where: str = "") -> None:
    """Warn when a law that models its setup (``law.mismatch(setup)``, e.g.
    :class:`ilic.laws.plant_inversion.PlantInversionLaw`) was built for another one."""
    mismatch = getattr(law, "mismatch", None)
    message = mismatch(setup) if mismatch is not None else None
    if message is not None:
        warnings.warn(f"{where}{message}", UserWarning, stacklevel=3)


def check_parts(law: object) -> None:
    """Refuse a law's ``task``, ``impedance``, ``gains`` and ``q_filter`` (those it has) of
    the wrong type, naming the field."""
    from ilic import _validation as check
    from ilic.impedance import TargetImpedance
    from ilic.laws.q_filter import QFilter
    from ilic.sim.setup import FeedbackGains
    from ilic.tasks.base import TaskSpace

    for name, kind, expected in (
        ("task", TaskSpace, "an ilic.TaskSpace (e.g. ilic.JointSpace)"),
        ("impedance", TargetImpedance, "an ilic.TargetImpedance"),
        ("gains", FeedbackGains, "an ilic.FeedbackGains"),
    ):
        if hasattr(law, name):
            check.instance(getattr(law, name), kind, name, expected)
    q_filter = getattr(law, "q_filter", None)
    if q_filter is not None:
        check.instance(q_filter, QFilter, "q_filter", "an ilic.QFilter or None")


def check_setup(setup: object) -> None:
    """Refuse a ``setup`` that is not an ilic.Setup (the laws' ``for_setup``)."""
    from ilic import _validation as check
    from ilic.sim.setup import Setup

    check.instance(setup, Setup, "setup", "an ilic.Setup")

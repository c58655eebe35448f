"""Checking gains: eq. 17 and monotonic convergence together, along the reference q_d
before a run or along the recorded q_k of a trial, saying which."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ilic import _validation as check
from ilic.analysis.eq17 import ContractionProfile, check_analysis, eq17_profile
from ilic.analysis.monotonic import MonotonicityReport, monotonic_convergence
from ilic.laws.eq16 import LearningLaw, ModelBasedGain
from ilic.sim.record import TrialRecord
from ilic.sim.setup import Setup


@dataclass(frozen=True)
class GainCheck:
    """Eq. 17 and the monotonic-convergence prediction for one setup and law, with the
    trajectory they were evaluated along (``trajectory``: ``{"along": "reference"}`` for
    q_d, ``{"along": "recorded", ...}`` for a trial's q_k, with where it came from) and
    what the law assumes (``law``)."""

    eq17: ContractionProfile
    monotonic: MonotonicityReport | None  # None without PD gains to linearise with
    trajectory: dict[str, Any] | None = None
    law: dict[str, Any] | None = None

    @property
    def holds(self) -> bool:
        """Whether eq. 17 holds and, where it was run, the monotonic check too."""
        return self.eq17.holds and (self.monotonic is None or self.monotonic.holds)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable report (the ``--json`` output of ``ilic check-gains``)."""
        p = self.eq17
        worst = p.worst
        out: dict[str, Any] = {
            "eq17": {
                "max_p": p.max,
                "holds": p.holds,
                "at_time": float(p.time[worst]),
                "at_q": p.q[worst].tolist(),
                "in_contact": bool(p.contact[worst]),
                "form": "task-space ‖I_m − (M_m + M_E) J R⁻¹ L‖" if p.redundant
                else "‖I_n − L (M_m + M_E) J R⁻¹‖",
                "n_by_n_max": float(p.norm.max()),
            },
            "holds": self.holds,
            "trajectory": self.trajectory or {"along": "reference"},
            "law": self.law,
        }  # fmt: skip
        if p.redundant:
            out["eq17"]["note"] = (
                f"redundant arm (task {p.task_dim} < {p.q.shape[1]} joints): the n×n "
                "matrix of eq. 17 cannot have norm < 1; the task-space contraction governs w, "
                "and guarantees nothing for the null space, which the PD loop must hold"
            )
        mono = self.monotonic
        if mono is None:
            out["monotonic"] = None
        else:
            out["monotonic"] = {
                "worst_factor": mono.worst_factor,
                "holds": mono.holds,
                "at_time": mono.worst_time,
                "at_frequency_hz": mono.worst_frequency_hz,
                "growth_band_hz": mono.bad_band_hz(),
                "slowest_learned_factor": mono.slowest_learned_factor(),
            }
        return out


def check_gains(
    setup: Setup,
    law: LearningLaw,
    *,
    monotonic: bool = True,
    record: TrialRecord | None = None,
    order: float | str = 2,
    source: dict[str, Any] | None = None,
) -> GainCheck:
    """Eq. 17 and, with ``monotonic``, the monotonic-convergence check, along the reference
    q_d or along a recorded trial: eq. 17 at the q_k its controller logged (after the
    encoders), the monotonic check linearised along its recorded state and feedforward.
    ``order`` is eq. 17's induced norm; ``source`` (e.g. ``{"file": ..., "trial": k}``) is
    kept in :attr:`GainCheck.trajectory`."""
    check_analysis(setup, law, needs_law=True)
    check.instance(monotonic, bool, "monotonic", "True or False")
    if record is not None:
        check.instance(record, TrialRecord, "record", "an ilic.TrialRecord or None")
    if source is not None:
        check.instance(source, dict, "source", "a dict or None")
    q = None if record is None else record.q_measured
    profile = eq17_profile(setup, law, q, order=order)
    report = monotonic_convergence(setup, law, record) if monotonic else None
    if record is None:
        trajectory = {"along": "reference", "what": "q_d, the reference", **(source or {})}
    else:
        trajectory = {"along": "recorded", "what": "q_k as logged (after the encoders)",
                      **(source or {})}  # fmt: skip
    return GainCheck(profile, report, trajectory, describe_gain(law))


def describe_gain(law: LearningLaw) -> dict[str, Any]:
    """Which L eq. 17 checks, and what it assumes of the environment."""
    gain = law.gain
    if isinstance(gain, ModelBasedGain):
        return gain.describe()
    if callable(gain):
        return {"kind": "function of q"}
    return {"kind": "constant"}

"""A learner that watches itself: safeguarded ILC (docs/safeguard.md).

Eq. 17 and the monotonic check speak of the nominal model; on a plant that is not the model, or
a surface the learner misidentifies, a law can converge for a few trials and then grow. After
each trial k the learner compares what it measured with the earlier trials:

- trial k **grows** where, on some task axis, its RMS ŵ exceeds ``growth`` times that axis'
  smallest RMS ŵ of the earlier trials. ŵ holds the force error (eq. 13), so a force that
  drifts from F_e raises it; the peak |F̂| is recorded beside it but decides nothing, since
  learning moves it towards F_e from above or below;
- from trial ``start`` on (the first trials of ILC may rise on some axis while the others
  fall), after ``patience`` growing trials in a row it **acts**: the next feedforward is built
  from the best trial so far (the one with the smallest mean over the axes of RMS ŵ relative
  to trial 0's) instead of the last, and every later update is scaled by a learning rate α
  reduced by ``reduction`` (never below ``floor``):

      m_{k+1} = m_b + α (L_b − m_b),  α ← max(α · reduction, floor),

  where m_b is the feedforward trial b ran with and L_b the law's update after it; otherwise
  m_{k+1} = m_k + α (L_k − m_k), the law's own update while α = 1.

Scaling the step scales any law's learning rate (eq. 16's L, the plant inversion's γ, the
norm-optimal step) without knowing its insides. The state it keeps (:class:`SafeguardState`:
α, the growing streak, the best trial and its two feedforwards, each trial's figures) is what a
learner state carries between logged trials, so that a rig learns exactly as a simulated run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ilic import _validation as check
from ilic.errors import InputError

#: The defaults (docs/safeguard.md: why these).
GROWTH = 1.5
PATIENCE = 2
START = 3
REDUCTION = 0.5
FLOOR = 1.0 / 16.0


@dataclass(frozen=True)
class Safeguard:
    """When the learner counts a trial as growing and what it does then (module docstring).
    ``enabled=False`` watches and records but never acts."""

    growth: float = GROWTH
    patience: int = PATIENCE
    reduction: float = REDUCTION
    floor: float = FLOOR
    enabled: bool = True
    start: int = START

    def __post_init__(self) -> None:
        growth = check.scalar(self.growth, "safeguard growth")
        if not growth > 1:
            raise InputError(f"safeguard growth must be > 1 (a factor over the best), got {growth}")
        object.__setattr__(self, "growth", growth)
        object.__setattr__(self, "patience", check.integer(self.patience, "safeguard patience", 1))
        reduction = check.scalar(self.reduction, "safeguard reduction")
        if not 0 < reduction < 1:
            raise InputError(f"safeguard reduction must be in (0, 1), got {reduction}")
        object.__setattr__(self, "reduction", reduction)
        floor = check.scalar(self.floor, "safeguard floor")
        if not 0 < floor <= 1:
            raise InputError(f"safeguard floor must be in (0, 1], got {floor}")
        object.__setattr__(self, "floor", floor)
        if not isinstance(self.enabled, bool | np.bool_):
            raise InputError(f"safeguard enabled must be True or False, got {self.enabled!r}")
        object.__setattr__(self, "start", check.integer(self.start, "safeguard start", 1))

    def step(
        self,
        state: SafeguardState,
        rms: np.ndarray,
        peak_force: float,
        applied: np.ndarray,
        proposed: np.ndarray,
    ) -> tuple[np.ndarray, dict[str, Any] | None]:
        """m_{k+1} after trial k (its RMS ŵ per axis, peak |F̂|, the m_k it ran with, the law's
        m_{k+1}) and what the safeguard did (None: nothing); updates ``state``."""
        rms = np.asarray(rms, dtype=float)
        k = len(state.rms)
        why = self._growing(state, rms) if k >= self.start else None
        state.streak = state.streak + 1 if why else 0
        action = None
        if (
            self.enabled and state.streak >= self.patience and state.best is not None
            and state.best_applied is not None and state.best_proposed is not None
        ):  # fmt: skip
            rate = max(state.rate * self.reduction, self.floor)
            best = state.best
            action = {
                "trial": k,
                "action": f"returned to trial {best}'s feedforward; learning rate "
                f"{state.rate:.3g} -> {rate:.3g}",
                "reason": f"{why} in {state.streak} trials in a row",
                "best": best,
                "rate": rate,
            }
            state.rate = rate
            state.streak = 0
            following = state.best_applied + rate * (state.best_proposed - state.best_applied)
        else:
            following = applied + state.rate * (proposed - applied)
        state.rms.append(rms.tolist())
        state.peaks.append(float(peak_force))
        if state.best is None or state.score(k) <= state.score(state.best):
            state.best = k
            state.best_applied = np.array(applied, dtype=float)
            state.best_proposed = np.array(proposed, dtype=float)
        if action is not None:
            state.actions.append(action)
        return following, action

    def _growing(self, state: SafeguardState, rms: np.ndarray) -> str | None:
        """Why trial k grows (None: it does not): the axis and the factor."""
        if not state.rms:
            return None
        best = np.min(np.array(state.rms), axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(best > 0, rms / best, np.where(rms > 0, np.inf, 1.0))
        worst = int(np.argmax(ratio))
        if ratio[worst] > self.growth:
            return f"RMS ŵ on axis {worst} {ratio[worst]:.3g}x its best"
        return None

    def describe(self) -> dict[str, Any]:
        return {
            "growth": self.growth, "patience": self.patience, "reduction": self.reduction,
            "floor": self.floor, "enabled": bool(self.enabled), "start": self.start,
        }  # fmt: skip

    @classmethod
    def from_description(cls, spec: dict[str, Any] | None) -> Safeguard:
        if not spec:
            return cls()
        return cls(float(spec.get("growth", GROWTH)), int(spec.get("patience", PATIENCE)),
                   float(spec.get("reduction", REDUCTION)), float(spec.get("floor", FLOOR)),
                   bool(spec.get("enabled", True)), int(spec.get("start", START)))  # fmt: skip


@dataclass
class SafeguardState:
    """What the safeguard keeps between trials: the learning rate α, the growing streak, each
    trial's RMS ŵ per axis and peak |F̂|, the best trial with the feedforward it ran with and
    the law's update after it, and the actions taken."""

    rate: float = 1.0
    streak: int = 0
    rms: list[list[float]] = field(default_factory=list)
    peaks: list[float] = field(default_factory=list)
    best: int | None = None
    best_applied: np.ndarray | None = None
    best_proposed: np.ndarray | None = None
    actions: list[dict[str, Any]] = field(default_factory=list)

    def score(self, k: int) -> float:
        """Trial k's mean over the axes of RMS ŵ relative to trial 0's."""
        first = np.array(self.rms[0])
        ratio = np.where(first > 0, np.array(self.rms[k]) / np.where(first > 0, first, 1), 0.0)
        return float(ratio.mean())

    def to_dict(self) -> dict[str, Any]:
        """The JSON part (the two feedforwards are arrays: :meth:`arrays`)."""
        return {"rate": self.rate, "streak": self.streak, "rms": self.rms, "peaks": self.peaks,
                "best": self.best, "actions": self.actions}  # fmt: skip

    def arrays(self) -> dict[str, np.ndarray]:
        if self.best_applied is None or self.best_proposed is None:
            return {}
        return {"safeguard_best_applied": self.best_applied,
                "safeguard_best_proposed": self.best_proposed}  # fmt: skip

    @classmethod
    def from_dict(
        cls, spec: dict[str, Any] | None, arrays: dict[str, np.ndarray]
    ) -> SafeguardState:
        if not spec:
            return cls()
        return cls(
            float(spec.get("rate", 1.0)), int(spec.get("streak", 0)),
            [list(map(float, r)) for r in spec.get("rms", [])],
            [float(p) for p in spec.get("peaks", [])], spec.get("best"),
            arrays.get("safeguard_best_applied"), arrays.get("safeguard_best_proposed"),
            list(spec.get("actions", [])),
        )  # fmt: skip

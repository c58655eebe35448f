"""What a real arm tolerates, declared once (docs/limits.md): the limits the learner keeps and
the predicted trial checks before a feedforward leaves it.

- ``effort``: |u_j| ≤ u_max,j on the commanded torque u = PD + m of eq. 7 [N m or N]:
  ``"urdf"`` (the URDF's ``<limit effort>`` times ``effort_margin``), values per joint, or None;
- ``torque_rate``: |u̇_j| ≤ R_j [N m/s or N/s] (the Franka's torque interface refuses 1000 N m/s
  and more), on the samples' differences (u_{i+1} − u_i) f_s and, on export, at the rig's rate;
- ``contact_force``: the force on the task's translational axes, |F| ≤ F_max [N] (a reflex stop);
- ``joint_margin``: q_j within [lower_j + margin_j, upper_j − margin_j] of the URDF's position
  limits [rad or m];
- ``feedforward_step``: |m_{k+1} − m_k| ≤ s_j per sample and joint [N m or N] (the largest change
  of m one trial may make);
- ``mode``: ``"keep"`` (the learner changes the law's update so that the predicted trial keeps
  every limit: :mod:`ilic.laws.constraints`) or ``"check"`` (it hands the law's update over as
  it is, and refuses it where the predicted trial crosses a limit).

Each is optional (None: no such limit); per-joint values are one number for every joint, one
per joint in the order of q, or a mapping {joint: value}.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ilic import _validation as check
from ilic.errors import InputError
from ilic.robot import RobotModel

PerJoint = float | Sequence[float] | np.ndarray | Mapping[str, float]
#: What the learner does with a law's update whose predicted trial crosses a limit.
MODES = ("keep", "check")


@dataclass(frozen=True)
class Limits:
    """The limits a learner keeps (module docstring)."""

    effort: PerJoint | str | None = None
    effort_margin: float = 1.0
    torque_rate: PerJoint | None = None
    contact_force: float | None = None
    joint_margin: PerJoint | None = None
    feedforward_step: PerJoint | None = None
    mode: str = "keep"

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise InputError(f"limits.mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if isinstance(self.effort, str):
            if self.effort != "urdf":
                raise InputError(f"limits.effort must be 'urdf', per-joint values or None, got "
                                 f"{self.effort!r}")  # fmt: skip
        elif self.effort is not None:
            object.__setattr__(self, "effort", _positive(self.effort, "limits.effort"))
        margin = check.scalar(self.effort_margin, "limits.effort_margin")
        if not 0 < margin <= 1:
            raise InputError(
                f"limits.effort_margin must be in (0, 1] (a share of the URDF's effort), got "
                f"{margin:g}"
            )
        object.__setattr__(self, "effort_margin", margin)
        for name in ("torque_rate", "feedforward_step"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _positive(value, f"limits.{name}"))
        if self.joint_margin is not None:
            object.__setattr__(self, "joint_margin",
                               _non_negative(self.joint_margin, "limits.joint_margin"))  # fmt: skip
        if self.contact_force is not None:
            force = check.scalar(self.contact_force, "limits.contact_force", "N")
            if not force > 0:
                raise InputError(f"limits.contact_force must be > 0 N, got {force:g}")
            object.__setattr__(self, "contact_force", force)

    def check_target_force(self, peak: float) -> None:
        """Refuse a force limit below the target's peak force F_e [N] (eqs. 21–22): learning
        that converges would have to cross it."""
        if self.contact_force is not None and self.contact_force < peak:
            raise InputError(
                f"limits.contact_force {self.contact_force:g} N is below the peak force the "
                f"target impedance asks for, F_e = {peak:.4g} N (eqs. 21–22): learning would "
                "have to cross it"
            )

    @property
    def active(self) -> bool:
        """Whether any limit is declared."""
        return any(getattr(self, name) is not None for name in
                   ("effort", "torque_rate", "contact_force", "joint_margin",
                    "feedforward_step"))  # fmt: skip

    def resolve(self, robot: RobotModel) -> ResolvedLimits:
        """The limits on a robot: per-joint arrays (inf: no limit), the URDF's filled in."""
        n = robot.nv
        inf = np.full(n, np.inf)
        if isinstance(self.effort, str):
            effort = np.where(robot.effort_limits > 0, robot.effort_limits, np.inf)
            effort = effort * self.effort_margin
        else:
            effort = _per_joint(self.effort, robot, "effort", inf) * self.effort_margin
        margin = _per_joint(self.joint_margin, robot, "joint_margin", np.full(n, np.nan))
        lower = np.where(np.isnan(margin), -np.inf, robot.lower_limits + np.nan_to_num(margin))
        upper = np.where(np.isnan(margin), np.inf, robot.upper_limits - np.nan_to_num(margin))
        bad = np.flatnonzero(lower >= upper)
        if bad.size:
            j = int(bad[0])
            raise InputError(
                f"limits.joint_margin of {robot.joint_names[j]} ({margin[j]:g}) leaves nothing "
                f"of its range [{robot.lower_limits[j]:g}, {robot.upper_limits[j]:g}]"
            )
        return ResolvedLimits(
            tuple(robot.joint_names), effort,
            _per_joint(self.torque_rate, robot, "torque_rate", inf),
            np.inf if self.contact_force is None else float(self.contact_force),
            lower, upper, _per_joint(self.feedforward_step, robot, "feedforward_step", inf),
        )  # fmt: skip

    def describe(self) -> dict[str, Any]:
        def plain(value: Any) -> Any:
            if isinstance(value, np.ndarray):
                return value.tolist()
            return dict(value) if isinstance(value, Mapping) else value

        return {
            "effort": plain(self.effort), "effort_margin": self.effort_margin,
            "torque_rate": plain(self.torque_rate), "contact_force": self.contact_force,
            "joint_margin": plain(self.joint_margin),
            "feedforward_step": plain(self.feedforward_step), "mode": self.mode,
        }  # fmt: skip

    @classmethod
    def from_description(cls, spec: dict[str, Any] | None) -> Limits | None:
        if not spec:
            return None
        return cls(**{key: spec.get(key) for key in (
            "effort", "torque_rate", "contact_force", "joint_margin", "feedforward_step")},
            effort_margin=float(spec.get("effort_margin", 1.0)),
            mode=str(spec.get("mode", "keep")))  # fmt: skip


@dataclass(frozen=True)
class ResolvedLimits:
    """:class:`Limits` on a robot, per joint (inf or -inf: none): effort u_max, torque rate R,
    the position range [lower, upper] kept, the feedforward's step s; the contact force F_max."""

    joints: tuple[str, ...]
    effort: np.ndarray
    torque_rate: np.ndarray
    contact_force: float
    lower: np.ndarray
    upper: np.ndarray
    feedforward_step: np.ndarray

    def describe(self) -> dict[str, Any]:
        def finite(values: np.ndarray) -> list[float | None]:
            return [float(v) if np.isfinite(v) else None for v in values]

        return {
            "joints": list(self.joints), "effort": finite(self.effort),
            "torque_rate": finite(self.torque_rate),
            "contact_force": self.contact_force if np.isfinite(self.contact_force) else None,
            "lower": finite(self.lower), "upper": finite(self.upper),
            "feedforward_step": finite(self.feedforward_step),
        }  # fmt: skip


def _positive(value: Any, name: str) -> Any:
    """A positive number, vector, or mapping of positive numbers."""
    return _checked(value, name, strictly=True)


def _non_negative(value: Any, name: str) -> Any:
    return _checked(value, name, strictly=False)


def _checked(value: Any, name: str, strictly: bool) -> Any:
    if isinstance(value, Mapping):
        checked = {}
        for joint, number in value.items():
            checked[joint] = _number(number, f"{name}[{joint!r}]", strictly)
        return checked
    array = check.finite_array(value, name)
    for index, number in np.ndenumerate(np.atleast_1d(array)):
        _number(float(number), f"{name}[{index[0]}]" if array.ndim else name, strictly)
    return array if array.ndim else float(array)


def _number(number: Any, name: str, strictly: bool) -> float:
    value = check.scalar(number, name)
    if strictly and not value > 0:
        raise InputError(f"{name} must be > 0, got {value:g}")
    if not strictly and value < 0:
        raise InputError(f"{name} must be >= 0, got {value:g}")
    return value


def _per_joint(value: Any, robot: RobotModel, name: str, default: np.ndarray) -> np.ndarray:
    n = robot.nv
    if value is None:
        return default.copy()
    if isinstance(value, Mapping):
        out = default.copy()
        for joint, number in value.items():
            if joint not in robot.joint_names:
                raise InputError(
                    f"limits.{name} names joint {joint!r}, which robot {robot.name!r} does not "
                    f"have; joints: {', '.join(robot.joint_names)}"
                )
            out[robot.joint_names.index(joint)] = number
        return out
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        return np.full(n, float(array))
    if array.shape != (n,):
        raise InputError(f"limits.{name} must have one value per joint ({n}), got {array.size}")
    return array.copy()

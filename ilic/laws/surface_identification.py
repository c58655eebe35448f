"""What the learner identifies of the surface from each log: K̂_E = k n nᵀ, the stiffness the
plant-inversion and norm-optimal laws put in the loop they invert (docs/surface_identification.md).

The surface is not given (eq. 6 is unknown to the learner); the log holds the measured force
F̂ and the off-line X̂, Ẋ̂ on the contact samples. The identification respects units and
friction:

- the normal n is declared (the experiment's surface, ``--contact-normal``) or estimated among
  the task's **translational** axes only (unit m, force in N): a normal never mixes N with
  N m, nor a penetration m with rad. On those axes it is the principal direction of F̂ with,
  on the samples that slide, the component of F̂ along the sliding velocity removed, since
  Coulomb friction drags along the sliding and tilts F̂ from n by up to atan μ; the normal is
  re-estimated with the new sliding directions until it settles;
- k is the least-squares slope of F_n = n·F̂ on the penetration d = −n·X̂ with its rate as a
  second regressor (a damped surface), F_n ≈ f₀ + k d + c ḋ: the tangential force is friction,
  not stiffness, and sliding along the surface moves neither F_n nor d;
- it refuses to identify where the fit is ill-posed: fewer than ``min_samples`` contact
  samples, no spread of d, k ≤ 0, or a slope whose standard error exceeds
  ``max_relative_error`` of it. Then it keeps the last good estimate (``"kept"``), or the
  prior (``"prior"``), or, with neither, no surface (``"none"``), and says why.

μ̂, the friction the normal force drags along, is the least-squares slope of the resisting
tangential force on F_n over the sliding samples (on a task with at least two translational
axes; zero otherwise). Every estimate says where it came from, how many samples it used and
how well the fit holds (:class:`SurfaceEstimate`), and the learner records it per trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ilic import _validation as check
from ilic.errors import InputError
from ilic.tasks.base import TaskSpace

Mode = Literal["estimate", "fixed", "none"]
MODES = ("estimate", "fixed", "none")
#: Where an estimate came from.
SOURCES = ("identified", "fixed", "kept", "prior", "none")
#: The fewest contact samples the fit takes.
MIN_SAMPLES = 20
#: A slope whose standard error exceeds this share of it is not identified.
MAX_RELATIVE_ERROR = 0.1
#: Tangential speed [m/s] above which a contact sample counts as sliding.
SLIDING_SPEED = 0.01
#: A direction the contact points spread along by more than this share of the largest spread
#: lies in the surface (the arm sliding on it).
SPREAD_SHARE = 0.2
#: The normal's re-estimation with the sliding directions: at most this many rounds, until it
#: turns by less than this [rad].
NORMAL_ROUNDS = 8
NORMAL_TOLERANCE = 1e-6


@dataclass(frozen=True)
class SurfaceEstimate:
    """K̂_E = k n nᵀ as the learner has it for one trial.

    ``stiffness`` k [N/m] along ``normal`` n (task coordinates, unit, pointing into free
    space: the surface pushes along +n); ``damping`` ĉ [N s/m] and ``friction`` μ̂ [-] the
    fit's other coefficients (0 where not fitted); ``offset`` the task coordinate n·X where the
    fitted force reaches zero (None where not fitted); ``source``: ``"identified"`` from this
    trial, ``"fixed"`` (given), ``"kept"`` (the last good estimate, this trial's fit refused),
    ``"prior"``, ``"none"``; ``samples`` the contact samples used, ``residual`` the fit's RMS
    residual over the RMS of F_n (None where not fitted); ``note`` why it is not this trial's
    fit, where it is not."""

    stiffness: float
    normal: np.ndarray
    source: str
    samples: int = 0
    residual: float | None = None
    damping: float = 0.0
    friction: float = 0.0
    offset: float | None = None
    note: str = ""

    def matrix(self) -> np.ndarray:
        """K̂_E = k n nᵀ (m, m)."""
        return self.stiffness * np.outer(self.normal, self.normal)

    def to_dict(self) -> dict[str, Any]:
        return {
            "stiffness": self.stiffness, "normal": self.normal.tolist(), "source": self.source,
            "samples": self.samples, "residual": self.residual, "damping": self.damping,
            "friction": self.friction, "offset": self.offset, "note": self.note,
        }  # fmt: skip

    @classmethod
    def from_dict(cls, spec: dict[str, Any]) -> SurfaceEstimate:
        return cls(
            float(spec["stiffness"]), np.asarray(spec["normal"], dtype=float),
            str(spec["source"]), int(spec.get("samples", 0)), spec.get("residual"),
            float(spec.get("damping", 0.0)), float(spec.get("friction", 0.0)),
            spec.get("offset"), str(spec.get("note", "")),
        )  # fmt: skip

    @property
    def good(self) -> bool:
        """Whether it is a stiffness to keep: identified or fixed, k > 0."""
        return self.source in ("identified", "fixed") and self.stiffness > 0

    def summary(self, units: str = "N/m") -> str:
        """One line: k, the normal, where it came from."""
        normal = ", ".join(f"{c:.3g}" for c in self.normal)
        if self.source == "none":
            return f"no surface ({self.note})" if self.note else "no surface"
        text = f"k {self.stiffness:.4g} {units} along ({normal}), {self.source}"
        if self.source == "identified":
            text += f" from {self.samples} samples, residual {100 * (self.residual or 0):.2g} %"
        if self.note:
            text += f" ({self.note})"
        return text


@dataclass(frozen=True)
class SurfaceIdentification:
    """How the learner identifies the surface from each log (module docstring).

    ``mode``: ``"estimate"`` (identify k, and n unless declared), ``"fixed"`` (k =
    ``stiffness`` along ``normal``, nothing identified) or ``"none"`` (no surface in the
    learner's model). ``stiffness`` [N/m] is the fixed value, or the prior an estimate falls
    back on; ``normal`` (task coordinates, any length > 0) the declared normal (None:
    estimated, or for ``"fixed"``, the force's direction on the translational axes);
    ``offset`` where the prior surface lies along it (n·X = offset; None: not known), which a
    prediction of the first trial needs (:mod:`ilic.laws.prediction`)."""

    mode: Mode = "estimate"
    stiffness: float | None = None
    normal: np.ndarray | None = field(default=None)
    min_samples: int = MIN_SAMPLES
    max_relative_error: float = MAX_RELATIVE_ERROR
    sliding_speed: float = SLIDING_SPEED
    offset: float | None = None

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise InputError(
                f"contact stiffness must be a stiffness [N/m], 'estimate' or 'none', got "
                f"{self.mode!r}"
            )
        if self.stiffness is not None:
            value = check.scalar(self.stiffness, "contact stiffness", "N/m")
            if not value > 0:
                raise InputError(f"contact stiffness must be > 0 N/m, got {value:g}")
            object.__setattr__(self, "stiffness", value)
        if self.mode == "fixed" and self.stiffness is None:
            raise InputError("a fixed contact stiffness needs its value [N/m]")
        if self.offset is not None:
            object.__setattr__(self, "offset", check.scalar(self.offset, "contact offset"))
        if self.normal is not None:
            normal = check.finite_array(self.normal, "contact normal")
            length = float(np.linalg.norm(normal)) if normal.ndim == 1 else 0.0
            if normal.ndim != 1 or not length > 0:
                raise InputError(
                    f"contact normal must be a vector of non-zero length, got {normal.tolist()}"
                )
            object.__setattr__(self, "normal", normal / length)
        object.__setattr__(self, "min_samples", check.integer(self.min_samples, "min_samples", 3))
        error = check.positive(self.max_relative_error, "max_relative_error")
        object.__setattr__(self, "max_relative_error", error)
        speed = check.positive(self.sliding_speed, "sliding_speed", "m/s")
        object.__setattr__(self, "sliding_speed", speed)

    def check_task(self, task: TaskSpace) -> None:
        """The declared normal fits the task: one entry per axis, on translational axes."""
        if self.normal is None:
            return
        if self.normal.shape != (task.dim,):
            raise InputError(
                f"contact normal has {self.normal.size} entries, the task {task.dim} axes "
                f"({', '.join(task.axis_names)})"
            )
        off = [task.axis_names[j] for j in np.flatnonzero(self.normal)
               if task.units[j] != "m"]  # fmt: skip
        if off:
            raise InputError(
                f"contact normal has components on {', '.join(off)}, which are not "
                "translations [m]: a surface's normal is a direction in space"
            )

    def prior(self, task: TaskSpace) -> SurfaceEstimate | None:
        """The estimate before any trial: the given stiffness along the declared normal."""
        if self.mode == "none" or self.stiffness is None or self.normal is None:
            return None
        source = "fixed" if self.mode == "fixed" else "prior"
        return SurfaceEstimate(self.stiffness, self.normal.copy(), source, offset=self.offset)

    def identify(
        self,
        task: TaskSpace,
        x: np.ndarray,
        xd: np.ndarray,
        force: np.ndarray,
        contact: np.ndarray,
        previous: SurfaceEstimate | None = None,
    ) -> SurfaceEstimate:
        """The estimate for one trial from the learner's X̂, Ẋ̂ (N, m), F̂ (N, m) and contact
        (N,), and the estimate it had before (``previous``): module docstring."""
        m = task.dim
        zero = np.zeros(m)
        if self.mode == "none":
            return SurfaceEstimate(0.0, zero, "none", note="identification off")
        rows = np.asarray(contact, dtype=bool)
        translational = [j for j, unit in enumerate(task.units) if unit == "m"]
        if self.mode == "fixed":
            normal = self.normal
            if normal is None:
                normal = _force_direction(force[rows], translational, m)
            return SurfaceEstimate(
                float(self.stiffness), zero if normal is None else normal, "fixed",
                int(rows.sum()),
            )  # fmt: skip
        if rows.sum() < self.min_samples:
            return self._fallback(
                task, previous, f"{int(rows.sum())} contact samples, fewer than "
                f"{self.min_samples}",
            )  # fmt: skip
        if not translational and self.normal is None:
            return self._fallback(task, previous, "no translational axis to find a normal on")
        normal = self.normal
        if normal is None:
            normal = _normal(x[rows], xd[rows], force[rows], translational, m, self.sliding_speed)
            if normal is None:
                return self._fallback(task, previous, "no force on the translational axes")
        along = force[rows] @ normal
        if along.mean() < 0:  # n points into free space: the surface pushes along +n
            normal, along = -normal, -along
        depth, rate = -(x[rows] @ normal), -(xd[rows] @ normal)
        # the positions along the surface absorb a normal tilted by a fraction of a degree,
        # which a long slide would otherwise read as penetration
        spread = _spread_directions(x[rows][:, translational], normal[translational])
        along_surface = x[rows][:, translational] @ spread.T
        fit = _fit(along, depth, rate, along_surface)
        if isinstance(fit, str):
            return self._fallback(task, previous, fit)
        stiffness, damping, intercept, error, residual = fit
        if not stiffness > 0:
            return self._fallback(task, previous, f"a fitted stiffness of {stiffness:.3g}")
        if error > self.max_relative_error * stiffness:
            return self._fallback(
                task, previous, f"an ill-posed fit: k {stiffness:.3g} ± {error:.2g}",
            )  # fmt: skip
        offset = intercept / stiffness  # F_n = f₀ + k d vanishes at d = −n·X = −f₀/k
        friction = _friction(xd[rows], force[rows], normal, translational, self.sliding_speed)
        return SurfaceEstimate(
            stiffness, normal, "identified", int(rows.sum()), residual, damping, friction,
            float(offset),
        )  # fmt: skip

    def _fallback(
        self, task: TaskSpace, previous: SurfaceEstimate | None, why: str
    ) -> SurfaceEstimate:
        """The last good estimate, else the prior, else none, saying why."""
        if (
            previous is not None
            and previous.source in ("identified", "kept", "prior")
            and (previous.stiffness > 0)
        ):
            return SurfaceEstimate(previous.stiffness, previous.normal, "kept", 0, None,
                                   previous.damping, previous.friction, previous.offset,
                                   f"not identified: {why}")  # fmt: skip
        prior = self.prior(task)
        if prior is not None:
            return SurfaceEstimate(prior.stiffness, prior.normal, "prior",
                                   note=f"not identified: {why}")  # fmt: skip
        return SurfaceEstimate(0.0, np.zeros(task.dim), "none", note=f"not identified: {why}")

    def describe(self) -> dict[str, Any]:
        return {
            "mode": self.mode, "stiffness": self.stiffness,
            "normal": None if self.normal is None else self.normal.tolist(),
            "min_samples": self.min_samples, "max_relative_error": self.max_relative_error,
            "sliding_speed": self.sliding_speed, "offset": self.offset,
        }  # fmt: skip

    @classmethod
    def from_description(cls, spec: dict[str, Any] | None) -> SurfaceIdentification:
        if not spec:
            return cls()
        normal = spec.get("normal")
        return cls(
            spec.get("mode", "estimate"), spec.get("stiffness"),
            None if normal is None else np.asarray(normal, dtype=float),
            int(spec.get("min_samples", MIN_SAMPLES)),
            float(spec.get("max_relative_error", MAX_RELATIVE_ERROR)),
            float(spec.get("sliding_speed", SLIDING_SPEED)), spec.get("offset"),
        )  # fmt: skip

    @classmethod
    def from_option(
        cls, text: str | float | None, normal: np.ndarray | None = None
    ) -> SurfaceIdentification:
        """From ``--contact-stiffness`` (a number [N/m], ``"estimate"`` or ``"none"``; None:
        estimate) and ``--contact-normal``."""
        if text is None or (isinstance(text, str) and text == "estimate"):
            return cls("estimate", None, normal)
        if isinstance(text, str) and text == "none":
            return cls("none")
        try:
            value = float(text)
        except (TypeError, ValueError):
            raise InputError(
                f"contact stiffness must be a stiffness [N/m], 'estimate' or 'none', got {text!r}"
            ) from None
        if not math.isfinite(value) or value <= 0:
            raise InputError(f"contact stiffness must be > 0 N/m, got {text!r}")
        return cls("fixed", value, normal)


def _force_direction(force: np.ndarray, axes: list[int], m: int) -> np.ndarray | None:
    """The principal direction of F̂ on ``axes`` (zero on the others), or None."""
    if not axes or len(force) == 0:
        return None
    part = force[:, axes]
    if not np.any(part):
        return None
    direction = np.linalg.svd(part, full_matrices=False)[2][0]
    if part.sum(axis=0) @ direction < 0:
        direction = -direction
    normal = np.zeros(m)
    normal[axes] = direction
    return normal


def _normal(
    x: np.ndarray, xd: np.ndarray, force: np.ndarray, axes: list[int], m: int, sliding: float
) -> np.ndarray | None:
    """n on the translational ``axes``: F̂'s principal direction with, on the samples sliding
    faster than ``sliding``, the component along the sliding removed, and then the directions
    the contact points spread along removed (module docstring)."""
    normal = _force_direction(force, axes, m)
    if normal is None or len(axes) == 1:
        return normal
    f, v = force[:, axes], xd[:, axes]
    n = normal[axes]
    for _ in range(NORMAL_ROUNDS):
        tangential = v - np.outer(v @ n, n)
        speed = np.linalg.norm(tangential, axis=1)
        moving = speed > sliding
        cleaned = f.copy()
        if moving.any():
            direction = tangential[moving] / speed[moving, None]
            cleaned[moving] -= np.sum(f[moving] * direction, axis=1)[:, None] * direction
        new = np.linalg.svd(cleaned, full_matrices=False)[2][0]
        if new @ n < 0:
            new = -new
        spread = _spread_directions(x[:, axes], new)
        if len(spread):
            projected = new - spread.T @ (spread @ new)
            new = projected / np.linalg.norm(projected)
        turned = float(np.arccos(np.clip(new @ n, -1.0, 1.0)))
        n = new
        if turned < NORMAL_TOLERANCE:
            break
    normal = np.zeros(m)
    normal[axes] = n
    return normal


def _spread_directions(x: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """The directions (rows) the contact points spread along, which lie in the surface: the
    principal directions of X̂ with a spread above :data:`SPREAD_SHARE` of the largest and
    more than 60° from the normal (pressing moves the points along the normal itself)."""
    centred = x - x.mean(axis=0)
    _, spread, directions = np.linalg.svd(centred, full_matrices=False)
    if spread.size == 0 or not spread[0] > 0:
        return np.zeros((0, x.shape[1]))
    keep = (spread > SPREAD_SHARE * spread[0]) & (np.abs(directions @ normal) < 0.5)
    return directions[keep][: x.shape[1] - 1]


def _fit(
    along: np.ndarray, depth: np.ndarray, rate: np.ndarray, along_surface: np.ndarray
) -> tuple[float, float, float, float, float] | str:
    """F_n ≈ f₀ + k d + c ḋ + β·s by least squares (s the positions along the surface):
    (k, c, f₀, the standard error of k, the relative RMS residual), or why it cannot be
    fitted."""
    spread = depth.std()
    if not spread > 0:
        return "no spread of the penetration in contact"
    count = len(depth)
    design = np.column_stack([np.ones(count), depth, rate, along_surface - along_surface.mean(0)])
    solution, _, rank, _ = np.linalg.lstsq(design, along, rcond=None)
    if rank < design.shape[1]:  # the rate does not vary apart from the depth: fit k alone
        design = np.column_stack([np.ones(count), depth])
        solution, _, rank, _ = np.linalg.lstsq(design, along, rcond=None)
        solution = np.append(solution, 0.0)
        if rank < 2:
            return "an ill-posed fit"
    width = design.shape[1]
    residual = along - design @ solution[:width]
    dof = max(count - width, 1)
    variance = float(residual @ residual) / dof
    try:
        covariance = variance * np.linalg.inv(design.T @ design)
    except np.linalg.LinAlgError:
        return "an ill-posed fit"
    error = float(np.sqrt(max(covariance[1, 1], 0.0)))
    scale = float(np.sqrt(np.mean(along**2)))
    relative = float(np.sqrt(np.mean(residual**2)) / scale) if scale > 0 else 0.0
    return float(solution[1]), float(solution[2]), float(solution[0]), error, relative


def _friction(
    xd: np.ndarray, force: np.ndarray, normal: np.ndarray, axes: list[int], sliding: float
) -> float:
    """μ̂ >= 0: the least-squares slope of the resisting tangential force on F_n over the
    samples sliding faster than ``sliding`` (0 with fewer than 3, or under two translational
    axes)."""
    if len(axes) < 2:
        return 0.0
    f, v, n = force[:, axes], xd[:, axes], normal[axes]
    normal_force = f @ n
    tangential = v - np.outer(v @ n, n)
    speed = np.linalg.norm(tangential, axis=1)
    moving = (speed > sliding) & (normal_force > 0)
    if moving.sum() < 3:
        return 0.0
    direction = tangential[moving] / speed[moving, None]
    resisting = -np.sum(f[moving] * direction, axis=1)
    value = float(resisting @ normal_force[moving] / (normal_force[moving] @ normal_force[moving]))
    return max(value, 0.0)

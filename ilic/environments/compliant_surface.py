"""A compliant unilateral plane: it pushes, never pulls (eq. 6 with k_E a spring-damper),
with optional Hunt–Crossley contact and tangential Coulomb friction (docs/plant.md)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ilic import _validation as check
from ilic.environments.base import Environment
from ilic.errors import InputError


@dataclass(frozen=True)
class CompliantSurface(Environment):
    """A compliant unilateral plane n·X = offset in task coordinates.

    The free side is n·X > offset; the penetration is d = offset − n·X, its rate
    ḋ = −n·Ẋ. In contact (d > 0) the surface pushes along n with the normal force

    - Kelvin–Voigt (default): F_n = max(0, k dᵖ + c ḋ), with p = ``exponent`` (1: the
      linear spring-damper; 1.5: a Hertz sphere on a plane), k [N/mᵖ], c [N s/m];
    - Hunt–Crossley (``hunt_crossley=True``): F_n = max(0, k dᵖ + c dᵖ ḋ), c [N s/m^(p+1)];
      the damping grows with the penetration, so F_n is continuous at impact (zero at
      d = 0) where the Kelvin–Voigt force jumps to c ḋ.

    It never pulls (F_n ≥ 0). With ``friction`` μ > 0 it also opposes sliding: the
    tangential velocity is Ẋ_t = T Ẋ, T = D − n nᵀ the projector onto the plane's tangent
    within the axes ``friction_axes`` (D selects them; default all axes), and

        F_t = −μ F_n tanh(|Ẋ_t| / v_s) Ẋ_t / |Ẋ_t|,   v_s = ``friction_speed``,

    Coulomb's law smoothed near zero sliding speed (76 % of μ F_n at |Ẋ_t| = v_s, 99.5 % at
    3 v_s; below v_s it acts as a viscous drag of slope μ F_n / v_s, so it does not stick).
    The environment force is k_E = F_n n + F_t. Optionally the surface moves with the end
    effector with inertia M_E = m_E n nᵀ while in contact. ``normal`` is normalised.
    """

    normal: np.ndarray  # n, unit, pointing from the surface into free space
    offset: float  # [m or rad] position of the plane along n
    stiffness: float  # k [N/mᵖ or N m/radᵖ]
    damping: float = 0.0  # c [N s/m] (Kelvin–Voigt) or [N s/m^(p+1)] (Hunt–Crossley)
    mass: float = 0.0  # m_E [kg or kg m²], environment inertia while in contact
    exponent: float = 1.0  # p [-], >= 1
    hunt_crossley: bool = False  # damping scaled by dᵖ
    friction: float = 0.0  # μ [-], tangential Coulomb coefficient
    friction_speed: float = 1e-3  # v_s [m/s or rad/s], the smoothing speed
    friction_axes: tuple[int, ...] | None = None  # axes of the tangent (None: all)

    def __post_init__(self) -> None:
        normal = check.finite_array(self.normal, "normal")
        if normal.ndim != 1 or not np.linalg.norm(normal) > 0:
            raise InputError(f"normal must be a non-zero vector, got {normal.tolist()}")
        object.__setattr__(self, "normal", normal / np.linalg.norm(normal))
        object.__setattr__(self, "offset", check.scalar(self.offset, "offset"))
        for field in ("stiffness", "damping", "mass", "friction"):
            object.__setattr__(self, field, check.non_negative(getattr(self, field), field))
        if self.stiffness == 0:
            raise InputError("stiffness must be > 0, got 0.0")
        exponent = check.scalar(self.exponent, "exponent")
        if exponent < 1.0:
            raise InputError(f"exponent must be >= 1, got {exponent}")
        object.__setattr__(self, "exponent", exponent)
        if not isinstance(self.hunt_crossley, bool | np.bool_):
            raise InputError(f"hunt_crossley must be True or False, got {self.hunt_crossley!r}")
        object.__setattr__(self, "hunt_crossley", bool(self.hunt_crossley))
        speed = check.positive(self.friction_speed, "friction_speed", "m/s or rad/s")
        object.__setattr__(self, "friction_speed", speed)
        object.__setattr__(self, "friction_axes", self._checked_axes())

    def _checked_axes(self) -> tuple[int, ...] | None:
        if self.friction_axes is None:
            return None
        axes = self.friction_axes
        dim = self.dim
        if isinstance(axes, int | np.integer) or not isinstance(axes, Sequence):
            raise InputError(f"friction_axes must be a sequence of axis indices, got {axes!r}")
        chosen = []
        for axis in axes:
            if isinstance(axis, bool) or not isinstance(axis, int | np.integer):
                raise InputError(f"friction_axes must hold axis indices, got {axis!r}")
            if not 0 <= int(axis) < dim:
                raise InputError(f"friction_axes entries must be in 0..{dim - 1}, got {axis}")
            chosen.append(int(axis))
        if len(set(chosen)) != len(chosen):
            raise InputError(f"friction_axes must not repeat an axis, got {list(axes)}")
        outside = [j for j in np.flatnonzero(self.normal) if int(j) not in chosen]
        if outside:
            raise InputError(
                f"friction_axes must contain every axis the normal has a component on "
                f"(axes {[int(j) for j in np.flatnonzero(self.normal)]}), got {chosen}"
            )
        return tuple(sorted(chosen))

    @property
    def dim(self) -> int:  # type: ignore[override]
        """The task dimension m the plane lives in."""
        return int(self.normal.shape[0])

    @cached_property
    def tangent(self) -> np.ndarray:
        """T = D − n nᵀ (dim, dim): Ẋ_t = T Ẋ is the sliding velocity in the plane."""
        axes = range(self.dim) if self.friction_axes is None else self.friction_axes
        selected = np.zeros(self.dim)
        selected[list(axes)] = 1.0
        return np.diag(selected) - np.outer(self.normal, self.normal)

    def penetration(self, position: np.ndarray) -> float:
        """d = offset − n·X (> 0 in contact)."""
        return self.offset - float(self.normal @ position)

    def in_contact(self, position, time=0.0):
        return self.penetration(position) > 0

    def inertia(self, position, time):
        if self.mass == 0 or not self.in_contact(position):
            return None
        return self.mass * np.outer(self.normal, self.normal)

    def normal_force(self, depth: float, rate: float) -> float:
        """F_n at penetration d > 0 and penetration rate ḋ [N or N m] (class docstring)."""
        spring = depth if self.exponent == 1.0 else depth**self.exponent
        if self.hunt_crossley:
            push = self.stiffness * spring + self.damping * spring * rate
        else:
            push = self.stiffness * spring + self.damping * rate
        return max(push, 0.0)

    def force(self, position, velocity, time):
        depth = self.penetration(position)
        if depth <= 0:
            return np.zeros(self.dim)
        push = self.normal_force(depth, -float(self.normal @ velocity))
        force = push * self.normal
        if self.friction > 0 and push > 0:
            force = force + self.friction * push * self.sliding_direction(velocity)
        return force

    def sliding_direction(self, velocity: np.ndarray) -> np.ndarray:
        """−tanh(|Ẋ_t| / v_s) Ẋ_t / |Ẋ_t| (→ −Ẋ_t / v_s as Ẋ_t → 0): F_t per unit μ F_n."""
        sliding = self.tangent @ velocity
        speed = float(np.sqrt(sliding @ sliding))
        if speed == 0.0:
            return -sliding / self.friction_speed
        scale = np.tanh(speed / self.friction_speed) / speed
        return -scale * sliding

    def describe(self) -> dict[str, Any]:
        return {
            "type": "CompliantSurface",
            "normal": self.normal.tolist(),
            "offset": self.offset,
            "stiffness": self.stiffness,
            "damping": self.damping,
            "mass": self.mass,
            "exponent": self.exponent,
            "hunt_crossley": self.hunt_crossley,
            "friction": self.friction,
            "friction_speed": self.friction_speed,
            "friction_axes": None if self.friction_axes is None else list(self.friction_axes),
        }

    def forces(self, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """:meth:`force` at many samples at once: positions, velocities (N, dim) → (N, dim)."""
        depth = self.offset - positions @ self.normal
        rate = -(velocities @ self.normal)
        inside = depth > 0
        spring = np.where(inside, depth, 0.0)
        if self.exponent != 1.0:
            spring = spring**self.exponent
        damper = self.damping * spring * rate if self.hunt_crossley else self.damping * rate
        push = np.where(inside, np.maximum(self.stiffness * spring + damper, 0.0), 0.0)
        force = push[:, None] * self.normal
        if self.friction > 0:
            sliding = velocities @ self.tangent.T
            speed = np.sqrt(np.einsum("ij,ij->i", sliding, sliding))
            with np.errstate(invalid="ignore", divide="ignore"):
                scale = np.where(
                    speed == 0.0,
                    1.0 / self.friction_speed,
                    np.tanh(speed / self.friction_speed) / speed,
                )
            force = force - (self.friction * push * scale)[:, None] * sliding
        return force

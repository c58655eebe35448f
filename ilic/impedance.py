"""The target impedance (eq. 9) and the impedance error that drives learning (eqs. 13, 44)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic.errors import InputError

ErrorForm = Literal["eq13", "eq44"]


@dataclass(frozen=True)
class TargetImpedance:
    """M_m Ẍ + C_m(Ẋ − Ẋ_d) + K_m(X − X_d) = F (eq. 9), in task coordinates.

    ``inertia`` M_m must be symmetric positive definite; the target must be
    asymptotically stable (A2): every eigenvalue of [[0, I], [−M_m⁻¹K_m, −M_m⁻¹C_m]]
    has a negative real part. A vector is taken as a diagonal.
    Units per axis: M_m [N s²/m or N m s²/rad], C_m [N s/m or N m s/rad],
    K_m [N/m or N m/rad].
    """

    inertia: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray

    def __post_init__(self) -> None:
        size = np.atleast_1d(check.finite_array(self.inertia, "inertia (M_m)")).shape[0]
        if size == 0:
            raise InputError("inertia (M_m) must not be empty")
        inertia = check.symmetric_positive_definite(self.inertia, size, "inertia (M_m)")
        damping = check.square_matrix(self.damping, size, "damping (C_m)")
        stiffness = check.square_matrix(self.stiffness, size, "stiffness (K_m)")
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "damping", damping)
        object.__setattr__(self, "stiffness", stiffness)
        poles = self.poles()
        if np.any(poles.real >= 0):
            worst = poles[np.argmax(poles.real)]
            raise InputError(
                "target impedance is not asymptotically stable (A2): pole "
                f"{worst:.4g} has real part >= 0; C_m and K_m must make "
                "M_m s² + C_m s + K_m Hurwitz (e.g. positive definite C_m and K_m)"
            )

    @property
    def dim(self) -> int:
        """Number of task coordinates."""
        return int(self.inertia.shape[0])

    def poles(self) -> np.ndarray:
        """Eigenvalues of the target's state matrix [1/s]."""
        size = self.dim
        a_inv = np.linalg.inv(self.inertia)
        state = np.block(
            [
                [np.zeros((size, size)), np.eye(size)],
                [-a_inv @ self.stiffness, -a_inv @ self.damping],
            ]
        )
        return np.linalg.eigvals(state)

    def error(
        self,
        position: ArrayLike,
        velocity: ArrayLike,
        acceleration: ArrayLike,
        force: ArrayLike,
        reference_position: ArrayLike,
        reference_velocity: ArrayLike,
        reference_acceleration: ArrayLike | None = None,
        *,
        form: ErrorForm = "eq13",
        desired_force: ArrayLike | None = None,
    ) -> np.ndarray:
        """Impedance error w at each sample (rows), eq. 13 or eq. 44.

        eq. 13: w = −M_m Ẍ + C_m(Ẋ_d − Ẋ) + K_m(X_d − X) + F.
        eq. 44 (Remark 5): w = M_m(Ẍ_d − Ẍ) + C_m(Ẋ_d − Ẋ) + K_m(X_d − X) − (F_d − F),
        with ``desired_force`` F_d (default 0).
        """
        x = np.asarray(position, dtype=float)
        w = (
            -np.asarray(acceleration) @ self.inertia.T
            + (np.asarray(reference_velocity) - np.asarray(velocity)) @ self.damping.T
            + (np.asarray(reference_position) - x) @ self.stiffness.T
            + np.asarray(force)
        )
        if form == "eq13":
            return w
        if form != "eq44":
            raise InputError(f"form must be 'eq13' or 'eq44', got {form!r}")
        if reference_acceleration is None:
            raise InputError("form 'eq44' needs reference_acceleration (Ẍ_d)")
        w = w + np.asarray(reference_acceleration) @ self.inertia.T
        if desired_force is not None:
            w = w - np.asarray(desired_force)
        return w

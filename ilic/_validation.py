"""Checks shared by every spec: shapes, finiteness, ranges; errors name the field."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ilic.errors import InputError


def finite_array(value: ArrayLike, name: str) -> np.ndarray:
    """``value`` as a float array, rejecting what cannot convert or is not finite."""
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise InputError(f"{name} must be numeric, got {value!r}") from e
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        where = f"[{', '.join(str(i) for i in bad)}]" if array.ndim else ""
        raise InputError(f"{name} must be finite, got {array[tuple(bad)]} at {name}{where}")
    return array


def vector(value: ArrayLike, size: int, name: str) -> np.ndarray:
    """A finite vector of length ``size``."""
    array = finite_array(value, name)
    if array.shape != (size,):
        raise InputError(f"{name} must have shape ({size},), got {array.shape}")
    return array


def samples(value: ArrayLike, count: int, size: int, name: str) -> np.ndarray:
    """A finite array of ``count`` samples of ``size`` values each, shape (count, size)."""
    array = finite_array(value, name)
    if array.shape != (count, size):
        raise InputError(f"{name} must have shape ({count}, {size}), got {array.shape}")
    return array


def square_matrix(value: ArrayLike, size: int, name: str) -> np.ndarray:
    """A finite (size, size) matrix; a vector of length ``size`` is taken as its diagonal."""
    array = finite_array(value, name)
    if array.ndim == 1 and array.shape == (size,):
        array = np.diag(array)
    elif array.ndim == 0:
        array = float(array) * np.eye(size)
    if array.shape != (size, size):
        raise InputError(
            f"{name} must be a ({size}, {size}) matrix or a diagonal of length {size}, "
            f"got shape {array.shape}"
        )
    return array


def symmetric_positive_definite(
    value: ArrayLike, size: int, name: str, *, semidefinite: bool = False
) -> np.ndarray:
    """A symmetric positive (semi-)definite matrix; a vector is taken as its diagonal."""
    array = square_matrix(value, size, name)
    if not np.allclose(array, array.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(array).max())):
        raise InputError(f"{name} must be symmetric, got {array.tolist()}")
    smallest = float(np.linalg.eigvalsh(array).min()) if size else 0.0
    scale = max(1.0, float(np.abs(array).max()))
    if semidefinite and smallest < -1e-12 * scale:
        raise InputError(
            f"{name} must be positive semi-definite, its smallest eigenvalue is {smallest:.6g}"
        )
    if not semidefinite and smallest <= 1e-12 * scale:
        raise InputError(
            f"{name} must be positive definite, its smallest eigenvalue is {smallest:.6g}"
        )
    return array


def positive(value: float, name: str, unit: str = "") -> float:
    """A finite scalar > 0."""
    number = float(finite_array(value, name))
    if number <= 0:
        raise InputError(f"{name} must be > 0{' ' + unit if unit else ''}, got {number}")
    return number

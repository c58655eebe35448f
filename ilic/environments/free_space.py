"""No environment: F = 0."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ilic.environments.base import Environment
from ilic.errors import InputError


@dataclass(frozen=True)
class FreeSpace(Environment):
    """No environment: F = 0."""

    dim: int

    def __post_init__(self) -> None:
        if isinstance(self.dim, bool) or not isinstance(self.dim, int | np.integer) or self.dim < 1:
            raise InputError(f"dim must be an integer >= 1 (the task's axes), got {self.dim!r}")
        object.__setattr__(self, "dim", int(self.dim))

    def inertia(self, position, time):
        return None

    def force(self, position, velocity, time):
        return np.zeros(self.dim)

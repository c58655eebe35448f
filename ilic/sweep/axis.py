"""One axis of a sweep: a field of the base experiment file and the values it takes.

A field is an experiment-file key, ``"table.key"`` (``"law.gamma"``, ``"gains.kp"``,
``"plant.mass_scale"``; docs/experiment_files.md), optionally one entry of it: ``index = i``
is entry i of a list (a diagonal) and ``index = [i, j]`` entry (i, j) of a matrix given as
rows. With ``scale = true`` the values multiply the base experiment's value there (a PD gain
"× 0.5") instead of replacing it. The values are a list, or a range ``low``, ``high``
(``log`` spacing or linear) with ``count`` values for a grid; random and Latin-hypercube
samples draw from the range, or pick among the listed values.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ilic.errors import SweepError

#: Types a listed value may have (a TOML number, string or boolean).
_SCALAR = (int, float, str, bool)


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@dataclass(frozen=True)
class Axis:
    """A sweep axis (module docstring). ``name`` is the results' column (default: the field,
    its index and " scale" for a scale)."""

    field: str
    values: tuple[Any, ...] | None = None
    low: float | None = None
    high: float | None = None
    count: int | None = None
    log: bool = False
    index: tuple[int, ...] = ()
    scale: bool = False
    name: str = ""

    def __post_init__(self) -> None:
        where = f"axis {self.field!r}"
        if not isinstance(self.field, str) or not self.field:
            raise SweepError(f"axis field must be a key 'table.key', got {self.field!r}")
        index = self.index
        if isinstance(index, int) and not isinstance(index, bool):
            index = (index,)
        if not isinstance(index, list | tuple):
            raise SweepError(f"{where}: index must be an integer >= 0 (entry of a list) or [i, j] "
                             f"(entry of a matrix), got {index!r}")  # fmt: skip
        index = tuple(index)
        if len(index) > 2 or not all(
            isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in index
        ):
            raise SweepError(
                f"{where}: index must be an integer >= 0 (entry of a list) or [i, j] (entry of "
                f"a matrix), got {self.index!r}"
            )
        object.__setattr__(self, "index", index)
        ranged = [k for k in ("low", "high", "count") if getattr(self, k) is not None]
        if self.values is not None:
            if ranged:
                raise SweepError(f"{where}: give values, or low and high (and count), not both")
            if isinstance(self.values, str | bytes | dict) or not isinstance(
                self.values, list | tuple | np.ndarray
            ):
                raise SweepError(f"{where}: values must be a list, got {self.values!r}")
            values = tuple(self.values)
            if not values:
                raise SweepError(f"{where}: values is empty; give at least one value")
            bad = [v for v in values if not isinstance(v, _SCALAR)]
            if bad:
                raise SweepError(f"{where}: values must be numbers, strings or booleans, "
                                 f"got {bad[0]!r}")  # fmt: skip
            infinite = [v for v in values if _is_number(v) and not math.isfinite(v)]
            if infinite:
                raise SweepError(f"{where}: values must be finite, got {infinite[0]!r}")
            if self.scale and not all(_is_number(v) for v in values):
                raise SweepError(f"{where}: a scale's values must be numbers, got {values!r}")
            object.__setattr__(self, "values", values)
        else:
            if self.low is None or self.high is None:
                raise SweepError(f"{where}: give values = [...], or low and high (and count)")
            for key in ("low", "high"):
                value = getattr(self, key)
                if not _is_number(value) or not math.isfinite(value):
                    raise SweepError(f"{where}: {key} must be a finite number, got {value!r}")
            if not self.low < self.high:
                raise SweepError(
                    f"{where}: low must be below high, got low {self.low:g}, high {self.high:g}"
                )
            if self.log and self.low <= 0:
                raise SweepError(f"{where}: a log range needs low > 0, got {self.low:g}")
            if self.count is not None and (
                not isinstance(self.count, int) or isinstance(self.count, bool) or self.count < 1
            ):
                raise SweepError(f"{where}: count must be an integer >= 1, got {self.count!r}")
        if not isinstance(self.log, bool) or not isinstance(self.scale, bool):
            raise SweepError(f"{where}: log and scale must be true or false")
        if not self.name:
            suffix = "".join(f"[{i}]" for i in index[:1])
            if len(index) == 2:
                suffix = f"[{index[0]},{index[1]}]"
            object.__setattr__(self, "name", self.field + suffix + (" scale" if self.scale else ""))
        elif not isinstance(self.name, str):
            raise SweepError(f"{where}: name must be a string, got {self.name!r}")

    @classmethod
    def from_table(cls, table: Mapping[str, Any], where: str) -> Axis:
        """An axis from its TOML table (keys as the dataclass's fields)."""
        known = ("field", "values", "low", "high", "count", "log", "index", "scale", "name")
        unknown = [k for k in table if k not in known]
        if unknown:
            raise SweepError(f"{where}: unknown key {unknown[0]!r}; keys of an axis: "
                             f"{', '.join(known)}")  # fmt: skip
        if "field" not in table:
            raise SweepError(f"{where}: missing key field (an experiment field 'table.key')")
        values = table.get("values")
        if values is not None and not isinstance(values, list):
            raise SweepError(f"{where}: values must be a list, got {values!r}")
        try:
            return cls(**{k: (tuple(v) if k == "values" else v) for k, v in table.items()})
        except SweepError as e:
            raise SweepError(f"{where}: {e}") from e

    @property
    def discrete(self) -> bool:
        """Listed values (random and Latin-hypercube samples pick among them)."""
        return self.values is not None

    def grid(self) -> tuple[Any, ...]:
        """The values of a grid: the list, or ``count`` values spanning [low, high]."""
        if self.values is not None:
            return self.values
        if self.count is None:
            raise SweepError(f"axis {self.name!r}: a grid needs count (values between low and "
                             "high), or a list of values")  # fmt: skip
        space = np.geomspace if self.log else np.linspace
        return tuple(float(v) for v in space(self.low, self.high, self.count))

    def at(self, unit: np.ndarray) -> list[Any]:
        """Values at points ``unit`` of [0, 1) (random and Latin-hypercube samples): the range
        mapped linearly (or logarithmically), or the listed value of that quantile."""
        u = np.asarray(unit, dtype=float)
        if self.values is not None:
            chosen = np.minimum((u * len(self.values)).astype(int), len(self.values) - 1)
            return [self.values[i] for i in chosen]
        if self.log:
            low, high = math.log(self.low), math.log(self.high)
            return [float(v) for v in np.exp(low + u * (high - low))]
        return [float(v) for v in self.low + u * (self.high - self.low)]

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description (what the results file records of the axis)."""
        return {
            "name": self.name, "field": self.field, "index": list(self.index),
            "scale": self.scale, "log": self.log,
            "values": None if self.values is None else list(self.values),
            "low": self.low, "high": self.high, "count": self.count,
        }  # fmt: skip

    def identity(self) -> dict[str, Any]:
        """What makes the axis the same question (not where it is sampled)."""
        return {"name": self.name, "field": self.field, "index": list(self.index),
                "scale": self.scale}  # fmt: skip

    # -- the field in an experiment file ------------------------------------------------

    def base_value(self, data: Mapping[str, Any]) -> Any:
        """The base experiment's value at this axis' field and index (SweepError if absent)."""
        table, _, key = self.field.rpartition(".")
        holder = data.get(table, {}) if table else data
        if key not in holder:
            raise SweepError(
                f"axis {self.name!r}: the base experiment does not give {self.field}, so it has "
                f"no value to {'scale' if self.scale else 'index'}; set it in the sweep's [set] "
                "table or sweep whole values"
            )
        value = holder[key]
        return _entry(value, self.index, self.name, self.field) if self.index else value

    def resolve(self, data: Mapping[str, Any], value: Any) -> tuple[str, Any]:
        """(field, the field's new value) when this axis takes ``value`` on ``data``."""
        if self.scale:
            base = self.base_value(data)
            if not _is_number(base):
                raise SweepError(f"axis {self.name!r}: scale multiplies a number, and "
                                 f"{self.field} is {base!r}; give an index")  # fmt: skip
            value = base * value
        if not self.index:
            return self.field, value
        self.base_value(data)  # the entry exists
        table, _, key = self.field.rpartition(".")
        whole = copy.deepcopy((data.get(table, {}) if table else data)[key])
        if len(self.index) == 1:
            whole[self.index[0]] = value
        else:
            whole[self.index[0]][self.index[1]] = value
        return self.field, whole


def _entry(value: Any, index: tuple[int, ...], name: str, field: str) -> Any:
    """Entry ``index`` of a list (or a matrix's rows) for an axis."""
    if len(index) == 1:
        if not isinstance(value, list):
            raise SweepError(f"axis {name!r}: index {index[0]} needs a list at {field}, got "
                             f"{value!r}")  # fmt: skip
        if index[0] >= len(value):
            raise SweepError(f"axis {name!r}: index {index[0]} is past the end of {field} "
                             f"({len(value)} entries)")  # fmt: skip
        entry = value[index[0]]
        if isinstance(entry, list):
            raise SweepError(f"axis {name!r}: {field} is a matrix; give index = [i, j]")
        return entry
    i, j = index
    if not (isinstance(value, list) and value and all(isinstance(r, list) for r in value)):
        raise SweepError(f"axis {name!r}: index [{i}, {j}] needs a matrix (rows) at {field}, got "
                         f"{value!r}")  # fmt: skip
    if i >= len(value) or j >= len(value[i]):
        raise SweepError(f"axis {name!r}: index [{i}, {j}] is outside {field} ({len(value)}x"
                         f"{len(value[0])})")  # fmt: skip
    return value[i][j]

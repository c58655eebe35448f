"""Standard JSON in and out: a non-finite number is written as ``null``, never as the
``NaN`` / ``Infinity`` that Python's json module writes by default and other readers reject;
numpy scalars and arrays are written as numbers and lists; reading refuses those constants.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np


def jsonable(value: Any) -> Any:
    """``value`` with numpy types as Python ones and non-finite floats as None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, str | int | bool) or value is None:
        return value
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if hasattr(value, "__fspath__"):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def dumps(value: Any, *, indent: int | None = None) -> str:
    """Standard JSON text of ``value`` (non-finite numbers as null)."""
    return json.dumps(jsonable(value), indent=indent, allow_nan=False)


def _refuse_constant(name: str) -> None:
    raise ValueError(f"{name} is not standard JSON")


def loads(text: str | bytes) -> Any:
    """Parse standard JSON; ``NaN``, ``Infinity`` and ``-Infinity`` are a ValueError, and so
    is a document nested too deeply for the parser (a RecursionError otherwise)."""
    try:
        return json.loads(text, parse_constant=_refuse_constant)
    except RecursionError:
        raise ValueError("JSON nested too deeply to read") from None

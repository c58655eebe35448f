"""Standard JSON in and out: a non-finite number is written as ``null``, never as the
``NaN`` / ``Infinity`` that Python's json module writes by default and other readers reject;
numpy scalars and arrays are written as numbers and lists; reading refuses those constants
and documents nested deeper than :data:`MAX_NESTING` (which would exhaust Python's stack).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

#: The deepest nesting of lists and objects (tables, arrays) a document read by ilic may have.
MAX_NESTING = 100


def nesting_depth(value: Any) -> int:
    """How deeply lists, tuples and mappings nest in ``value`` (0: a scalar), without
    recursion."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, Mapping):
            children = list(item.values())
        elif isinstance(item, list | tuple):
            children = list(item)
        else:
            continue
        deepest = max(deepest, depth)
        stack.extend((child, depth + 1) for child in children)
    return deepest


def check_nesting(value: Any) -> Any:
    """``value``, or a ValueError if it nests deeper than :data:`MAX_NESTING`."""
    if nesting_depth(value) > MAX_NESTING:
        raise ValueError(f"nested deeper than {MAX_NESTING} levels")
    return value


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
    """Parse standard JSON; ``NaN``, ``Infinity`` and ``-Infinity``, and a document nested
    deeper than :data:`MAX_NESTING`, are a ValueError."""
    try:
        value = json.loads(text, parse_constant=_refuse_constant)
    except RecursionError:
        raise ValueError(f"nested deeper than {MAX_NESTING} levels") from None
    return check_nesting(value)


def toml_loads(text: str) -> dict[str, Any]:
    """Parse TOML (:func:`tomllib.loads`); a document nested deeper than
    :data:`MAX_NESTING` is a ``tomllib.TOMLDecodeError`` saying so."""
    import tomllib

    try:
        data = tomllib.loads(text)
        return check_nesting(data)
    except RecursionError:
        raise tomllib.TOMLDecodeError(f"nested deeper than {MAX_NESTING} levels") from None
    except ValueError as e:
        if isinstance(e, tomllib.TOMLDecodeError):
            raise
        raise tomllib.TOMLDecodeError(str(e)) from None

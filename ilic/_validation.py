"""Checks shared by every spec: types, shapes, finiteness, ranges and sizes; errors name
the field, what was expected and what came.

The rule at the API boundary: a number is a real number (not a bool, a string, None or a
complex number), an array converts to finite floats, a count is an integer, a list of names
is a list (never one string, which would be read letter by letter), and nothing is allocated
beyond the memory budget (:func:`within_budget`), nor read from a file that is not a regular
file or whose size is beyond it (:func:`read_regular_file`).
"""

from __future__ import annotations

import math
import os
import re
import stat
from collections.abc import Mapping, Sequence
from numbers import Integral, Real

import numpy as np
from numpy.typing import ArrayLike

from ilic.errors import BudgetError, IlicError, InputError

#: The environment variable that sets the memory budget [bytes; suffixes K, M, G allowed].
MEMORY_BUDGET_VARIABLE = "ILIC_MEMORY_BUDGET"
#: The memory budget when ``ILIC_MEMORY_BUDGET`` is unset: 2 GiB for the arrays that one
#: call sizes from its inputs (samples x joints x trials).
DEFAULT_MEMORY_BUDGET = 2 * 2**30  # [bytes]
_SUFFIXES = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def memory_budget() -> int:
    """The memory budget [bytes]: ``ILIC_MEMORY_BUDGET`` (e.g. ``8G``) or 2 GiB."""
    text = os.environ.get(MEMORY_BUDGET_VARIABLE, "").strip()
    if not text:
        return DEFAULT_MEMORY_BUDGET
    match = re.fullmatch(r"([0-9.]+(?:[eE][+-]?[0-9]+)?)\s*([KMGT]?)(?:i?B)?", text, re.I)
    value = float(match.group(1)) * _SUFFIXES[match.group(2).upper()] if match else math.nan
    if not (math.isfinite(value) and value >= 1):
        raise InputError(
            f"{MEMORY_BUDGET_VARIABLE} must be a size in bytes (e.g. 4G), got {text!r}"
        )
    return int(value)


def shown_bytes(count: float) -> str:
    """A size for messages: ``3.9 GB``, ``512 MB``."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if count >= scale:
            value = count / scale
            return f"{value:.3g} {unit}" if value < 1000 else f"{value:.0f} {unit}"
    return f"{count:.0f} bytes"


def within_budget(estimate: float, what: str) -> None:
    """Refuse ``what`` (e.g. "25 trials of 3600 samples x 3 joints") if its ``estimate``
    [bytes] exceeds :func:`memory_budget`; the message gives the estimate and the budget."""
    budget = memory_budget()
    if estimate > budget:
        raise BudgetError(
            f"{what} would need about {shown_bytes(estimate)}, above the memory budget of "
            f"{shown_bytes(budget)} (set {MEMORY_BUDGET_VARIABLE} to allow more)"
        )


#: The largest magnitude of a number given as text (an experiment file's, an option's):
#: beyond it the sums and products of a trial's physical quantities (a stiffness times a
#: distance, an inertia's inverse times a force, a rate squared) overflow float64.
MAX_MAGNITUDE = 1e15


def _refuse_non_numeric(value: object, name: str) -> None:
    """Strings, None and complex numbers are not real arrays, whatever numpy makes of them."""
    if value is None or isinstance(value, str | bytes):
        raise InputError(f"{name} must be numeric, got {value!r}")
    if np.iscomplexobj(value):
        raise InputError(f"{name} must be real, got a complex value")


def _holds_bool(value: object) -> bool:
    """Whether a (nested) list or tuple holds a boolean, which numpy would take as 0 or 1."""
    if isinstance(value, bool | np.bool_):
        return True
    if isinstance(value, list | tuple):
        return any(_holds_bool(v) for v in value)
    return False


def shown_array(value: object) -> str:
    """A value for a message, at most 60 characters."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def finite_array(value: ArrayLike, name: str) -> np.ndarray:
    """``value`` as a float array, rejecting what cannot convert or is not finite."""
    _refuse_non_numeric(value, name)
    try:
        given = np.asarray(value)
        array = np.asarray(given, dtype=float)
    except (TypeError, ValueError, OverflowError) as e:
        raise InputError(f"{name} must be numeric, got {value!r}") from e
    if given.dtype == np.bool_ or _holds_bool(value):
        raise InputError(f"{name} must be numeric, got booleans: {shown_array(value)}")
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


def shown(value: object) -> str:
    """A value as it should appear in a message (numpy scalars shown as Python ones)."""
    if isinstance(value, np.generic):
        value = value.item()
    return str(value)


def scalar(value: object, name: str, unit: str = "") -> float:
    """A finite real scalar (not a bool); ``unit`` is named when the shape is wrong."""
    if isinstance(value, bool | np.bool_):
        raise InputError(f"{name} must be a real number, got {value!r}")
    array = finite_array(value, name)  # type: ignore[arg-type]
    if array.ndim != 0:
        where = f" [{unit}]" if unit else ""
        raise InputError(f"{name} must be a scalar{where}, got shape {array.shape}")
    return float(array)


def positive(value: object, name: str, unit: str = "") -> float:
    """A finite scalar > 0."""
    number = scalar(value, name, unit)
    if number <= 0:
        raise InputError(f"{name} must be > 0{' ' + unit if unit else ''}, got {number}")
    return number


def non_negative(value: object, name: str, unit: str = "") -> float:
    """A finite scalar >= 0."""
    number = scalar(value, name, unit)
    if number < 0:
        raise InputError(f"{name} must be >= 0{' ' + unit if unit else ''}, got {number}")
    return number


def per_joint(
    value: object, name: str, *, strictly_positive: bool = False
) -> np.ndarray | dict[str, float]:
    """A per-joint quantity as given, before the robot is known: a mapping {joint name:
    number}, or a number or a vector (one per joint); every entry >= 0 (> 0 with
    ``strictly_positive``). The joint names and the vector's length are checked later."""
    check = positive if strictly_positive else non_negative
    if isinstance(value, Mapping):
        return {joint: check(number, f"{name}[{joint!r}]") for joint, number in value.items()}
    array = finite_array(value, name)  # type: ignore[arg-type]
    if array.ndim > 1:
        raise InputError(
            f"{name} must be a number, one value per joint or a mapping {{joint: value}}, got "
            f"shape {array.shape}"
        )
    bad = np.flatnonzero(array <= 0 if strictly_positive else array < 0)
    if bad.size:
        where = name + (f"[{int(bad[0])}]" if array.ndim else "")
        bound = "> 0" if strictly_positive else ">= 0"
        raise InputError(f"{where} must be {bound}, got {shown(array.flat[bad[0]])}")
    return array


def positive_entry(value: object, name: str) -> float:
    """One finite real entry > 0 of a list (a Python or numpy real, not a bool)."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, Real):
        raise InputError(f"{name} must be a real number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise InputError(f"{name} must be finite, got {shown(value)}")
    if number <= 0.0:
        raise InputError(f"{name} must be > 0, got {shown(value)}")
    return number


def read_only(array: ArrayLike) -> np.ndarray:
    """A float copy of ``array`` that cannot be written to."""
    copy = np.array(array, dtype=float)
    copy.setflags(write=False)
    return copy


def read_only_array(value: ArrayLike, name: str, ndim: int) -> np.ndarray:
    """A finite, read-only float copy of ``value`` with ``ndim`` dimensions."""
    array = read_only(finite_array(value, name))
    if array.ndim != ndim:
        raise InputError(f"{name} must be a {ndim}-D array, got shape {array.shape}")
    return array


def integer(
    value: object, name: str, minimum: int | None = None, maximum: int | None = None
) -> int:
    """An integer (a Python or numpy integer, not a bool or a float) within the bounds."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, Integral):
        raise InputError(f"{name} must be an integer, got {value!r}")
    number = int(value)
    if minimum is not None and number < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}, got {number}")
    if maximum is not None and number > maximum:
        raise InputError(f"{name} must be an integer <= {maximum}, got {number}")
    return number


def instance(value: object, types: type | tuple[type, ...], name: str, expected: str) -> None:
    """Refuse ``value`` unless it is an instance of ``types`` (``expected`` says what)."""
    if not isinstance(value, types):
        raise InputError(f"{name} must be {expected}, got {type(value).__name__} {value!r}")


def names(value: object, name: str, *, distinct: bool = False) -> list[str]:
    """A list of names: a list or tuple of strings (one string is refused, not split);
    ``distinct``: at least one, none empty, none twice."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence):
        raise InputError(f"{name} must be a list of names, got {value!r}")
    for item in value:
        if not isinstance(item, str):
            raise InputError(f"{name} must be a list of names, got {item!r} in it")
    if distinct:
        if not value:
            raise InputError(f"{name} must name at least one, got an empty list")
        empty = [item for item in value if not item.strip()]
        repeated = sorted({item for item in value if list(value).count(item) > 1})
        if empty or repeated:
            what = f"an empty name {empty[0]!r}" if empty else f"{repeated[0]!r} twice"
            raise InputError(f"{name} must be distinct, non-empty names, got {what}")
    return list(value)


def column_names(value: object, name: str) -> list[str]:
    """Names that head a CSV file's columns: :func:`names` (distinct, non-empty), each
    without a comma, a quote or a control character (which would split or break the
    header)."""
    given = names(value, name, distinct=True)
    for item in given:
        bad = next((c for c in item if c in ',"' or not c.isprintable()), None)
        if bad is not None or item != item.strip():
            why = f"it holds {bad!r}" if bad is not None else "it starts or ends with a space"
            raise InputError(f"{name}: {item!r} cannot name a CSV column: {why}")
    return given


def boolean(value: object, name: str) -> bool:
    """True or False (a Python or numpy boolean, not a string or a number)."""
    if not isinstance(value, bool | np.bool_):
        raise InputError(f"{name} must be True or False, got {type(value).__name__} "
                         f"{shown_array(value)}")  # fmt: skip
    return bool(value)


def names_or_mapping(value: object, name: str) -> dict[str, float]:
    """A list of names (each mapped to 0) or a mapping name → finite value."""
    if isinstance(value, Mapping):
        names(list(value), name)
        return {k: scalar(v, f"{name}[{k!r}]") for k, v in value.items()}
    return dict.fromkeys(names(value, name), 0.0)


#: The longest name that names a folder (an experiment's run: out/NAME).
NAME_LENGTH = 100


def folder_name(value: object, name: str) -> str:
    """A name that is one path component (it names a folder): text, not empty, without
    '/', '\\' or control characters, not '.' or '..', at most :data:`NAME_LENGTH` long."""
    if not isinstance(value, str):
        raise InputError(f"{name} must be text (a folder's name), got {type(value).__name__} "
                         f"{value!r}")  # fmt: skip
    bad = next((c for c in value if c in "/\\" or not c.isprintable()), None)
    if not value.strip() or value in (".", "..") or bad is not None or len(value) > NAME_LENGTH:
        why = (
            f": it holds {bad!r}"
            if bad is not None
            else f": it has {len(value)} characters"
            if len(value) > NAME_LENGTH
            else ""
        )
        shown = value if len(value) <= 60 else value[:57] + "..."
        raise InputError(
            f"{name} must be one folder name (no '/', '\\', '.' or '..', at most "
            f"{NAME_LENGTH} printable characters), got {shown!r}{why}"
        )
    return value


#: Memory that parsing one byte of a text file into Python objects takes, at most [bytes]
#: (TOML and JSON documents, bags' messages).
TEXT_PARSE_FACTOR = 8

#: What a file of each kind is, for messages (``stat.S_IFMT`` of its mode).
_KINDS = {
    stat.S_IFDIR: "a directory",
    stat.S_IFIFO: "a FIFO (named pipe)",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFSOCK: "a socket",
}


def file_kind(mode: int) -> str:
    """What a file of mode ``mode`` is, for messages: "a FIFO (named pipe)", ..."""
    return _KINDS.get(stat.S_IFMT(mode), "of another kind")


def check_regular_file(
    path: str | os.PathLike,
    what: str,
    error: type[IlicError],
    *,
    factor: float = TEXT_PARSE_FACTOR,
) -> os.stat_result:
    """Refuse ``path`` (``what``, e.g. "log file") before it is read: missing ("WHAT not
    found: PATH"), not a regular file (a FIFO, a device, a socket, a directory: "WHAT PATH is
    not a regular file: it is a FIFO (named pipe)"), or of a size that, times ``factor``
    (the memory that reading one byte of it takes), is beyond the memory budget (a
    BudgetError). ``error`` is the class of the other errors. Returns its status (symlinks
    followed)."""
    try:
        status = os.stat(path)
    except FileNotFoundError:
        raise error(f"{what} not found: {path}") from None
    except OSError as e:
        raise error(f"cannot read {what} {path}: {e.strerror or e}") from None
    if not stat.S_ISREG(status.st_mode):
        raise error(f"{what} {path} is not a regular file: it is {file_kind(status.st_mode)}")
    within_budget(status.st_size * factor, f"reading {what} {path} ({status.st_size} bytes)")
    return status


def read_regular_file(
    path: str | os.PathLike,
    what: str,
    error: type[IlicError],
    *,
    factor: float = TEXT_PARSE_FACTOR,
) -> bytes:
    """The bytes of ``path`` after :func:`check_regular_file`; it is opened without blocking
    (a FIFO put in its place after the check does not hang the read) and checked again once
    open. An OSError while reading is ``error`` naming the file."""
    check_regular_file(path, what, error, factor=factor)
    try:
        handle = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise error(f"{what} not found: {path}") from None
    except OSError as e:
        raise error(f"cannot read {what} {path}: {e.strerror or e}") from None
    try:
        status = os.fstat(handle)
        if not stat.S_ISREG(status.st_mode):
            raise error(f"{what} {path} is not a regular file: it is {file_kind(status.st_mode)}")
        limit, chunks, total = memory_budget() / factor if factor else math.inf, [], 0
        while chunk := os.read(handle, 1 << 24):  # to the end, should the file have grown
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:
                within_budget(total * factor, f"reading {what} {path} ({total} bytes or more)")
        return b"".join(chunks)
    except OSError as e:
        raise error(f"cannot read {what} {path}: {e.strerror or e}") from None
    finally:
        os.close(handle)

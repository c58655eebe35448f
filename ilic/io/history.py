"""A learning run's trials (:class:`History`) on disk, and when to save them
(:class:`Checkpoints`).

A history saved to a path without the ``.npz`` suffix is a directory that grows by one
compressed file per trial (docs/histories.md says why this storage and what it costs)::

    history.json                  format, metadata, trial count, failure, the files in use
    reference-<hash>.npz          time, X_d, Ẋ_d, Ẍ_d, q_d, q̇_d and X_e, Ẋ_e, F_e where known
    trial-<k>-<run>.zip           trial k's arrays, each compressed on its own
    latest-<run>-<k>.zip          the last trial exactly, when the trials are kept in single
                                  precision

Saving appends the trials that are not on disk yet and rewrites ``history.json`` (its size
does not grow with the trials), so saving trial k costs the same for every k; every file is
replaced atomically and ``history.json`` last, so a reader (or a run killed at any point)
sees the history as it was after some whole save. Loading reads ``history.json`` and the
reference; a trial's arrays are read when first used, one quantity at a time by
:meth:`History.stacked`. A path ending in ``.npz`` is one file holding every trial
(the format of earlier releases, which still load), rewritten whole at each save.
"""

from __future__ import annotations

import contextlib
import hashlib
import math
import os
import secrets
import stat
import time
import zipfile
from collections.abc import Iterable, MutableSequence, Sequence
from pathlib import Path
from typing import Any, Literal, overload

import numpy as np

from ilic import _validation as check
from ilic._validation import within_budget
from ilic.errors import BudgetError, HistoryError, InputError, OutputError
from ilic.io import strict_json
from ilic.io.files import (
    check_regular_file,
    read_regular_file,
    remove_stale_temporaries,
    write_atomically,
)
from ilic.io.npz import (
    JSON_PARSE_FACTOR,
    check_archive_budget,
    load_npz_with_info,
    save_npz_atomically,
)
from ilic.signals import NormKind, norms
from ilic.sim.record import OPTIONAL_ARRAYS, TRIAL_ARRAYS, TrialRecord

#: The directory format, and the single-file format of earlier releases (``.npz``).
FORMAT, SINGLE_FILE_FORMAT = "ilic-history-2", "ilic-history-1"
MANIFEST = "history.json"
#: ``"double"`` keeps every array exactly; ``"single"`` keeps the trials' float arrays to
#: float32 (relative 6e-8) and the last trial exactly (a continuation's update reads it).
Precision = Literal["double", "single"]
PRECISIONS: tuple[str, ...] = ("double", "single")
_TRIAL_HEADER = "trial.json"


def _is_single_file(path: Path) -> bool:
    return path.suffix == ".npz"


# -- one trial's file --------------------------------------------------------------------
#: Arrays that may be all NaN: ŵ of a record no learner has measured (a bare run_trial).
_MAY_BE_UNMEASURED = ("w_measured",)
#: The largest sample shift at which an array is stored as a copy of another (the applied
#: torque is u delayed by the plant's whole-sample control delay).
MAX_SHIFT = 16


def _shuffled(values: np.ndarray) -> bytes:
    """Byte i of every value together (the sign, exponent and leading mantissa bytes of a
    slowly varying signal repeat, and deflate)."""
    size = values.dtype.itemsize
    return np.ascontiguousarray(values).view(np.uint8).reshape(-1, size).T.tobytes()


def _unshuffled(data: bytes | memoryview, dtype: np.dtype, shape: tuple[int, ...]) -> np.ndarray:
    columns = np.frombuffer(data, np.uint8).reshape(dtype.itemsize, -1).T.copy()
    return columns.view(dtype).reshape(shape)


def _delta2(bits: np.ndarray) -> np.ndarray:
    """Second differences along time of unsigned integers (rows: signals), wrapping modulo
    2⁶⁴: exact and invertible (:func:`_undelta2`). On the bit patterns of a smooth float
    signal they are small, so their leading bytes are zero."""
    first = bits.copy()
    first[..., 1:] -= bits[..., :-1]
    second = first.copy()
    second[..., 1:] -= first[..., :-1]
    return second


def _undelta2(second: np.ndarray) -> np.ndarray:
    first = np.cumsum(second, axis=-1, dtype=second.dtype)
    return np.cumsum(first, axis=-1, dtype=second.dtype)


def _bits(values: np.ndarray) -> np.ndarray:
    """Signals as rows of float64 bit patterns (uint64), time along each row."""
    return np.ascontiguousarray(np.asarray(values, dtype="<f8").T).view("<u8")


def _shifted(reference: np.ndarray, shift: int) -> np.ndarray:
    """``reference`` delayed by ``shift`` samples, zero before."""
    out = np.zeros_like(reference)
    out[shift:] = reference[: reference.shape[0] - shift]
    return out


def _copy_of(array: np.ndarray, stored: dict[str, np.ndarray]) -> tuple[str, int] | None:
    """(name, shift) of a stored float array that ``array`` equals at more than half of its
    samples once delayed by ``shift`` (the applied torque: u delayed, clipped where it
    saturated), or None. Candidates are screened on every 64th sample, the best checked on
    all."""
    samples = array.shape[0]
    rows = np.arange(0, samples, 64)
    probe = array[rows]
    shifts = np.arange(min(MAX_SHIFT, samples - 1) + 1)
    earlier = (rows[None, :] - shifts[:, None]).clip(0)  # (shifts, probes): delayed rows
    candidates = []
    for name, other in stored.items():
        if other.shape != array.shape or other.dtype.kind != "f":
            continue
        equal = (other[earlier] == probe[None]).reshape(shifts.size, -1)
        hits = np.count_nonzero(equal, axis=1)
        for shift in np.flatnonzero(2 * hits > probe.size):
            candidates.append((int(hits[shift]), name, int(shift)))
    for _, name, shift in sorted(candidates, reverse=True)[:2]:
        equal = np.count_nonzero(array[shift:] == stored[name][: samples - shift])
        if 2 * equal > array.size:
            return name, shift
    return None


def _quantum(column: np.ndarray) -> float | None:
    """The step of a column whose values are whole multiples of one step (an encoder's
    counts: resolution × count), or None. Such a column repeats non-zero values from one
    sample to the next, where a simulated signal does not; the smallest gap between its
    distinct values gives the counts, and the step is the most common value / count or a
    float next to it, whichever reproduces most non-zero values exactly."""
    held = np.count_nonzero((column[1:] == column[:-1]) & (column[1:] != 0))
    if held < column.size // 20:
        return None
    distinct = np.unique(column)
    if distinct.size == 1:  # one value held throughout (a constant sensor bias): one count
        return float(abs(distinct[0]))
    counts = np.rint(column / float(np.diff(distinct).min()))
    large = np.abs(counts) >= max(np.abs(counts).max() / 2, 1)
    if not np.all(np.abs(counts) < 2**52):
        return None
    ratios, seen = np.unique(column[large] / counts[large], return_counts=True)
    nonzero = column != 0
    best, exact = None, np.count_nonzero(nonzero) // 2  # at least half of them exact
    for ratio in ratios[np.argsort(seen)[-3:]]:
        for candidate in (ratio, *np.nextafter(ratio, [np.inf, -np.inf])):
            if not (np.isfinite(candidate) and candidate > 0):
                continue
            product = np.rint(column / candidate) * candidate
            hits = np.count_nonzero((product == column) & nonzero)
            if hits > exact:
                best, exact = float(candidate), hits
    return best


def _encoded(
    array: np.ndarray, precision: str, stored: dict[str, np.ndarray]
) -> tuple[bytes, dict[str, Any]]:
    """An array's bytes for deflate, lossless on the stored dtype (docs/histories.md):

    - ``plain``: booleans as bytes;
    - ``delta2`` (double): each signal's float64 bit patterns, second differences along time,
      byte-shuffled;
    - ``copy`` (double): XOR with an earlier array of the trial delayed by ``shift`` samples
      (zero where they are equal), byte-shuffled;
    - ``quantised`` (double): whole multiples of a step per signal (encoder counts): the
      steps, the counts' second differences and the XOR of the values with counts × step
      (zero where the product is exact), each byte-shuffled;
    - ``columns,xor,shuffled`` (single): float32, each value XOR-ed with the one before it.
    """
    shape = list(array.shape)
    if array.dtype == np.bool_:
        values = np.ascontiguousarray(array)
        return values.tobytes(), {"dtype": "|b1", "shape": shape, "layout": "plain"}
    if precision == "single":
        values = np.ascontiguousarray(array.T, dtype="<f4")
        layout = "columns,shuffled"
        if values.ndim == 2 and values.shape[1] > 1:
            bits = values.view(np.uint32)
            bits = np.concatenate([bits[:, :1], bits[:, 1:] ^ bits[:, :-1]], axis=1)
            values, layout = bits.view("<f4"), "columns,xor,shuffled"
        return _shuffled(values), {"dtype": "<f4", "shape": shape, "layout": layout}
    spec: dict[str, Any] = {"dtype": "<f8", "shape": shape}
    matrix = array.reshape(array.shape[0], -1)
    bits = _bits(matrix)
    copy = _copy_of(array, stored)
    if copy is not None:
        name, shift = copy
        residual = bits ^ _bits(_shifted(stored[name], shift).reshape(matrix.shape))
        return _shuffled(residual), {**spec, "layout": "copy", "of": name, "shift": shift}
    columns = matrix.T
    steps = [_quantum(column) for column in columns]
    if all(step is not None for step in steps):
        step = np.array(steps, dtype="<f8")
        counts = np.rint(columns / step[:, None]).astype("<i8")
        residual = bits ^ _bits((counts * step[:, None]).T)
        data = step.tobytes() + _shuffled(_delta2(counts.view("<u8"))) + _shuffled(residual)
        return data, {**spec, "layout": "quantised"}
    return _shuffled(_delta2(bits)), {**spec, "layout": "delta2"}


def _decoded(
    data: bytes, spec: dict[str, Any], where: str, stored: dict[str, np.ndarray]
) -> np.ndarray:
    """The array :func:`_encoded` encoded (``stored``: the arrays it may be a copy of)."""
    try:
        dtype, shape = np.dtype(spec["dtype"]), tuple(int(s) for s in spec["shape"])
        layout = spec["layout"]
        if dtype.str not in ("|b1", "<f4", "<f8") or len(shape) not in (1, 2):
            raise ValueError(f"unexpected dtype {dtype.str} or shape {shape}")
        signals = (shape[1] if len(shape) == 2 else 1, shape[0])
        if layout == "plain":
            array = np.frombuffer(data, dtype).reshape(shape)
        elif layout in ("columns,shuffled", "columns,xor,shuffled"):
            values = _unshuffled(data, dtype, shape[::-1])
            if layout == "columns,xor,shuffled":
                bits = np.bitwise_xor.accumulate(values.view(np.uint32), axis=-1)
                values = bits.view(dtype)
            array = values.T
        elif layout == "delta2":
            array = _undelta2(_unshuffled(data, np.dtype("<u8"), signals)).view("<f8").T
        elif layout == "copy":
            reference = stored[spec["of"]]
            if reference.shape != shape:
                raise ValueError(f"it copies {spec['of']}, of shape {reference.shape}")
            residual = _unshuffled(data, np.dtype("<u8"), signals)
            delayed = _shifted(reference, int(spec["shift"])).reshape(shape[0], -1)
            array = (residual ^ _bits(delayed)).view("<f8").T
        elif layout == "quantised":
            count = signals[0] * signals[1]
            step = np.frombuffer(data[: 8 * signals[0]], "<f8")
            view = memoryview(data)[8 * signals[0] :]
            counts = _undelta2(_unshuffled(view[: 8 * count], np.dtype("<u8"), signals))
            residual = _unshuffled(view[8 * count :], np.dtype("<u8"), signals)
            product = counts.view("<i8") * step[:, None]
            array = (residual ^ _bits(product.T)).view("<f8").T
        else:
            raise ValueError(f"unknown layout {layout!r}")
        array = array.reshape(shape)
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise HistoryError(f"{where} is damaged: {e}") from e
    return array.astype(bool) if dtype.str == "|b1" else array.astype(float)


def _write_trial_file(path: Path, record: TrialRecord, trial: int, precision: str) -> None:
    """One trial's arrays in a zip, each deflated; an array equal to an earlier one (X = q
    in joint space, q̂ = q with exact encoders, ŵ = w without sensing) is stored once, with
    an alias, and one that mostly equals an earlier one delayed (the applied torque) as a
    copy of it."""
    stored: dict[str, np.ndarray] = {}
    aliases: dict[str, str] = {}
    for name in TRIAL_ARRAYS:
        value = getattr(record, name, None)
        if value is None:  # a quantity this record does not have (an optional one)
            continue
        array = np.asarray(value)
        same = next(
            (
                other
                for other, kept in stored.items()
                if kept.shape == array.shape
                and kept.dtype == array.dtype
                and np.array_equal(kept, array)
            ),
            None,
        )
        if same is None:
            stored[name] = array
        else:
            aliases[name] = same
    header: dict[str, Any] = {"trial": trial, "precision": precision, "arrays": {},
                              "aliases": aliases}  # fmt: skip
    members = {}
    earlier: dict[str, np.ndarray] = {}
    for name, array in stored.items():
        members[name], header["arrays"][name] = _encoded(array, precision, earlier)
        if array.dtype != np.bool_:
            earlier[name] = array

    def write(stream) -> None:
        with zipfile.ZipFile(stream, "w", zipfile.ZIP_DEFLATED, compresslevel=6) as archive:
            archive.writestr(_TRIAL_HEADER, strict_json.dumps(header))
            for name, data in members.items():
                archive.writestr(name, data)

    write_atomically(path, write, durable=True, clean=False)


def _check_finite(name: str, array: np.ndarray, where: str, trials: bool = False) -> None:
    """Refuse a non-finite array; ŵ may be all NaN (not measured), in each trial of a stack
    (``trials``: the first axis counts trials)."""
    if array.dtype == np.bool_ or np.all(np.isfinite(array)):
        return
    if name in _MAY_BE_UNMEASURED:
        per_trial = array.reshape(array.shape[0], -1) if trials else array.reshape(1, -1)
        finite, unmeasured = np.isfinite(per_trial).all(axis=1), np.isnan(per_trial).all(axis=1)
        if np.all(finite | unmeasured):
            return
    raise HistoryError(f"{where} is not finite")


class _StoredTrial:
    """A trial on disk, read when first used (:meth:`record`, or one array: :meth:`array`).
    A trial of an earlier directory format without the sensors' readings reads them as
    exact (q̂ = q, F̂ = F), as :meth:`History.load` does for a single file."""

    def __init__(self, path: Path, time: np.ndarray, trial: int) -> None:
        self.path, self.time, self.trial = path, time, trial

    def _open(self) -> tuple[zipfile.ZipFile, dict[str, Any]]:
        try:
            archive = zipfile.ZipFile(self.path)
            header = strict_json.loads(archive.read(_TRIAL_HEADER))
            if not isinstance(header, dict) or header.get("trial") != self.trial:
                raise ValueError(f"its header is not trial {self.trial}'s")
            if not isinstance(header.get("arrays"), dict):
                raise ValueError("its header lists no arrays")
            if not isinstance(header.get("aliases") or {}, dict):
                raise ValueError("its aliases are not an object")
        except FileNotFoundError:
            raise HistoryError(f"trial {self.trial} is missing: no {self.path}") from None
        except (OSError, KeyError, ValueError, zipfile.BadZipFile, EOFError) as e:
            raise HistoryError(f"{self.path} (trial {self.trial}) is damaged: {e}") from e
        size = sum(info.file_size for info in archive.infolist())  # as decompressed
        try:
            within_budget(size, f"reading trial {self.trial} of {self.path}")
        except BudgetError:
            archive.close()
            raise
        return archive, header

    def _read(
        self,
        archive: zipfile.ZipFile,
        header: dict[str, Any],
        name: str,
        cache: dict[str, np.ndarray],
        depth: int = 0,
    ) -> np.ndarray:
        aliases = header.get("aliases") or {}
        stored = aliases.get(name, name)
        if stored not in header["arrays"] and stored in _SENSED:  # an earlier format
            stored = aliases.get(_SENSED[stored], _SENSED[stored])
        if stored in cache:
            return cache[stored]
        where = f"{self.path} (trial {self.trial}, {name})"
        try:
            spec = header["arrays"][stored]
            if not isinstance(spec, dict):
                raise ValueError("its description is not an object")
            needed = {}
            if spec.get("layout") == "copy":
                if depth > len(header["arrays"]) or spec.get("of") == stored:
                    raise ValueError("its copies form a loop")
                needed[spec["of"]] = self._read(archive, header, spec["of"], cache, depth + 1)
            array = _decoded(archive.read(stored), spec, where, needed)
        except (KeyError, OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
            raise HistoryError(f"{where} is damaged: {e}") from e
        if array.shape[0] != self.time.shape[0]:
            raise HistoryError(
                f"{where} has {array.shape[0]} samples, the history's time {self.time.shape[0]}"
            )
        _check_finite(stored, array, where)
        cache[stored] = array
        return array

    def array(self, name: str) -> np.ndarray:
        archive, header = self._open()
        with archive:
            return self._read(archive, header, name, {})

    def record(self) -> TrialRecord:
        archive, header = self._open()
        with archive:
            present = {*header["arrays"], *(header.get("aliases") or {})}
            present |= {n for n, true in _SENSED.items() if true in present}
            cache: dict[str, np.ndarray] = {}
            values = {
                n: self._read(archive, header, n, cache) for n in TRIAL_ARRAYS if n in present
            }
        try:
            return TrialRecord(time=self.time, **values)
        except (TypeError, InputError) as e:  # a quantity missing, or of another shape
            raise HistoryError(f"{self.path} (trial {self.trial}) is damaged: {e}") from e


#: A sensor's reading and the true quantity it reads, for trials saved before the readings
#: were recorded (exact sensing).
_SENSED = {"q_measured": "q", "force_measured": "force"}


class Trials(MutableSequence):
    """The trials of a history, in order: :class:`TrialRecord` s, those of a loaded history
    read from disk when first used. ``unchanged`` counts the leading trials not replaced
    or removed since it was last reset (a save appends only after them)."""

    def __init__(self, items: Iterable[TrialRecord | _StoredTrial] = ()) -> None:
        self._items: list[TrialRecord | _StoredTrial] = list(items)
        self.unchanged = len(self._items)

    def __len__(self) -> int:
        return len(self._items)

    def _get(self, k: int) -> TrialRecord:
        item = self._items[k]
        if isinstance(item, _StoredTrial):
            item = self._items[k] = item.record()
        return item

    @overload
    def __getitem__(self, index: int) -> TrialRecord: ...
    @overload
    def __getitem__(self, index: slice) -> list[TrialRecord]: ...
    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self._get(k) for k in range(*index.indices(len(self)))]
        k = range(len(self))[index]  # IndexError as for a list
        return self._get(k)

    def __setitem__(self, index, value) -> None:
        first = index.indices(len(self))[0] if isinstance(index, slice) else index % len(self)
        self._items[index] = value
        self.unchanged = min(self.unchanged, first)

    def __delitem__(self, index) -> None:
        first = index.indices(len(self))[0] if isinstance(index, slice) else index % len(self)
        del self._items[index]
        self.unchanged = min(self.unchanged, first)

    def insert(self, index: int, value: TrialRecord) -> None:
        first = max(0, min(index if index >= 0 else len(self) + index, len(self)))
        self._items.insert(index, value)
        if first < len(self) - 1:
            self.unchanged = min(self.unchanged, first)

    def append(self, value: TrialRecord) -> None:
        self._items.append(value)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sequence) or isinstance(other, str | bytes):
            return NotImplemented
        return list(self) == list(other)  # element by element, identity first (as lists do)

    __hash__ = None  # type: ignore[assignment]  # mutable

    def column(self, k: int, name: str) -> np.ndarray:
        """One quantity of trial k, without reading its other arrays."""
        item = self._items[k]
        return item.array(name) if isinstance(item, _StoredTrial) else getattr(item, name)

    def __repr__(self) -> str:
        return f"Trials({len(self)})"


class _Store:
    """What this process last wrote to a history directory (to append to it)."""

    def __init__(self, folder: Path, run: str, count: int, precision: str,
                 reference: str, latest: str | None) -> None:  # fmt: skip
        self.folder, self.run, self.count, self.precision = folder, run, count, precision
        self.reference, self.latest = reference, latest
        self.cleaned = False  # stale temporary files removed by this process


def _reference_hash(reference: dict[str, np.ndarray]) -> str:
    digest = hashlib.blake2b(digest_size=8)
    for key in sorted(reference):
        value = np.ascontiguousarray(reference[key])
        digest.update(f"{key}:{value.dtype.str}:{value.shape};".encode())
        digest.update(value.tobytes())
    return digest.hexdigest()


def _read_manifest(folder: Path) -> dict[str, Any]:
    """A history directory's ``history.json``, checked; a HistoryError names what is wrong."""
    path = folder / MANIFEST
    if not os.path.lexists(path):
        raise HistoryError(f"{folder} is not an ilic history: no {MANIFEST} in it")
    raw = read_regular_file(path, "history manifest", HistoryError, factor=JSON_PARSE_FACTOR)
    try:
        info = strict_json.loads(raw)
    except (OSError, ValueError) as e:  # UnicodeDecodeError and JSONDecodeError are both
        raise HistoryError(f"{path} is not a readable ilic history: {e}") from e
    expected = {"format": str, "run": str, "trials": int, "precision": str, "reference": str,
                "metadata": dict}  # fmt: skip
    if not isinstance(info, dict):
        raise HistoryError(f"{path} is damaged: it holds a {type(info).__name__}, not an object")
    for key, kind in expected.items():
        if not isinstance(info.get(key), kind) or isinstance(info.get(key), bool):
            raise HistoryError(f"{path} is damaged: {key!r} missing or not a {kind.__name__}")
    if info["format"] != FORMAT:
        raise HistoryError(f"{path} has format {info['format']!r}; this ilic reads {FORMAT!r}")
    if info["trials"] < 0 or info["precision"] not in PRECISIONS:
        raise HistoryError(f"{path} is damaged: trials {info['trials']}, precision "
                           f"{info['precision']!r}")  # fmt: skip
    if not isinstance(info.get("failure"), str | None):
        raise HistoryError(f"{path} is damaged: 'failure' is not text")
    for key in ("run", "reference", "latest"):
        name = info.get(key)
        if name is not None and (not isinstance(name, str) or "/" in name or name.startswith(".")):
            raise HistoryError(f"{path} is damaged: {key!r} is {name!r}")
    return info


def _checked_metadata(metadata: dict[str, Any], reference: dict[str, np.ndarray],
                      where: str) -> dict[str, Any]:
    """The metadata of a history, each field its readers use checked where present: the
    robot's name, its URDF (a path that, where it exists, is a regular file), the joints',
    the axes' and the units' names, the rates and counts, the impedance's, the gains' and the
    law's gain matrices (square, of the joints' or the axes' size, finite)."""

    def fail(field: str, problem: str) -> HistoryError:
        return HistoryError(f"{where} is damaged: its metadata's {field} {problem}")

    def text(field: str, optional: bool = False) -> None:
        value = metadata[field]
        if not (isinstance(value, str) and value) and not (optional and value is None):
            raise fail(field, f"must be text, got {type(value).__name__} {value!r:.60}")

    def name_list(field: str) -> int:
        value = metadata[field]
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise fail(field, f"must be a list of names, got {value!r:.60}")
        return len(value)

    def matrix(field: str, value: object, size: int | None) -> None:
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise fail(field, f"must be a square matrix of numbers, got {value!r:.60}") from None
        if isinstance(value, bool) or array.ndim != 2 or array.shape[0] != array.shape[1]:
            raise fail(field, f"must be a square matrix, got {value!r:.60}")
        if size is not None and array.shape[0] != size:
            raise fail(field, f"must be {size} x {size}, got shape {array.shape}")
        if not np.all(np.isfinite(array)):
            raise fail(field, "is not finite")

    present = metadata.keys()
    for field in ("robot", "task", "error_form", "environment"):
        if field in present:
            text(field)
    if "urdf" in present:
        text("urdf", optional=True)
        if metadata["urdf"] is not None:
            try:
                status = os.stat(metadata["urdf"])
            except (OSError, ValueError):
                status = None  # not here: a history recorded elsewhere still loads
            if status is not None and not stat.S_ISREG(status.st_mode):
                raise fail("urdf", f"{metadata['urdf']!r} is not a regular file: it is "
                           f"{check.file_kind(status.st_mode)}")  # fmt: skip
    joints = name_list("joint_names") if "joint_names" in present else None
    q_ref = reference.get("q_ref")
    if joints is not None and q_ref is not None and q_ref.ndim == 2 and q_ref.shape[1] != joints:
        raise fail("joint_names", f"name {joints} joints, its reference q_d has {q_ref.shape[1]}")
    axes = name_list("axes") if "axes" in present else None
    units = name_list("units") if "units" in present else None
    if units is not None and axes is not None and units != axes:
        raise fail("units", f"must name one unit per axis ({axes}), got {metadata['units']!r}")
    if "locked_joints" in present:
        locked = metadata["locked_joints"]
        if not isinstance(locked, dict) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in locked.values()
        ):
            raise fail("locked_joints", f"must map joint names to angles, got {locked!r:.60}")
    if "sampling_rate" in present:
        rate = metadata["sampling_rate"]
        if (isinstance(rate, bool) or not isinstance(rate, int | float)
                or not math.isfinite(rate) or rate <= 0):  # fmt: skip
            raise fail("sampling_rate", f"must be a number > 0 [Hz], got {rate!r:.60}")
    for field in ("samples", "substeps"):
        if field in present:
            count = metadata[field]
            if isinstance(count, bool) or not isinstance(count, int) or count < 1:
                raise fail(field, f"must be an integer >= 1, got {count!r:.60}")
    for field in ("Kp", "Kv"):
        if field in present:
            matrix(field, metadata[field], joints)
    if "impedance" in present:
        impedance = metadata["impedance"]
        if not isinstance(impedance, dict):
            raise fail("impedance", f"must hold Mm, Cm and Km, got {impedance!r:.60}")
        for key in ("Mm", "Cm", "Km"):
            if key not in impedance:
                raise fail("impedance", f"has no {key}")
            matrix(f"impedance {key}", impedance[key], axes)
    law = metadata.get("law")
    if law is not None and not isinstance(law, dict):
        raise fail("law", f"must be an object, got {law!r:.60}")
    if isinstance(law, dict) and isinstance(law.get("gain"), list):  # else: a gain function
        try:
            gain = np.asarray(law["gain"], dtype=float)
        except (TypeError, ValueError):
            gain = None
        if gain is None or gain.ndim not in (1, 2) or not np.all(np.isfinite(gain)):
            raise fail("law gain", f"must be a finite (n, m) matrix, got {law['gain']!r:.60}")
    return metadata


def _checked_reference(arrays: dict[str, np.ndarray], where: str) -> dict[str, np.ndarray]:
    """The reference of a history: ``time`` (N,) increasing, every array finite with N rows."""
    time_ = arrays.get("time")
    if time_ is None or time_.ndim != 1 or time_.shape[0] < 1:
        raise HistoryError(f"{where} is not an ilic history: no reference time")
    for key, value in arrays.items():
        if value.dtype.kind not in "fiub" or value.shape[:1] != time_.shape:
            raise HistoryError(
                f"{where} is damaged: reference {key!r} has shape {value.shape}, "
                f"not {time_.shape[0]} samples"
            )
        if not np.all(np.isfinite(value)):
            raise HistoryError(f"{where} is damaged: reference {key!r} is not finite")
    if time_.shape[0] > 1 and not np.all(np.diff(time_) > 0):
        raise HistoryError(f"{where} is damaged: reference time does not increase")
    return arrays


def check_save_target(path: str | os.PathLike) -> None:
    """Refuse, before a run starts, a path that :meth:`History.save` could not write: a file
    or a non-empty directory that is no history, where a history directory should go; a
    directory, where a ``.npz`` file should go; a path under a file."""
    path = Path(path)
    for parent in path.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OutputError(f"cannot save a history to {path}: {parent} is not a directory")
            break
    if _is_single_file(path):
        if path.is_dir():
            raise OutputError(f"cannot save a history to {path}: it is a directory")
        return
    if path.exists() and not path.is_dir():
        raise OutputError(f"cannot save a history to {path}: it is a file, not a directory")
    if path.is_dir() and not (path / MANIFEST).is_file() and any(path.iterdir()):
        raise OutputError(
            f"cannot save a history to {path}: the directory is not empty and holds no "
            f"ilic history ({MANIFEST})"
        )


class Checkpoints:
    """When a learning run saves its histories, one path each.

    A history directory appends each trial, so saving after every trial costs the same
    whatever the trial's number: by default (``share=None``) :meth:`after_trial` then saves
    after every trial. A single ``.npz`` file is rewritten whole (O(K²) bytes over K trials),
    so where any path is one, saves are spaced: :meth:`after_trial` saves the histories that
    changed unless less than ``(1 − share) / share`` times the last save's duration has
    passed since it ended (``share`` 0.1 by default then): saving takes at most about
    ``share`` of the run. :meth:`final` saves whatever is unsaved; callers run it at the
    end and on any exit, a signal included, so only a process killed outright loses trials.
    """

    def __init__(
        self,
        paths: Sequence[str | os.PathLike],
        share: float | None = None,
        precision: Precision = "double",
    ) -> None:
        if isinstance(paths, str | bytes | os.PathLike) or not isinstance(paths, Sequence):
            raise InputError(f"paths must be a list of history paths, got "
                             f"{type(paths).__name__} {paths!r}")  # fmt: skip
        for p in paths:
            if not isinstance(p, str | os.PathLike):
                raise InputError(f"paths must be a list of history paths, got "
                                 f"{type(p).__name__} {p!r} in it")  # fmt: skip
        if not paths:
            raise InputError("paths must name at least one history, got an empty list")
        self.paths = [Path(p) for p in paths]
        if share is None:
            share = 0.1 if any(_is_single_file(p) for p in self.paths) else 1.0
        share = check.scalar(share, "share")
        if not 0 < share <= 1:
            raise InputError(f"share must be in (0, 1], got {share}")
        if precision not in PRECISIONS:
            raise InputError(f"precision must be one of {', '.join(PRECISIONS)}, got "
                             f"{precision!r}")  # fmt: skip
        self.share, self.precision = share, precision
        self._saved: list[tuple[int, str | None, bool] | None] = [None] * len(self.paths)
        self._next_save = 0.0  # time.monotonic() after which to save again

    def saved(self) -> list[int]:
        """The trials of each history on disk after the last save (0 before any)."""
        return [0 if state is None else state[0] for state in self._saved]

    def after_trial(self, histories: Sequence[History]) -> None:
        """Save the histories if the interval since the last save has passed."""
        now = time.monotonic()
        if now >= self._next_save:
            self._save(histories, now, final=False)

    def final(self, histories: Sequence[History]) -> None:
        """Save the histories now, exactly (the run's end)."""
        self._save(histories, time.monotonic(), final=True)

    def _save(self, histories: Sequence[History], start: float, final: bool) -> None:
        """Save every changed history; one that fails does not stop the others (the first
        OSError is raised once all are tried)."""
        if len(histories) != len(self.paths):
            raise InputError(f"{len(self.paths)} paths but {len(histories)} histories")
        failed: OSError | None = None
        for b, (history, path) in enumerate(zip(histories, self.paths, strict=True)):
            state = (len(history), history.failure, final)
            saved = self._saved[b]
            # the final save also writes the exact last trial of a single-precision directory
            exact_done = saved is not None and (
                saved[2] or self.precision == "double" or _is_single_file(path)
            )
            if saved is not None and saved[:2] == state[:2] and (exact_done or not final):
                continue
            try:
                history.save(path, precision=self.precision, exact_last=final)
                self._saved[b] = state
            except OSError as error:
                failed = failed or error
        end = time.monotonic()
        self._next_save = end + (end - start) * (1 - self.share) / self.share
        if failed is not None:
            raise failed


class History:
    """The trials of a learning run, in order, with the run's description.

    ``metadata`` is JSON-serialisable (robot, task, impedance, gains, law, ...);
    ``reference`` holds arrays shared by every trial (time, X_d, Ẋ_d, Ẍ_d, q_d, q̇_d,
    and, where known, the ideal response X_e, Ẋ_e, F_e of eqs. 21–22).
    """

    def __init__(self, metadata: dict[str, Any], reference: dict[str, np.ndarray]) -> None:
        if not isinstance(metadata, dict):
            raise InputError(f"metadata must be a dict, got {type(metadata).__name__}")
        if not isinstance(reference, dict):
            raise InputError(f"reference must be a dict of arrays, got {type(reference).__name__}")
        try:
            self.metadata = strict_json.loads(strict_json.dumps(metadata))  # as after a load
        except (TypeError, ValueError) as e:
            raise InputError(f"metadata must be JSON-serialisable: {e}") from e
        self.reference = {k: np.asarray(v) for k, v in reference.items()}
        self._trials = Trials()
        self.failure: str | None = None
        self._store: _Store | None = None

    @property
    def trials(self) -> Trials:
        """The trials, in order (a loaded history's are read from disk when first used)."""
        return self._trials

    @trials.setter
    def trials(self, value: Iterable[TrialRecord]) -> None:
        self._trials = Trials(value)
        self._trials.unchanged = 0

    def __len__(self) -> int:
        return len(self._trials)

    def __getitem__(self, k: int) -> TrialRecord:
        try:
            return self._trials[k]
        except (IndexError, TypeError):
            raise InputError(
                f"trial {k} does not exist: the history has trials 0..{len(self) - 1}"
            ) from None

    def append(self, record: TrialRecord) -> None:
        """Add a trial's record at the end (in memory: :meth:`save` writes it)."""
        if not isinstance(record, TrialRecord):
            raise InputError(f"a history holds TrialRecords, got {type(record).__name__}")
        time_ = self.reference.get("time")
        if time_ is not None and record.samples != time_.shape[0]:
            raise InputError(
                f"the record has {record.samples} samples, the history's time {time_.shape[0]}"
            )
        self._trials.append(record)

    @property
    def time(self) -> np.ndarray:
        """The trials' time grid t_i [s] (N,)."""
        return self.reference["time"]

    def stacked(self, name: str) -> np.ndarray:
        """One per-sample quantity over all trials, shape (K, N, ...)."""
        if name not in TRIAL_ARRAYS:
            raise InputError(f"unknown quantity {name!r}; quantities: {', '.join(TRIAL_ARRAYS)}")
        if not len(self):
            raise InputError("the history has no trials")
        return np.stack([self._trials.column(k, name) for k in range(len(self))])

    def error_norms(
        self, quantity: str = "w", kind: NormKind = "sup", alpha: float = 1.0
    ) -> np.ndarray:
        """Per trial and per axis norms, shape (K, m), of ``quantity``: ``w``, ``w_measured``,
        ``reference_error`` (X_d − X_k) or ``ideal_error`` (X_e − X_k)."""
        if quantity == "reference_error":
            signal = self.reference["x_ref"][None] - self.stacked("x")
        elif quantity == "ideal_error":
            if "x_ideal" not in self.reference:
                raise InputError("this history has no ideal response X_e")
            signal = self.reference["x_ideal"][None] - self.stacked("x")
        else:
            signal = self.stacked(quantity)
        return norms(signal, self.time, kind, alpha)

    # -- persistence ---------------------------------------------------------
    def save(
        self, path: str | os.PathLike, *, precision: Precision = "double", exact_last: bool = True
    ) -> Path:
        """Save to a history directory (appending the trials not yet there) or, for a path
        ending in ``.npz``, to one file. ``precision="single"`` keeps the trials' float
        arrays of a directory to float32 and, with ``exact_last``, the last trial exactly
        too (a learning run's saves between trials skip that copy, its final save makes it)."""
        if not isinstance(path, str | os.PathLike):
            raise InputError(f"path: a history's path must be a path, got {type(path).__name__} "
                             f"{path!r}")  # fmt: skip
        path = Path(path)
        if precision not in PRECISIONS:
            raise InputError(f"precision must be one of {', '.join(PRECISIONS)}, got "
                             f"{precision!r}")  # fmt: skip
        if _is_single_file(path):
            return self._save_single_file(path)
        return self._save_directory(path, precision, exact_last)

    def _info(self) -> dict[str, Any]:
        return {"metadata": self.metadata, "trials": len(self), "failure": self.failure}

    def _save_single_file(self, path: Path) -> Path:
        arrays: dict[str, np.ndarray] = {f"reference/{k}": v for k, v in self.reference.items()}
        for name in TRIAL_ARRAYS:
            if len(self) and getattr(self[0], name, None) is not None:
                arrays[f"trials/{name}"] = self.stacked(name)
        info = {**self._info(), "format": SINGLE_FILE_FORMAT}
        arrays["metadata.json"] = np.frombuffer(strict_json.dumps(info).encode(), np.uint8)
        return save_npz_atomically(path, arrays, compressed=True)

    def _save_directory(self, folder: Path, precision: str, exact_last: bool) -> Path:
        on_disk: dict[str, Any] | None = None
        if (folder / MANIFEST).is_file():
            try:
                on_disk = _read_manifest(folder)
            except HistoryError:
                on_disk = None  # damaged: written anew below
        else:
            check_save_target(folder)
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(f"cannot save a history to {folder}: {e.strerror or e}") from e
        store = self._store
        appending = (
            store is not None
            and store.folder == folder.resolve()
            and store.precision == precision
            and on_disk is not None
            and on_disk["run"] == store.run
            and on_disk["trials"] == store.count
            and store.count <= self._trials.unchanged
        )
        if not appending or not store.cleaned:  # once per run and process
            remove_stale_temporaries(folder, folder=True)
        if not appending:
            store = _Store(folder.resolve(), secrets.token_hex(4), 0, precision, "", None)
        assert store is not None
        reference_name = f"reference-{_reference_hash(self.reference)}.npz"
        if reference_name != store.reference:
            save_npz_atomically(folder / reference_name, self.reference, compressed=True)
        for k in range(store.count, len(self)):
            name = f"trial-{k:06d}-{store.run}.zip"
            _write_trial_file(folder / name, self._trials[k], k, precision)
        latest = None
        if precision == "single" and exact_last and len(self):
            latest = f"latest-{store.run}-{len(self) - 1:06d}.zip"
            if latest != store.latest:
                _write_trial_file(folder / latest, self._trials[-1], len(self) - 1, "double")
        manifest = {"format": FORMAT, "run": store.run, **self._info(), "precision": precision,
                    "reference": reference_name, "latest": latest}  # fmt: skip
        text = strict_json.dumps(manifest, indent=1)
        write_atomically(folder / MANIFEST, lambda s: s.write(text.encode()), clean=False)
        previous = (store.reference, store.latest)
        if appending:  # drop what the manifest no longer names
            for old in previous:
                if old and old not in (reference_name, latest):
                    with contextlib.suppress(OSError):  # a cleanup: the history is written
                        (folder / old).unlink(missing_ok=True)
        else:
            _remove_unnamed(folder, store.run, len(self), reference_name, latest)
        self._store = _Store(folder.resolve(), store.run, len(self), precision, reference_name,
                             latest)  # fmt: skip
        self._store.cleaned = True
        self._trials.unchanged = len(self)
        return folder

    @classmethod
    def load(cls, path: str | os.PathLike) -> History:
        """Read a history directory or ``.npz`` file written by :meth:`save` (or by earlier
        releases); a missing or damaged one is a HistoryError that says what is wrong."""
        if not isinstance(path, str | os.PathLike):
            raise InputError(f"a history's path must be a path, got {type(path).__name__} {path!r}")
        path = Path(path)
        if path.is_dir():
            return cls._load_directory(path)
        if not path.exists():
            raise HistoryError(f"history file not found: {path}")
        return cls._load_single_file(path)

    @classmethod
    def _load_directory(cls, folder: Path) -> History:
        info = _read_manifest(folder)
        where = str(folder)
        reference_file = folder / info["reference"]
        if os.path.lexists(reference_file):  # else: "no reference.npz" below
            check_regular_file(reference_file, "history reference", HistoryError, factor=1)
            check_archive_budget(reference_file, "history reference", HistoryError)
        try:
            with np.load(reference_file, allow_pickle=False) as archive:
                reference = {key: archive[key] for key in archive.files}
        except FileNotFoundError:
            raise HistoryError(f"{where} is damaged: no {reference_file.name}") from None
        except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
            raise HistoryError(f"{where} is damaged: {reference_file.name}: {e}") from e
        reference = _checked_reference(reference, where)
        history = cls(_checked_metadata(info["metadata"], reference, where), reference)
        history.failure = info.get("failure")
        count, run, time_ = info["trials"], info["run"], history.time
        items = []
        for k in range(count):
            trial_file = folder / f"trial-{k:06d}-{run}.zip"
            if not trial_file.is_file():
                raise HistoryError(f"{where} is truncated: it names {count} trials, trial {k} "
                                   f"({trial_file.name}) is missing")  # fmt: skip
            items.append(_StoredTrial(trial_file, time_, k))
        if info.get("latest") and count:
            exact = folder / info["latest"]
            if not exact.is_file():
                raise HistoryError(f"{where} is truncated: {exact.name} is missing")
            items[-1] = _StoredTrial(exact, time_, count - 1)
        history._trials = Trials(items)
        latest = info.get("latest")
        history._store = _Store(folder.resolve(), run, count, info["precision"], info["reference"],
                                latest)  # fmt: skip
        return history

    @classmethod
    def _load_single_file(cls, path: Path) -> History:
        contents, info = load_npz_with_info(path, "metadata.json", "history file", "ilic history")
        if not isinstance(info.get("metadata"), dict):
            raise HistoryError(f"{path} is damaged: its metadata is not an object")
        count = info.get("trials")
        if not isinstance(count, int) or isinstance(count, bool) or count < 0:
            raise HistoryError(f"{path} is damaged: trial count {count!r}")
        if not isinstance(info.get("failure"), str | None):
            raise HistoryError(f"{path} is damaged: 'failure' is not text")
        reference = {
            k.removeprefix("reference/"): v
            for k, v in contents.items()
            if k.startswith("reference/")
        }
        reference = _checked_reference(reference, str(path))
        history = cls(_checked_metadata(info["metadata"], reference, str(path)), reference)
        history.failure = info.get("failure")
        if count:
            # histories written before the sensors' readings were recorded: exact sensing
            for name, true in (("q_measured", "q"), ("force_measured", "force")):
                if f"trials/{name}" not in contents and f"trials/{true}" in contents:
                    contents[f"trials/{name}"] = contents[f"trials/{true}"]
            required = [n for n in TRIAL_ARRAYS if n not in OPTIONAL_ARRAYS]
            missing = [n for n in required if f"trials/{n}" not in contents]
            if missing:
                raise HistoryError(f"{path} is truncated: no trial arrays {', '.join(missing)}")
            samples = history.time.shape[0]
            stacks = {n: contents[f"trials/{n}"] for n in TRIAL_ARRAYS if f"trials/{n}" in contents}
            for name, stack in stacks.items():
                if stack.ndim < 2 or stack.shape[0] < count or stack.shape[1] != samples:
                    raise HistoryError(
                        f"{path} is damaged: trials/{name} has shape {stack.shape}, not "
                        f"{count} trials of {samples} samples"
                    )
                _check_finite(name, stack[:count], f"{path} is damaged: trials/{name}", trials=True)
            for k in range(count):
                values = {name: stack[k] for name, stack in stacks.items()}
                try:
                    history.append(TrialRecord(time=history.time, **values))
                except (TypeError, InputError) as e:
                    raise HistoryError(f"{path} is damaged: {e}") from e
        history._trials.unchanged = 0
        return history


def _remove_unnamed(folder: Path, run: str, count: int, reference: str, latest: str | None) -> None:
    """After a history is written anew: remove the files of earlier runs in its directory."""
    keep = {MANIFEST, reference, latest}
    for entry in folder.iterdir():
        name = entry.name
        ours = name.startswith(("trial-", "latest-", "reference-"))
        if not ours or name in keep:
            continue
        if name.startswith("trial-") and name.endswith(f"-{run}.zip"):
            try:
                if int(name.split("-")[1]) < count:
                    continue
            except ValueError:
                pass
        with contextlib.suppress(OSError):  # a cleanup: the history is written
            entry.unlink(missing_ok=True)

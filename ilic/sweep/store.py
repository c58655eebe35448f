"""A sweep's results: one row per point in a Parquet file (pyarrow) or a CSV file, with the
sweep's identity in the file (Parquet: the schema's metadata; CSV: a first ``#`` line).

The file is rewritten whole and atomically as rows arrive (at most about a tenth of the
time goes to writing), so a sweep stopped at any moment leaves a complete file with every
row written so far, and a rerun skips those points. A file whose identity differs (another
base experiment, K, axes or outcome rule: :meth:`ilic.sweep.spec.Sweep.identity`) is
refused: the points of two questions are never mixed.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from ilic.errors import SweepError
from ilic.io.files import check_regular_file, write_atomically
from ilic.io.strict_json import dumps as strict_json
from ilic.io.strict_json import jsonable as strict

FORMATS = (".parquet", ".csv")
METADATA_KEY = b"ilic.sweep"
CSV_PREFIX = "# ilic.sweep "


@dataclass
class SweepResults:
    """The rows of a results file and the sweep they belong to (``metadata``: ``identity``,
    ``fingerprint``, ``sweep`` — :meth:`ilic.sweep.spec.Sweep.describe` —, ``ilic``)."""

    path: Path
    metadata: dict[str, Any]
    rows: list[dict[str, Any]] = field(default_factory=list)

    @property
    def keys(self) -> set[str]:
        """The keys of the points in the results."""
        return {row["key"] for row in self.rows}

    @property
    def axes(self) -> list[dict[str, Any]]:
        """The sweep's axes, as its metadata describes them."""
        return self.metadata["sweep"]["axes"]

    def column(self, name: str) -> list[Any]:
        """One column of every row (None where a row has none)."""
        return [row.get(name) for row in self.rows]

    def counts(self) -> dict[str, int]:
        """How many rows have each outcome."""
        from ilic.sweep.point import OUTCOMES

        return {o: sum(1 for row in self.rows if row.get("outcome") == o) for o in OUTCOMES}


def check_format(path: str | os.PathLike) -> Path:
    """``path`` if it ends in .parquet or .csv, else SweepError."""
    if not isinstance(path, str | os.PathLike):
        raise SweepError(f"a results file must be a path, got {type(path).__name__} {path!r}")
    path = Path(path)
    if path.suffix.lower() not in FORMATS:
        raise SweepError(f"results file must end in .parquet or .csv, got {path}")
    return path


def read_results(path: str | os.PathLike, rows: bool = True) -> SweepResults:
    """Read a results file written by a sweep (SweepError if it is not one, or, with
    ``rows``, if a row is damaged: :func:`check_rows`)."""
    path = check_format(path)
    check_regular_file(path, "results file", SweepError)
    try:
        results = _read_parquet(path) if path.suffix.lower() == ".parquet" else _read_csv(path)
        return check_rows(results) if rows else results
    except SweepError:
        raise
    except Exception as e:  # a damaged or foreign file
        raise SweepError(f"{path} is not a sweep's results file: {e}") from e


def _read_parquet(path: Path) -> SweepResults:
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        raise SweepError(f"{path} is not a sweep's results file (no ilic.sweep metadata)")
    return SweepResults(path, json.loads(raw), table.to_pylist())


def _read_csv(path: Path) -> SweepResults:
    with path.open(newline="") as handle:
        first = handle.readline()
        if not first.startswith(CSV_PREFIX):
            raise SweepError(f"{path} is not a sweep's results file (no '{CSV_PREFIX.strip()}' "
                             "first line)")  # fmt: skip
        metadata = json.loads(first[len(CSV_PREFIX) :])
        if not isinstance(metadata, dict):
            raise SweepError(f"{path}, line 1: the sweep's metadata is not a JSON object")
        types = metadata.get("columns", {})
        reader = csv.DictReader(handle)
        rows = []
        for row in reader:
            if None in row or None in row.values():  # more or fewer values than the header
                raise SweepError(f"{path}, line {reader.line_num + 1}: not one value per column "
                                 "of the header (truncated?)")  # fmt: skip
            try:
                rows.append({name: _parsed(value, types.get(name, "str"))
                             for name, value in row.items()})  # fmt: skip
            except ValueError as e:
                raise SweepError(f"{path}, line {reader.line_num + 1}: {e}") from None
    return SweepResults(path, metadata, rows)


def check_rows(results: SweepResults) -> SweepResults:
    """The results, unless their metadata names no axes or a row lacks its key or an axis'
    value, has a non-finite one, an unknown outcome or repeats a point (SweepError naming
    the row)."""
    from ilic.sweep.point import OUTCOMES

    path, metadata = results.path, results.metadata
    first_row_line = 3 if path.suffix.lower() == ".csv" else None  # after the # and header lines
    axes = metadata.get("sweep", {}).get("axes") if isinstance(metadata, dict) else None
    if not isinstance(axes, list) or not all(
        isinstance(a, dict) and isinstance(a.get("name"), str) for a in axes
    ):
        raise SweepError(f"{path} is not a sweep's results file (its metadata names no axes)")
    seen: set[str] = set()
    for number, row in enumerate(results.rows):
        where = f"{path}, line {first_row_line + number}" if first_row_line else (
            f"{path}, row {number}")  # fmt: skip
        key = row.get("key")
        if not isinstance(key, str) or not key:
            raise SweepError(f"{where}: no point key")
        if key in seen:
            raise SweepError(f"{where}: point {key} again (a sweep writes one row a point)")
        seen.add(key)
        if row.get("outcome") is not None and row["outcome"] not in OUTCOMES:
            known = ", ".join(OUTCOMES)
            raise SweepError(f"{where}: outcome {row['outcome']!r} is none of {known}")
        for axis in axes:
            value = row.get(axis["name"])
            if value is None:
                raise SweepError(f"{where}: no value of axis {axis['name']!r}")
            if isinstance(value, float) and not math.isfinite(value):
                raise SweepError(f"{where}: axis {axis['name']!r} is {value}")
    return results


def _parsed(text: str, kind: str) -> Any:
    if text == "":
        return None
    if kind == "int":
        return int(text)
    if kind == "float":
        return float(text)
    if kind == "bool":
        return text == "true"
    return text


class ResultsStore:
    """The results file of one sweep, opened for adding rows (module docstring)."""

    def __init__(self, path: str | os.PathLike, metadata: dict[str, Any], share: float = 0.1):
        self.path = check_format(path)
        self.metadata = metadata
        self.results = SweepResults(self.path, metadata)
        self.share = share
        self._unsaved = 0
        self._next = 0.0

    @classmethod
    def open(cls, path: str | os.PathLike, metadata: dict[str, Any]) -> ResultsStore:
        """The store at ``path``: the rows already there if it holds this sweep's points
        (same fingerprint), SweepError if it holds another sweep's."""
        store = cls(path, metadata)
        if store.path.exists():
            existing = read_results(store.path, rows=False)
            theirs = existing.metadata.get("fingerprint")
            if theirs != metadata["fingerprint"]:
                raise SweepError(
                    f"{store.path} holds the points of another sweep "
                    f"({existing.metadata.get('sweep', {}).get('name')!r}: "
                    f"{_difference(existing.metadata.get('identity', {}), metadata['identity'])}"
                    "); refusing to mix them: give this sweep another results file"
                )
            store.results.rows = check_rows(existing).rows
        return store

    @property
    def keys(self) -> set[str]:
        """The keys of the points already written."""
        return self.results.keys

    def add(self, row: dict[str, Any]) -> None:
        """Add a row (replacing an earlier row of the same point) and write if it is time."""
        rows = [r for r in self.results.rows if r["key"] != row["key"]]
        rows.append(strict(row))
        self.results.rows = rows
        self._unsaved += 1
        if time.monotonic() >= self._next:
            self.flush()

    def flush(self) -> None:
        """Write every row now (nothing to do if none is unsaved)."""
        if not self._unsaved and self.path.exists():
            return
        began = time.monotonic()
        if self.path.suffix.lower() == ".parquet":
            write_atomically(self.path, self._write_parquet)
        else:
            write_atomically(self.path, self._write_csv)
        self._unsaved = 0
        end = time.monotonic()
        self._next = end + (end - began) * (1 - self.share) / self.share

    def _columns(self) -> list[str]:
        names: dict[str, None] = {}
        for row in self.results.rows:
            names.update(dict.fromkeys(row))
        return list(names)

    def _write_parquet(self, stream: BinaryIO) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        names = self._columns()
        arrays = {}
        for name in names:
            values = [row.get(name) for row in self.results.rows]
            try:
                arrays[name] = pa.array(values)
            except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed kinds: kept as text
                arrays[name] = pa.array([None if v is None else str(v) for v in values])
        table = pa.table(arrays) if names else pa.table({"key": pa.array([], pa.string())})
        table = table.replace_schema_metadata({METADATA_KEY: strict_json(self.metadata)})
        pq.write_table(table, stream)

    def _write_csv(self, stream: BinaryIO) -> None:
        names = self._columns() or ["key"]
        types = {name: _kind([row.get(name) for row in self.results.rows]) for name in names}
        buffer = io.StringIO()
        buffer.write(CSV_PREFIX + strict_json({**self.metadata, "columns": types}) + "\n")
        writer = csv.DictWriter(buffer, fieldnames=names, lineterminator="\n")
        writer.writeheader()
        for row in self.results.rows:
            writer.writerow({name: _text(row.get(name)) for name in names})
        stream.write(buffer.getvalue().encode())


def _kind(values: list[Any]) -> str:
    kinds = {type(v) for v in values if v is not None}
    if kinds == {bool}:
        return "bool"
    if kinds == {int}:
        return "int"
    if kinds and kinds <= {int, float}:
        return "float"
    return "str"


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _difference(theirs: dict[str, Any], ours: dict[str, Any]) -> str:
    """What differs between two sweeps' identities, in a few words."""
    if theirs.get("format") != ours.get("format"):
        return f"results format {theirs.get('format')!r}, this sweep writes {ours.get('format')!r}"
    if theirs.get("axes") != ours.get("axes"):
        names = [a.get("name") for a in theirs.get("axes", [])]
        mine = [a.get("name") for a in ours.get("axes", [])]
        return f"its axes are {', '.join(map(str, names))}; this sweep's are {', '.join(mine)}"
    if theirs.get("growth_tolerance") != ours.get("growth_tolerance"):
        return (f"its growth_tolerance is {theirs.get('growth_tolerance')}, this sweep's "
                f"{ours.get('growth_tolerance')}")  # fmt: skip
    a, b = _flat(theirs.get("experiment", {})), _flat(ours.get("experiment", {}))
    keys = sorted(k for k in a.keys() | b.keys() if a.get(k) != b.get(k))
    shown = [f"{k} {_short(a.get(k))} here, {_short(b.get(k))} in this sweep" for k in keys[:3]]
    more = f" and {len(keys) - 3} more" if len(keys) > 3 else ""
    return "its experiment differs: " + "; ".join(shown) + more


def _flat(data: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for name, value in data.items():
        if isinstance(value, dict):
            out.update({f"{name}.{key}": item for key, item in value.items()})
        else:
            out[name] = value
    return out


def _short(value: Any) -> str:
    text = "absent" if value is None else json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."

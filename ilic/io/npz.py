"""Atomic ``.npz`` files with a JSON document inside: histories and learner states."""

from __future__ import annotations

import math
import os
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ilic._validation import within_budget
from ilic.errors import HistoryError, IlicError
from ilic.io import strict_json
from ilic.io.files import check_regular_file, write_atomically

#: Memory that reading an archive's JSON document takes per byte of it, at most [bytes].
JSON_PARSE_FACTOR = 16
_HEADER_READERS = {
    (1, 0): np.lib.format.read_array_header_1_0,
    (2, 0): np.lib.format.read_array_header_2_0,
}


def save_npz_atomically(
    path: str | os.PathLike, arrays: dict[str, np.ndarray], *, compressed: bool = False
) -> Path:
    """np.savez (``compressed``: np.savez_compressed) through
    :func:`ilic.io.files.write_atomically`: a reader never sees a half-written file, and a
    failure leaves any previous file untouched (an OutputError says why)."""
    save = np.savez_compressed if compressed else np.savez
    return write_atomically(path, lambda stream: save(stream, **arrays))


def load_npz_with_info(
    path: str | os.PathLike, info_name: str, missing: str, kind: str
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The arrays and the JSON object ``info_name`` of a file written by
    :func:`save_npz_atomically`. A missing file ("``missing`` not found"), one that is not a
    regular file, a truncated or damaged one, or one without ``info_name`` (or whose
    ``info_name`` is not a JSON object) is a HistoryError naming ``kind``; arrays beyond the
    memory budget are a BudgetError (:func:`check_archive_budget`)."""
    path = Path(path)
    check_regular_file(path, missing, HistoryError, factor=1)
    try:
        with path.open("rb") as stream:
            start = stream.read(4)
    except OSError as e:
        raise HistoryError(f"cannot read {path}: {e.strerror or e}") from e
    if start and not start.startswith(b"PK"):  # numpy would try it as a pickle
        raise HistoryError(f"{path} is not a valid {kind}: not an .npz archive")
    check_archive_budget(path, kind, HistoryError)
    try:
        with np.load(path, allow_pickle=False) as archive:
            if not hasattr(archive, "files"):
                raise HistoryError(f"{path} is not a valid {kind}: not an .npz archive")
            arrays = {key: archive[key] for key in archive.files}
        if info_name not in arrays:
            raise HistoryError(f"{path} is not a valid {kind}: no {info_name} inside")
        info = strict_json.loads(arrays.pop(info_name).tobytes().decode())
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as e:
        raise HistoryError(f"{path} is not a readable {kind} (truncated?): {e}") from e
    if not isinstance(info, dict):
        raise HistoryError(
            f"{path} is not a valid {kind}: its {info_name} holds a {type(info).__name__}, "
            "not an object"
        )
    return arrays, info


def check_archive_budget(path: str | os.PathLike, what: str, error: type[IlicError]) -> None:
    """Refuse a zip archive of ``.npy`` arrays (an ``.npz``, a history's trial) whose arrays,
    as their headers declare them (shape x item size; numpy allocates that before reading),
    or whose other members, uncompressed, are beyond the memory budget (a BudgetError). A
    damaged archive is ``error``; a file that is not an archive is left to its reader."""
    total = 0.0
    try:
        with zipfile.ZipFile(path) as archive:
            for info in archive.infolist():
                if not info.filename.endswith(".npy"):
                    total += info.file_size * JSON_PARSE_FACTOR
                    continue
                with archive.open(info) as member:
                    version = np.lib.format.read_magic(member)
                    read = _HEADER_READERS.get(version)
                    if read is None:  # a later format: its size uncompressed
                        total += info.file_size
                        continue
                    shape, _, dtype = read(member)
                total += math.prod(shape) * dtype.itemsize
    except zipfile.BadZipFile:
        return
    except (OSError, ValueError, EOFError) as e:
        raise error(f"{path} is not a readable {what} (truncated?): {e}") from e
    within_budget(total, f"reading {what} {path}")

"""Files that are never half-written: atomic replacement, the temporary files a killed writer
leaves, and exclusive locks.

Every file ilic writes goes through :func:`write_atomically`: the bytes go to a temporary
file beside the target, named ``.NAME.PID.RANDOM.ilic-tmp``, which is flushed to disk and
then renamed over the target, so a reader sees the old file or the new one, never a part.
(A NAME too long for that within the filesystem's 255-byte limit is shortened to its start
and a hash of the whole.) A writer that is killed outright (SIGKILL, power loss) leaves its
temporary file behind; the next write to the same target removes those whose process no
longer runs (and the ``NAMEXXXXXXXX.tmp`` files of earlier ilic releases once they are an
hour old).

Every file ilic reads goes through :func:`read_regular_file` (from :mod:`ilic._validation`,
where the modules below ``ilic.io`` find it too): a FIFO, a device, a socket or a
directory is refused before it is opened for reading (it could hang or never end), and so is
a file whose size, times the memory its parsing takes, is beyond the memory budget.
"""

from __future__ import annotations

import csv
import errno
import hashlib
import os
import re
import secrets
import stat
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

from ilic._validation import TEXT_PARSE_FACTOR as TEXT_PARSE_FACTOR
from ilic._validation import check_regular_file as check_regular_file
from ilic._validation import file_kind, read_regular_file, within_budget
from ilic.errors import IlicError, LockError, OutputError

#: The suffix of ilic's temporary files.
TEMPORARY_SUFFIX = ".ilic-tmp"
#: Age after which a temporary file of an earlier release (no process id) is stale [s].
LEGACY_TEMPORARY_AGE = 3600.0
#: The suffix of a lock file beside the file it locks (:func:`exclusive_lock`).
LOCK_SUFFIX = ".lock"
#: The longest file name [bytes] (NAME_MAX of Linux's and macOS's filesystems).
NAME_MAX = 255
#: Room that ``.``, ``.PID.RANDOM`` and the suffix take in a temporary name [bytes]: a process
#: id of up to 10 digits and 8 hexadecimal digits.
_TEMPORARY_ROOM = 1 + 1 + 10 + 1 + 8 + len(TEMPORARY_SUFFIX)


def temporary_stem(name: str) -> str:
    """The NAME part of the temporary names of writes to a file called ``name``: ``name``
    itself, or when a temporary name would exceed :data:`NAME_MAX`, its start and ``~`` and
    16 hexadecimal digits of its sha256 (the same for every write to that name)."""
    encoded = os.fsencode(name)
    if len(encoded) + _TEMPORARY_ROOM <= NAME_MAX:
        return name
    digest = hashlib.sha256(encoded).hexdigest()[:16]
    room = NAME_MAX - _TEMPORARY_ROOM - 1 - len(digest)
    return f"{os.fsdecode(encoded[:room])}~{digest}"


def temporary_path(path: Path) -> Path:
    """A fresh temporary name beside ``path``: ``.NAME.PID.RANDOM.ilic-tmp`` (NAME:
    :func:`temporary_stem`)."""
    stem = temporary_stem(path.name)
    return path.with_name(f".{stem}.{os.getpid()}.{secrets.token_hex(4)}{TEMPORARY_SUFFIX}")


def _unlink_quietly(path: Path) -> None:
    """Remove ``path`` if it is there; a cleanup never raises an error of its own (on a
    read-only filesystem the file was never made)."""
    try:
        os.unlink(path)
    except OSError:
        pass


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def remove_stale_temporaries(path: Path, *, folder: bool = False) -> list[Path]:
    """Remove the temporary files of writes to ``path`` (with ``folder``: to any file in the
    folder ``path``) whose writer is gone; returns them."""
    stem = ".+" if folder else re.escape(temporary_stem(path.name))
    ours = re.compile(rf"\.{stem}\.(\d+)\.[0-9a-f]+{re.escape(TEMPORARY_SUFFIX)}")
    legacy = re.compile(rf"{'.+' if folder else re.escape(path.name)}[a-z0-9_]{{8}}\.tmp")
    path = path / "_" if folder else path
    removed = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        match = ours.fullmatch(entry.name)
        try:
            stale = (
                (int(match.group(1)) != os.getpid() and not _running(int(match.group(1))))
                if match
                else bool(legacy.fullmatch(entry.name))
                and now - entry.stat().st_mtime > LEGACY_TEMPORARY_AGE
            )
            if stale:
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except OSError:
            continue  # gone already, or not ours to remove
    return removed


def _sync_directory(folder: Path) -> None:
    """Make a rename in ``folder`` durable (where the system allows it)."""
    try:
        handle = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(handle)
    except OSError:
        pass
    finally:
        os.close(handle)


def refuse_special_output(path: str | os.PathLike) -> None:
    """An OutputError if ``path`` exists and is not a regular file: a directory, or a FIFO, a
    device or a socket, which the rename of an atomic write would replace by a file (as
    root, ``/dev/null`` itself)."""
    try:
        status = os.stat(path)
    except (OSError, ValueError):
        return
    if stat.S_ISDIR(status.st_mode):
        raise OutputError(f"cannot write {path}: it is a directory")
    if not stat.S_ISREG(status.st_mode):
        raise OutputError(f"cannot write {path}: it is {file_kind(status.st_mode)}, not a regular "
                          "file (an output replaces its file whole)")  # fmt: skip


def prepare_parent(path: Path) -> None:
    """Create ``path``'s folder if needed; an OutputError if it cannot be a file's place
    (:func:`refuse_special_output`)."""
    refuse_special_output(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError as e:
        raise OutputError(f"cannot write {path}: {e.filename} is not a directory") from e
    except OSError as e:
        raise OutputError(f"cannot write {path}: {e.strerror or e}") from e


def check_writable_place(path: str | os.PathLike, *, folder: bool = False) -> None:
    """Refuse, before anything is computed, a file (or, with ``folder``, a folder) that could
    not be written at ``path``: a file output that is not a regular file
    (:func:`refuse_special_output`), a file where a folder of its path should be, or a
    nearest existing folder in which nothing can be made (a read-only filesystem, ``/proc``,
    no permission). That folder is probed with a temporary file removed at once; nothing
    else is made (the missing folders are made when the output is written). An
    OutputError names the path."""
    path = Path(path)
    if not folder:
        refuse_special_output(path)
    place = path if folder else path.parent
    while not os.path.lexists(place) and place != place.parent:
        place = place.parent
    if not place.is_dir():
        raise OutputError(f"cannot write {path}: {place} is not a directory")
    probe = temporary_path(place / "probe")
    try:
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
    except OSError as e:
        raise OutputError(f"cannot write {path}: {e.strerror or e} (in {place})") from None
    _unlink_quietly(probe)


def names_a_folder(text: str) -> bool:
    """Whether the path ``text`` can only name a folder: it ends in ``/`` (or ``/.``,
    ``/..``), which :class:`pathlib.Path` drops (``out/`` would be written as a file
    ``out``)."""
    last = text.replace(os.sep, "/").rsplit("/", 1)[-1]
    return last in ("", ".", "..")


def make_folder(path: str | os.PathLike) -> Path:
    """Create the output folder ``path`` (and its parents) if needed; an OutputError naming
    it if it cannot be made (a read-only filesystem, a file in its place, ``/proc``)."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError as e:
        raise OutputError(f"cannot make the folder {path}: {e.filename} is not a folder") from e
    except OSError as e:
        raise OutputError(f"cannot make the folder {path}: {e.strerror or e}") from e
    return path


def write_atomically(
    path: str | os.PathLike,
    write: Callable[[BinaryIO], object],
    *,
    durable: bool = True,
    clean: bool = True,
) -> Path:
    """Write a file through ``write(stream)`` into a temporary file beside ``path``, flush it
    to disk (``durable``) and rename it over ``path``. A failure or an interruption leaves
    any previous file untouched and no temporary file; an OSError is an OutputError.
    ``clean`` first removes the stale temporary files of earlier writes to ``path`` (it
    lists the folder: a history that appends trials cleans once per run instead)."""
    if isinstance(path, str) and names_a_folder(path):
        raise OutputError(f"cannot write {path}: it names a folder, not a file")
    path = Path(path)
    prepare_parent(path)
    if clean:
        remove_stale_temporaries(path)
    temporary = temporary_path(path)
    try:
        handle = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        with os.fdopen(handle, "wb") as stream:
            write(stream)
            stream.flush()
            if durable:
                os.fsync(stream.fileno())
        os.replace(temporary, path)
    except OSError as e:
        _unlink_quietly(temporary)
        reason = e.strerror or str(e)
        if e.errno == errno.EISDIR:
            reason = "it is a directory"
        raise OutputError(f"cannot write {path}: {reason}") from e
    except BaseException:
        _unlink_quietly(temporary)
        raise
    if durable:
        _sync_directory(path.parent)
    return path


def write_text_atomically(path: str | os.PathLike, text: str) -> Path:
    """:func:`write_atomically` for UTF-8 text."""
    data = text.encode()
    return write_atomically(path, lambda stream: stream.write(data))


@contextmanager
def exclusive_lock(path: str | os.PathLike, what: str) -> Iterator[Path]:
    """Hold an exclusive lock on ``path`` (through ``PATH.lock`` beside it, which stays) for
    the ``with`` block; a LockError at once if another process holds it. The lock is
    released when the block ends or the process dies (``fcntl.flock``)."""
    import fcntl

    path = Path(path)
    lock = path.with_name(path.name + LOCK_SUFFIX)
    try:
        handle = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as e:
        raise OutputError(f"cannot lock {path}: cannot open {lock}: {e.strerror or e}") from e
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise LockError(
                f"{what} {path} is in use by another process (it holds {lock}); "
                "run one step at a time"
            ) from None
        yield lock
    finally:
        os.close(handle)


@contextmanager
def staged_write(path: str | os.PathLike, data: bytes) -> Iterator[Callable[[], Path]]:
    """Write ``data`` now to a temporary file beside ``path``, flushed to disk, and yield
    ``commit()``, which renames it over ``path`` (durably). Until then ``path`` is untouched:
    a caller writes another file between the two (a state before the output it commits) so
    that a kill leaves at most this temporary behind, which the next write to ``path``
    removes. Leaving the block without ``commit()`` removes the temporary; an OSError is an
    OutputError naming ``path``."""
    path = Path(path)
    prepare_parent(path)
    remove_stale_temporaries(path)
    temporary = temporary_path(path)
    committed = False

    def fail(error: OSError) -> OutputError:
        reason = "it is a directory" if error.errno == errno.EISDIR else error.strerror
        return OutputError(f"cannot write {path}: {reason or error}")

    def commit() -> Path:
        nonlocal committed
        try:
            os.replace(temporary, path)
        except OSError as e:
            raise fail(e) from e
        committed = True
        _sync_directory(path.parent)
        return path

    try:
        try:
            handle = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            with os.fdopen(handle, "wb") as stream:
                stream.write(data)
                stream.flush()
                os.fsync(stream.fileno())
        except OSError as e:
            raise fail(e) from e
        yield commit
    finally:
        if not committed:
            try:
                temporary.unlink(missing_ok=True)
            except OSError:
                pass  # a read-only folder: nothing was written there


#: Memory that holding one byte of a CSV file takes while its rows are parsed one at a time
#: [bytes]: the bytes read and their text; the arrays the rows fill are sized apart
#: (:attr:`CsvRows.lines`). Read as a list of rows of strings, a log takes 10 to 20 times
#: its size.
CSV_TEXT_FACTOR = 2
#: Memory of one parsed CSV cell [bytes]: a float64.
CSV_CELL_BYTES = 8
_LINE = re.compile(r"[^\r\n]*(?:\r\n|\r|\n|$)")


class CsvRows:
    """The rows of a CSV file's text, parsed as they are iterated (one at a time: a file read
    as a list of rows of strings takes 10 to 20 times its size). ``lines`` bounds how many
    rows there are, for sizing what they fill; a malformed row is ``error`` naming ``path``
    when it is reached."""

    def __init__(self, text: str, path: str | os.PathLike, error: type[IlicError]) -> None:
        self.text, self.path, self.error = text, path, error
        self.lines = text.count("\n") + text.count("\r") + 1

    def _physical_lines(self) -> Iterator[str]:
        """The text's lines with their ends (``\\n``, ``\\r\\n`` or ``\\r``)."""
        for match in _LINE.finditer(self.text):
            if match.end() > match.start():
                yield match.group()

    def __iter__(self) -> Iterator[list[str]]:
        try:
            yield from csv.reader(self._physical_lines())
        except csv.Error as e:
            raise self.error(f"{self.path} is not a readable CSV file: {e}") from None

    def within_budget(self, columns: int, what: str) -> None:
        """Refuse to parse the rows into ``columns`` floats each if that is beyond the memory
        budget, before anything is allocated."""
        estimate = CSV_CELL_BYTES * self.lines * columns
        within_budget(estimate, f"{what} {self.path} ({self.lines} lines x {columns} columns)")


def read_csv_rows(path: str | os.PathLike, what: str, error: type[IlicError]) -> CsvRows:
    """The rows of a UTF-8 CSV file (a leading byte-order mark, as spreadsheets write, is
    dropped), read through :func:`read_regular_file`; a file that is not UTF-8 text is
    ``error``."""
    data = read_regular_file(path, what, error, factor=CSV_TEXT_FACTOR)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise error(
            f"{path} is not a text (UTF-8) CSV file: byte {e.start} is {e.object[e.start]:#x}"
        ) from None
    del data
    return CsvRows(text, path, error)

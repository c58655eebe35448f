"""Files that are never half-written: atomic replacement, the temporary files a killed writer
leaves, and exclusive locks.

Every file ilic writes goes through :func:`write_atomically`: the bytes go to a temporary
file beside the target, named ``.NAME.PID.RANDOM.ilic-tmp``, which is flushed to disk and
then renamed over the target, so a reader sees the old file or the new one, never a part.
A writer that is killed outright (SIGKILL, power loss) leaves its temporary file behind;
the next write to the same target removes those whose process no longer runs (and the
``NAMEXXXXXXXX.tmp`` files of earlier ilic releases once they are an hour old).
"""

from __future__ import annotations

import errno
import os
import re
import secrets
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

from ilic.errors import LockError, OutputError

#: The suffix of ilic's temporary files.
TEMPORARY_SUFFIX = ".ilic-tmp"
#: Age after which a temporary file of an earlier release (no process id) is stale [s].
LEGACY_TEMPORARY_AGE = 3600.0


def temporary_path(path: Path) -> Path:
    """A fresh temporary name beside ``path``: ``.NAME.PID.RANDOM.ilic-tmp``."""
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}{TEMPORARY_SUFFIX}")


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
    name = ".+" if folder else re.escape(path.name)
    ours = re.compile(rf"\.{name}\.(\d+)\.[0-9a-f]+{re.escape(TEMPORARY_SUFFIX)}")
    legacy = re.compile(rf"{name}[a-z0-9_]{{8}}\.tmp")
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


def prepare_parent(path: Path) -> None:
    """Create ``path``'s folder if needed; an OutputError if it cannot be a file's place."""
    if path.is_dir():
        raise OutputError(f"cannot write {path}: it is a directory")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError as e:
        raise OutputError(f"cannot write {path}: {e.filename} is not a directory") from e
    except OSError as e:
        raise OutputError(f"cannot write {path}: {e.strerror or e}") from e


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
        temporary.unlink(missing_ok=True)
        reason = e.strerror or str(e)
        if e.errno == errno.EISDIR:
            reason = "it is a directory"
        raise OutputError(f"cannot write {path}: {reason}") from e
    except BaseException:
        temporary.unlink(missing_ok=True)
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
    lock = path.with_name(path.name + ".lock")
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

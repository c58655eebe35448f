"""The ``ilic`` command: argparse subcommands, one module each, over the API.

Every subcommand prints a readable table by default and standard JSON with ``--json``, and
exits with one of :data:`EPILOG`'s codes: 0 (holds), 1 (a check fails), 2 (bad input: one
line on stderr, no traceback), 3 (a bug: one line naming it and the file that holds its
traceback), 130 / 143 / 129 (stopped by SIGINT / SIGTERM / SIGHUP, every finished trial
saved), 141 (standard output closed early).
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import tempfile
import time
import traceback
from collections.abc import Sequence
from pathlib import Path

from ilic.cli import (
    check_gains,
    compare,
    design_gains,
    export,
    learn_init,
    learn_status,
    learn_step,
    reproduce,
    robot_info,
    run,
    simulate,
    sweep,
    sweep_plot,
    view,
)
from ilic.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_BUG,
    EXIT_FAILED,
    BadInput,
    Parser,
    refuse_folder_names,
)
from ilic.errors import IlicError, Interrupted, LimitError, OutputError

#: The errors of the system, not of ilic, that a file operation meets (a read-only or full
#: filesystem, no permission, a name too long): exit 2 naming the file, wherever they occur.
SYSTEM_ERRNOS = frozenset(
    getattr(errno, name)
    for name in ("EROFS", "ENOSPC", "EDQUOT", "EACCES", "EPERM", "ENAMETOOLONG", "EFBIG", "EIO",
                 "ELOOP", "EMFILE", "ENFILE", "ENOTDIR", "EISDIR", "ENXIO")
    if hasattr(errno, name)
)  # fmt: skip
#: The exit status of a command whose standard output was closed early (piped into
#: ``head``): as if SIGPIPE had killed it, 128 + 13.
EXIT_BROKEN_PIPE = 141

#: The subcommands, in the order ``ilic --help`` lists them.
COMMANDS = (
    robot_info, run, reproduce, check_gains, design_gains, learn_init, learn_step, learn_status,
    simulate, export, view, compare, sweep, sweep_plot,
)  # fmt: skip

EPILOG = """exit codes:
  0    ok (a check holds)
  1    a check fails (check-gains)
  2    bad input: bad usage, a missing or damaged file, an input that is not a regular
       file (a FIFO, a device), an output that is one of the inputs or cannot be written
       (standard output too), a size beyond the memory budget (one line on stderr)
  3    a bug in ilic: one line on stderr naming it, and the file holding its traceback
  130  stopped by SIGINT (Ctrl-C), 143 by SIGTERM, 129 by SIGHUP: every finished trial
       is saved, and one line on stderr says how many
  141  standard output closed early (piped into head)

The memory budget is ILIC_MEMORY_BUDGET (bytes, e.g. 4G; default 2G): it bounds what a
command computes and what it reads (a file's size, times what parsing it takes)."""


def build_parser() -> argparse.ArgumentParser:
    """The ``ilic`` parser with every subcommand registered."""
    parser = Parser(
        prog="ilic",
        description="Iterative learning impedance control of robot arms (Wang & Cheah).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--version", action="store_true", help="print the version and which trial loop runs here"
    )
    subparsers = parser.add_subparsers(
        title="commands", metavar="COMMAND", parser_class=Parser, required=True
    )
    for command in COMMANDS:
        command.add_parser(subparsers).set_defaults(run=command.run)
    return parser


def version() -> str:
    """``ilic X.Y.Z``, and which trial loop runs trials here (the compiled loop, or the
    reference loop and why)."""
    import ilic
    from ilic.sim.compiled import UNAVAILABLE

    loop = "compiled trial loop" if UNAVAILABLE is None else f"reference trial loop ({UNAVAILABLE})"
    return f"ilic {ilic.__version__}, {loop}"


def one_line(error: BaseException) -> str:
    return "; ".join(str(error).splitlines()) or type(error).__name__


def say(line: str) -> None:
    """Print one line on stderr; where stderr cannot be written either (a full device), the
    line is lost but the exit status stays the command's (nothing is left to fail at exit)."""
    try:
        print(line, file=sys.stderr, flush=True)
    except OSError:
        _silence(sys.stderr)


def report_bug(error: BaseException) -> int:
    """Write the traceback of an unexpected error to a file; print one line naming both."""
    text = "".join(traceback.format_exception(error))
    try:
        handle, name = tempfile.mkstemp(prefix=f"ilic-traceback-{time.strftime('%Y%m%d-%H%M%S')}-",
                                        suffix=".txt")  # fmt: skip
        with open(handle, "w") as stream:
            stream.write(f"ilic {' '.join(sys.argv[1:])}\n\n{text}")
        where = f"traceback in {Path(name)}"
    except OSError as e:
        where = f"the traceback could not be written ({e.strerror or e})"
    say(f"error: internal error, a bug in ilic: {type(error).__name__}: {one_line(error)} "
        f"({where})")  # fmt: skip
    return EXIT_BUG


class _GuardedStdout:
    """Standard output while a command runs: a write or flush that fails (a full device, an
    I/O error) is an OutputError naming standard output, one line and exit 2 like any other
    output that cannot be written; a closed pipe stays a BrokenPipeError."""

    def __init__(self, stream: object) -> None:
        self._stream = stream

    def _guarded(self, name: str, *args: object) -> object:
        try:
            return getattr(self._stream, name)(*args)
        except BrokenPipeError:
            raise
        except OSError as e:
            raise StdoutError(f"cannot write to standard output: {e.strerror or e}") from None

    def write(self, text: str) -> object:
        return self._guarded("write", text)

    def writelines(self, lines: object) -> object:
        return self._guarded("writelines", lines)

    def flush(self) -> object:
        return self._guarded("flush")

    def __getattr__(self, name: str) -> object:
        return getattr(self._stream, name)


class StdoutError(OutputError):
    """Standard output cannot be written (a full device, an I/O error)."""


def _silence(stream: object) -> None:
    """Point ``stream``'s file descriptor (standard output's or error's) at /dev/null so
    that what stays in its buffer cannot fail again when the interpreter flushes it at
    exit."""
    try:
        handle = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(handle, stream.fileno())  # type: ignore[attr-defined]
        finally:
            os.close(handle)
    except (OSError, AttributeError, ValueError):
        pass  # not a file (a test's capture): nothing is flushed at exit


def _finish_stdout(status: int, stream: object) -> int:
    """Flush standard output once the command has run; the status, or the status of a
    failed flush (one line on stderr, exit 2; a closed pipe: 141, quietly)."""
    try:
        stream.flush()  # type: ignore[attr-defined]
    except BrokenPipeError:
        _silence(stream)
        return status if status not in (0, 1) else EXIT_BROKEN_PIPE
    except OSError as e:
        _silence(stream)
        if status in (0, 1):
            say(f"error: cannot write to standard output: {e.strerror or e}")
            return EXIT_BAD_INPUT
    return status


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ilic`` console script (exit codes: :data:`EPILOG`).

    Warnings are printed once the command has run, one line each, and only when it exits 0
    or 1: a failing command prints its one line. Standard output that cannot be written (a
    full device) is exit 2 with one line; closed early (a pipe into ``head``), exit 141."""
    stdout = sys.stdout
    sys.stdout = _GuardedStdout(stdout)  # type: ignore[assignment]
    status = EXIT_BAD_INPUT
    try:
        status = _main(argv)
    except StdoutError as e:  # --version
        say("error: " + one_line(e))
        status = EXIT_BAD_INPUT
    except BrokenPipeError:
        status = EXIT_BROKEN_PIPE
    finally:
        sys.stdout = stdout
    return _finish_stdout(status, stdout)


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["--version"]:
        print(version())
        return 0
    import warnings

    parser = build_parser()
    shown = warnings.showwarning
    pending: list[str] = []

    def one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
        pending.append(f"warning: {one_line(message) if isinstance(message, Warning) else message}")

    warnings.showwarning = one_line_warning
    status = EXIT_BAD_INPUT
    try:
        status = _run(parser, argv)
        return status
    finally:
        warnings.showwarning = shown
        if status in (0, 1):
            for text in pending:
                say(text)


def _run(parser: argparse.ArgumentParser, argv: list[str]) -> int:
    """Parse and run one command; an error is one line on stderr and its exit code."""
    from ilic.interruption import exit_status, signal_name, stopping_on_signals

    try:
        with stopping_on_signals():
            if not argv:
                parser.print_usage(sys.stderr)
                return EXIT_BAD_INPUT
            names = [command.NAME for command in COMMANDS]
            if not argv[0].startswith("-") and argv[0] not in names:
                raise BadInput(f"ilic: unknown command {argv[0]!r}; commands: {', '.join(names)}")
            try:
                args = parser.parse_args(argv)
            except SystemExit as done:  # --help
                return int(done.code or 0)
            args.argv = argv[1:]  # what followed the command's name, for commands that echo it
            refuse_folder_names(argv[0], args)
            return args.run(args)
    except LimitError as e:  # a check fails: the predicted trial would cross a limit
        say("limit: " + one_line(e))
        return EXIT_FAILED
    except (BadInput, IlicError) as e:
        say("error: " + one_line(e))
        return EXIT_BAD_INPUT
    except Interrupted as e:
        saved = f": {e.saved}" if e.saved else ""
        say(f"stopped by {signal_name(e.signal_number)}{saved}")
        return exit_status(e.signal_number)
    except KeyboardInterrupt:
        say("stopped by SIGINT")
        return exit_status(2)
    except BrokenPipeError:  # stdout closed early (piped into head): as if killed by SIGPIPE
        return EXIT_BROKEN_PIPE
    except OSError as e:
        if e.errno not in SYSTEM_ERRNOS:
            return report_bug(e)
        where = f"{e.filename}: " if e.filename else ""  # the file, or what the system says
        say(f"error: {where}{e.strerror or e}")
        return EXIT_BAD_INPUT
    except Exception as e:  # a bug: one line, the traceback in a file
        return report_bug(e)

"""Children that a test signals start with SIGINT, SIGTERM and SIGHUP at their default
dispositions and unblocked, however the test run was started: ``nohup`` ignores SIGHUP, a
shell starts its background jobs with SIGINT ignored, and a child inherits both (an ignored
SIGTERM or SIGHUP, ilic rightly leaves alone)."""

from __future__ import annotations

import signal

#: The signals the tests send to stop a child.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def default_signals() -> None:
    """A ``preexec_fn`` for :class:`subprocess.Popen`: the stop signals at their defaults and
    unblocked in the child (``restore_signals`` covers only SIGPIPE, SIGXFZ and SIGXFSZ)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)

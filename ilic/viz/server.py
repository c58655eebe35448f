"""The viewer's server as a subprocess: Meshcat's websocket bridge, which serves the
viewer's live page (:func:`ilic.viz.document.live_page_html`) at ``/static/`` and sends each
page the scene it holds, and takes drawing commands on a ZeroMQ socket.
:func:`start_server` starts it, :class:`MeshcatServer` talks to it.

Meshcat's own bridge listens on every interface whatever host it is given (its tornado
application ignores the host); this one listens on ``host`` only, 127.0.0.1 by default,
and its ZeroMQ socket always on 127.0.0.1. Anyone who reaches the page can watch the
scene, so serving beyond this machine is a choice (``host``), never a default. Every
request must name, in its ``Host`` header, a host the server was bound for
(:class:`HostCheck`; others get 403, so a page on a hostile name that resolves to
127.0.0.1 gets nothing), and the subprocess ends when the process that started it does.

Run as ``python -m ilic.viz.server`` it is that subprocess.
"""

from __future__ import annotations

import atexit
import contextlib
import errno
import ipaddress
import os
import queue
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ilic.errors import InputError, ViewerError


class MeshcatServer:
    """A Meshcat server on localhost (a subprocess) and a connection to send it scenes."""

    def __init__(self, process: subprocess.Popen, zmq_url: str, url: str, log: Path) -> None:
        import zmq

        self.process, self.zmq_url, self.url, self._log = process, zmq_url, url, log
        self._context = zmq.Context.instance()
        self._socket = self._context.socket(zmq.REQ)
        self._socket.setsockopt(zmq.RCVTIMEO, 60_000)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.connect(zmq_url)
        atexit.register(self.close)

    def send(self, commands: Sequence[tuple[str, str, bytes]]) -> None:
        """Send drawing commands (those of a :class:`Scene`)."""
        import zmq

        for kind, path, data in commands:
            self._socket.send_multipart([kind.encode(), path.encode(), data])
            try:
                self._socket.recv()
            except zmq.Again as e:
                raise ViewerError(f"the Meshcat server at {self.url} does not answer") from e

    @property
    def running(self) -> bool:
        """Whether the Meshcat server's process is alive."""
        return self.process.poll() is None

    def close(self) -> None:
        """Stop the server (idempotent)."""
        with contextlib.suppress(Exception):
            self._socket.close(linger=0)
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(5)
        self._log.unlink(missing_ok=True)

    def __enter__(self) -> MeshcatServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"MeshcatServer({self.url!r}, running={self.running})"


def addresses(host: str) -> list[str]:
    """The IP addresses ``host`` (a name or an address) stands for; an unknown name is an
    InputError."""
    if not isinstance(host, str) or not host or host != host.strip():
        raise InputError(f"host must be a host name or an IP address, got {host!r}")
    try:
        found = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as e:
        raise InputError(f"host {host!r} is not a name or an address of this machine: {e}") from e
    return sorted({str(info[4][0]) for info in found})


def is_loopback(host: str) -> bool:
    """Whether every address of ``host`` is a loopback one (127.0.0.0/8, ::1): a server
    there is reachable from this machine only."""
    return all(ipaddress.ip_address(a.split("%")[0]).is_loopback for a in addresses(host))


def port_in_use(port: int, host: str = "127.0.0.1") -> bool:
    """Whether a TCP port on ``host`` is taken (what the server's bind would find); a host
    this machine cannot listen on is an InputError."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise InputError(f"port must be an integer in 0..65535, got {port!r}")
    for address in addresses(host):
        family = socket.AF_INET6 if ":" in address else socket.AF_INET
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind((address, port))
            except OSError as e:
                if e.errno == errno.EADDRINUSE:
                    return True
                raise InputError(f"cannot listen on {host} ({address}): {e.strerror}") from e
    return False


#: Host names every server accepts in a request's ``Host`` header: this machine's loopback.
LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})


def host_name(header: str) -> str | None:
    """The name in a ``Host`` header (``name``, ``name:port``, ``[v6]`` or ``[v6]:port``),
    lower case and without a trailing dot; None if the header is malformed."""
    header = header.strip()
    if header.startswith("["):
        name, bracket, port = header[1:].partition("]")
        if not bracket or (port and not (port[0] == ":" and port[1:].isdigit())):
            return None
    else:
        name, colon, port = header.partition(":")
        if colon and not port.isdigit():
            return None
    name = name.lower().rstrip(".")
    return name or None


def _ip(name: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address | None:
    try:
        return ipaddress.ip_address(name.split("%")[0])
    except ValueError:
        return None


class HostCheck:
    """Which ``Host`` headers a server bound to ``host`` serves, whatever the port: the
    loopback names (:data:`LOOPBACK_NAMES`), ``host`` as given and its addresses; bound to
    every interface (0.0.0.0, ::), also any IP address and this machine's host name. A DNS
    name that only resolves here (DNS rebinding) is refused."""

    def __init__(self, host: str) -> None:
        bound = host.strip("[]").lower().rstrip(".")
        ip = _ip(bound)
        self.everywhere = ip is not None and ip.is_unspecified
        self.names = set(LOOPBACK_NAMES) | {bound}
        if self.everywhere:
            self.names |= {socket.gethostname().lower(), socket.getfqdn().lower()}
        else:
            self.names |= set(addresses(host))

    def __call__(self, header: str | None) -> bool:
        """Whether a request with this ``Host`` header is served."""
        name = host_name(header or "")
        if name is None:
            return False
        if name in self.names:
            return True
        ip = _ip(name)
        return ip is not None and (self.everywhere or str(ip) in self.names)


def url_host(host: str) -> str:
    """``host`` as it is written in a URL (an IPv6 address in brackets)."""
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def start_server(
    port: int | None = None, *, host: str = "127.0.0.1", timeout: float = 30.0
) -> MeshcatServer:
    """Start the viewer's server: its page on ``host:port`` (the first free port from 7000
    when None), its ZeroMQ socket on 127.0.0.1. A taken port is a ViewerError."""
    if port is not None and (
        isinstance(port, bool) or not isinstance(port, int) or not 1 <= port <= 65535
    ):
        raise InputError(f"port must be an integer in 1..65535, got {port!r}")
    if port_in_use(port or 0, host):  # a host this machine cannot listen on fails here too
        raise ViewerError(f"port {port} on {host} is in use; choose another port")
    handle, log_name = tempfile.mkstemp(prefix="ilic-meshcat-", suffix=".log")
    log = Path(log_name)
    command = [sys.executable, "-m", "ilic.viz.server", "--host", host,
               "--parent", str(os.getpid())]  # fmt: skip
    if threading.current_thread() is threading.main_thread():
        command.append("--die-with-parent")  # Linux ties it to the starting thread
    if port is not None:
        command += ["--port", str(port)]
    with os.fdopen(handle, "wb") as stderr:
        process = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=stderr, stdin=subprocess.DEVNULL
        )
    lines: queue.Queue[str | None] = queue.Queue()

    def reader() -> None:
        assert process.stdout is not None
        for raw in process.stdout:
            lines.put(raw.decode(errors="replace").strip())
        lines.put(None)

    threading.Thread(target=reader, daemon=True).start()
    found: dict[str, str] = {}
    try:
        while len(found) < 2:
            line = lines.get(timeout=timeout)
            if line is None:
                break
            key, _, value = line.partition("=")
            if key in ("zmq_url", "web_url"):
                found[key] = value
    except queue.Empty:
        pass
    if len(found) < 2:
        process.kill()
        process.wait()
        message = log.read_text(errors="replace").strip().splitlines()
        log.unlink(missing_ok=True)
        reason = next((m for m in reversed(message) if m.startswith("error:")), None)
        raise ViewerError(
            (reason.removeprefix("error: ") if reason else "the Meshcat server did not start")
            + (f" ({host}:{port})" if port is not None and not reason else "")
        )
    return MeshcatServer(process, found["zmq_url"], found["web_url"], log)


def _die_with(parent: int, at_once: bool) -> None:
    """End this process when ``parent`` ends: at once through Linux's parent-death signal
    (``at_once``: set only when the parent started it from its main thread, since Linux
    sends it when that thread ends), and in any case within a second, seen by a thread
    that watches this process's parent id."""
    # SIGTERM stops it (close, the parent-death signal) even if the parent ignored it; its
    # SIGHUP stays the parent's, so that under nohup the two outlive the terminal together
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if at_once and sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            pr_set_pdeathsig = 1
            ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM))
    if os.getppid() != parent:  # it ended before the signal was asked for
        os._exit(0)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(0)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _serve_main(argv: Sequence[str]) -> int:
    """The server subprocess: Meshcat's websocket bridge with the viewer's page, its web
    port on ``--host`` only, every route behind the :class:`HostCheck`."""
    import argparse

    import tornado.web
    from meshcat.servers.zmqserver import WebSocketHandler, ZMQWebSocketBridge

    from ilic.viz.document import live_page_html

    parser = argparse.ArgumentParser(prog="python -m ilic.viz.server")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=None)
    parser.add_argument("--parent", type=int, default=None, help="end when this process does")
    parser.add_argument("--die-with-parent", action="store_true")
    args = parser.parse_args(argv)
    if args.parent is not None:
        _die_with(args.parent, args.die_with_parent)
    page = live_page_html().encode()
    accepts = HostCheck(args.host)

    class Refused(tornado.web.RequestHandler):
        def prepare(self) -> None:
            raise tornado.web.HTTPError(403, "host %r is not served here", self.request.host)

    class Page(tornado.web.RequestHandler):
        def get(self) -> None:
            self.set_header("Content-Type", "text/html; charset=utf-8")
            self.set_header("Cache-Control", "no-store")
            self.write(page)

    class Application(tornado.web.Application):
        def find_handler(self, request: Any, **kwargs: Any) -> Any:
            if not accepts(request.headers.get("Host")):  # every route, the websocket too
                return self.get_handler_delegate(request, Refused)
            return super().find_handler(request, **kwargs)

    class Bridge(ZMQWebSocketBridge):
        def make_app(self) -> tornado.web.Application:
            app = Application([(r"/static/", Page), (r"/", WebSocketHandler, {"bridge": self})])
            listen = app.listen
            app.listen = lambda port, **options: listen(port, address=args.host, **options)
            return app

    try:
        bridge = Bridge(host="127.0.0.1", port=args.port)  # ZeroMQ on 127.0.0.1
    except OSError as e:
        print(f"error: port {args.port} on {args.host} is in use ({e.strerror})", file=sys.stderr)
        return 3
    web_url = f"http://{url_host(args.host)}:{bridge.fileserver_port}/static/"
    bridge.web_url = web_url
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={web_url}", flush=True)
    with contextlib.suppress(KeyboardInterrupt):
        bridge.run()
    return 0


if __name__ == "__main__":
    sys.exit(_serve_main(sys.argv[1:]))

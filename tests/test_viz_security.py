"""The viewer's server against what a hostile page or a hostile URDF can do: a request that
names a host the server was not bound for (DNS rebinding) is refused on every route, the
websocket too; the server process does not outlive ``ilic view`` killed with SIGKILL."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time

import pytest
from viz_support import free_port, listening

from ilic.viz.server import HostCheck, host_name, start_server

pytest_plugins = ["viz_fixtures"]

KEY = "dGhlIHNhbXBsZSBub25jZQ=="  # RFC 6455's example key


def status(port: int, host: str | None, path: str, websocket: bool = False) -> int:
    """The status code of a raw GET with this Host header (None: no Host header)."""
    lines = [f"GET {path} HTTP/1.1"] + ([f"Host: {host}"] if host is not None else [])
    if websocket:
        lines += ["Upgrade: websocket", "Connection: Upgrade", f"Sec-WebSocket-Key: {KEY}",
                  "Sec-WebSocket-Version: 13", f"Origin: http://{host}"]  # fmt: skip
    else:
        lines += ["Connection: close"]
    with socket.create_connection(("127.0.0.1", port), timeout=30) as connection:
        connection.sendall(("\r\n".join(lines) + "\r\n\r\n").encode())
        reply = b""
        while b"\r\n" not in reply:
            chunk = connection.recv(4096)
            if not chunk:
                break
            reply += chunk
    return int(reply.split(b" ", 2)[1])


def test_a_foreign_host_is_refused_on_every_route() -> None:
    """The page, the static folder, an unknown route and the websocket upgrade: served
    (200, 404, 101) to the loopback names with or without the port, refused (403) to a name
    that merely resolves to 127.0.0.1, as a rebinding page's requests carry."""
    with start_server() as server:
        port = int(server.url.rsplit(":", 1)[1].split("/")[0])
        served = [f"127.0.0.1:{port}", f"localhost:{port}", "localhost", "LOCALHOST.",
                  f"[::1]:{port}", "127.0.0.1"]  # fmt: skip
        refused = [f"attacker.example:{port}", "attacker.example", f"localhost.attacker:{port}",
                   f"127.0.0.1.nip.io:{port}", "", "127.0.0.1:x", "[::1"]  # fmt: skip
        for host in served:
            assert status(port, host, "/static/") == 200, host
            assert status(port, host, "/static/main.min.js") == 404, host
            assert status(port, host, "/", websocket=True) == 101, host
        for host in refused:
            assert status(port, host, "/static/") == 403, host
            assert status(port, host, "/static/main.min.js") == 403, host
            assert status(port, host, "/", websocket=True) == 403, host
        assert status(port, None, "/static/") == 400  # no Host at all: tornado's refusal
        assert server.running


def test_what_the_host_check_accepts() -> None:
    assert host_name("[::1]:7000") == "::1" and host_name("LocalHost.:80") == "localhost"
    assert host_name("a:b") is None and host_name("[::1]x") is None and host_name("") is None
    loopback = HostCheck("127.0.0.1")
    assert loopback("localhost:1") and loopback("[::1]") and loopback("127.0.0.1:7000")
    assert not loopback("10.1.2.3:7000") and not loopback("example.com") and not loopback(None)
    other = HostCheck("127.0.0.2")
    assert other("127.0.0.2:7000") and other("localhost") and not other("127.0.0.3")
    everywhere = HostCheck("0.0.0.0")
    assert everywhere("10.1.2.3:7000") and everywhere("[fe80::1]:7000")
    assert everywhere(f"{socket.gethostname()}:7000") and not everywhere("attacker.example")
    assert HostCheck("::")("192.0.2.7") and HostCheck("[::]")("localhost")


def processes_of(pid: int) -> list[int]:
    """``pid``'s descendants, from /proc."""
    found, stack = [], [pid]
    while stack:
        current = stack.pop()
        try:
            with open(f"/proc/{current}/task/{current}/children") as children:
                kids = [int(p) for p in children.read().split()]
        except OSError:
            continue
        found += kids
        stack += kids
    return found


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not yet reaped by init, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def listening_inodes(pid: int) -> set[str]:
    """The inodes of the sockets ``pid`` has open that are in LISTEN (/proc/net/tcp, tcp6)."""
    return set(listen_table()) & socket_inodes(pid)


def socket_inodes(pid: int) -> set[str]:
    """The inodes of the sockets ``pid`` has open (/proc/PID/fd)."""
    found = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        with contextlib.suppress(OSError):
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
            if target.startswith("socket:["):
                found.add(target[8:-1])
    return found


def listen_table() -> dict[str, int]:
    """Inode → port of every listening TCP socket in this network namespace."""
    table = {}
    for name in ("tcp", "tcp6"):
        for line in open(f"/proc/net/{name}").read().splitlines()[1:]:
            fields = line.split()
            if fields[3] == "0A":  # TCP_LISTEN
                table[fields[9]] = int(fields[1].rsplit(":", 1)[1], 16)
    return table


def ignored_signals(pid: int) -> set[int]:
    """The signals ``pid`` ignores (SigIgn of /proc/PID/status)."""
    with open(f"/proc/{pid}/status") as status:
        mask = int(next(line for line in status if line.startswith("SigIgn:")).split()[1], 16)
    return {n for n in range(1, 65) if mask >> (n - 1) & 1}


def default_signals() -> None:
    """The child's signals at their defaults, whatever this test was started under (nohup)."""
    for sig in (signal.SIGHUP, signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("ignored", [False, True], ids=["default", "nohup"])
def test_the_server_dies_with_ilic_view(reproduction, ignored) -> None:
    """SIGKILL of ``ilic view`` (which no handler sees) ends its server process within a few
    seconds and frees both its ports, also when it was started with SIGHUP and SIGTERM
    ignored (as under nohup: the server keeps SIGHUP ignored, to outlive the terminal with
    its parent, but not SIGTERM)."""
    out, _, _ = reproduction
    port = free_port()

    def dispositions() -> None:
        default_signals()
        if ignored:
            signal.signal(signal.SIGHUP, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)

    viewer = subprocess.Popen(
        [sys.executable, "-m", "ilic.cli", "view", str(out / "history"), "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, cwd=out,
        preexec_fn=dispositions,
    )  # fmt: skip
    try:
        line = viewer.stdout.readline()
        assert line.startswith(f"viewer at http://127.0.0.1:{port}/static/"), line
        children = processes_of(viewer.pid)
        (server,) = children
        ports = [p for _, p in listening(server)]
        assert port in ports and len(ports) == 2, ports
        sockets = listening_inodes(server)
        assert len(sockets) == 2, sockets
        ignoring = ignored_signals(server)  # SIGTERM stops it; SIGHUP is ilic view's
        assert signal.SIGTERM not in ignoring and (signal.SIGHUP in ignoring) == ignored
    finally:
        os.kill(viewer.pid, signal.SIGKILL)
        viewer.wait(30)
    # both ports are released: the server's listening sockets are gone (a port itself may
    # have been taken since by another program: other viewers start from the same ports);
    # a process's leader shows as a zombie while its other threads still hold its files
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and (
        any(alive(child) for child in children) or sockets & set(listen_table())
    ):
        time.sleep(0.05)
    assert not [child for child in children if alive(child)]
    assert not sockets & set(listen_table()), ports


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_server_started_from_a_thread_outlives_the_thread_not_the_process() -> None:
    """Linux's parent-death signal fires when the starting thread ends; a server started
    from a worker thread is tied to its process instead (the parent-id watch)."""
    import threading

    started = []
    worker = threading.Thread(target=lambda: started.append(start_server()))
    worker.start()
    worker.join()
    (server,) = started
    try:
        time.sleep(1.0)
        assert server.running
    finally:
        server.close()
    script = (
        "import os, threading\n"
        "from ilic.viz.server import HostCheck, host_name, start_server\n"
        "done = []\n"
        "t = threading.Thread(target=lambda: done.append(start_server()))\n"
        "t.start(); t.join()\n"
        "print(done[0].process.pid, flush=True)\n"
        "os.kill(os.getpid(), 9)\n"
    )
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=60, preexec_fn=default_signals)  # fmt: skip
    child = int(run.stdout.split()[0])
    deadline = time.monotonic() + 5
    while alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(child)

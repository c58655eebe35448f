"""Running a sweep on Dask (``dask.distributed``): by default a ``LocalCluster`` of worker
processes on this machine's cores, or any cluster through its scheduler's address or a
``Client`` (one started by dask-jobqueue on a Slurm machine, docs/sweeps.md).

- **Resumable**: the points already in the results file are skipped; each finished point's
  row is written as it arrives (:class:`ilic.sweep.store.ResultsStore`).
- **Fault-tolerant**: a point that diverges or raises is a row with its reason and the sweep
  goes on; a worker that dies mid-point has the point rerun on another worker by the
  scheduler (up to ``distributed.scheduler.allowed-failures`` deaths, 3 by default; then the
  point is a row with outcome ``error``, ``KilledWorker``); nothing written is lost.
- Workers get the experiment file's content and the text of the files it reads, and build
  their own robot models from them (:mod:`ilic.sweep.point`).

Dask's local workers are spawned processes: a script that starts a cluster (calls
:func:`run_sweep` without a client or scheduler) needs ``if __name__ == "__main__":``.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ilic.errors import ClusterError, InputError, SweepError
from ilic.sweep.point import OUTCOMES, PointTask, run_point
from ilic.sweep.sampling import Point, design
from ilic.sweep.spec import Sweep
from ilic.sweep.store import ResultsStore

#: Seconds to wait for a scheduler to answer before saying it does not.
CONNECT_TIMEOUT = 5.0


@dataclass
class SweepReport:
    """What a run of a sweep did: the points of its design, those skipped (already in the
    results file), those run now and their outcomes, and the whole file's outcomes."""

    name: str
    results: Path
    points: int
    skipped: int
    ran: int
    outcomes: dict[str, int]
    totals: dict[str, int]
    seconds: float
    workers: int
    scheduler: str | None
    histories: Path | None = None
    errors: list[str] = field(default_factory=list)

    @property
    def failed(self) -> int:
        """Points run now that could not be computed (outcome ``error``)."""
        return self.outcomes.get("error", 0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable report."""
        return {
            "name": self.name, "results": str(self.results), "points": self.points,
            "skipped": self.skipped, "ran": self.ran, "failed": self.failed,
            "outcomes": self.outcomes, "totals": self.totals,
            "seconds": self.seconds, "workers": self.workers, "scheduler": self.scheduler,
            "histories": None if self.histories is None else str(self.histories),
            "errors": self.errors,
        }  # fmt: skip


def default_results(sweep: Sweep) -> Path:
    """Where a sweep's rows go unless told: the file's ``results``, else out/NAME.parquet."""
    if not isinstance(sweep, Sweep):
        raise SweepError(f"sweep must be an ilic.sweep.Sweep, got {type(sweep).__name__} "
                         f"{sweep!r}")  # fmt: skip
    return sweep.results or Path("out") / f"{sweep.name}.parquet"


def results_metadata(sweep: Sweep) -> dict[str, Any]:
    """What a results file records of its sweep."""
    import ilic

    return {"format": "ilic-sweep-1", "fingerprint": sweep.fingerprint(),
            "identity": sweep.identity(), "sweep": sweep.describe(),
            "ilic": ilic.__version__}  # fmt: skip


def run_sweep(
    sweep: Sweep,
    *,
    results: str | os.PathLike | None = None,
    histories: str | os.PathLike | None = None,
    client: Any = None,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    on_row: Callable[[dict[str, Any], Any], None] | None = None,
) -> SweepReport:
    """Run every point of ``sweep`` not yet in ``results`` (default :func:`default_results`)
    and write its row there.

    The points run on ``client`` (a ``distributed.Client``), or on the scheduler at
    ``scheduler`` (``tcp://HOST:8786``), or on a new ``LocalCluster`` of ``workers`` processes
    (default: this machine's cores) closed at the end. ``histories`` (a folder the workers
    can write to) keeps each point's learning history. ``on_row(row, client)`` is called as
    each row arrives. The module docstring says what happens when points or workers fail.
    """
    began = time.monotonic()
    path = Path(results) if results is not None else default_results(sweep)  # checks the type
    store = ResultsStore.open(path, results_metadata(sweep))
    points = design(sweep)
    done = store.keys
    todo = [p for p in points if p.key not in done]
    folder = Path(histories) if histories is not None else sweep.histories
    if scheduler is not None:
        check_scheduler_address(scheduler)
    check_outputs_places(path, folder)
    outcomes = dict.fromkeys(OUTCOMES, 0)
    report = SweepReport(sweep.name, path, len(points), len(points) - len(todo), 0, outcomes,
                         store.results.counts(), 0.0, 0, scheduler, folder)  # fmt: skip
    if not todo:
        store.flush()  # a new file for a sweep already complete elsewhere is still written
        report.seconds = time.monotonic() - began
        return report
    sweep.check_budget()
    sweep.check_values_build()
    fingerprint = store.metadata["fingerprint"]
    tasks = [point_task(sweep, point, fingerprint, folder) for point in todo]
    if client is not None and (scheduler is not None or workers is not None):
        raise InputError("give a client, or a scheduler address, or a number of local workers")
    own_client, cluster = None, None
    if client is None:
        own_client, cluster = connect(scheduler, workers)
        client = own_client
    try:
        with _event_loop_errors_silenced():
            report.workers = check_workers(client)
            report.scheduler = client.scheduler.address
            _run(client, sweep, tasks, store, report, progress, on_row)
    finally:
        store.flush()
        with _event_loop_errors_silenced():
            if own_client is not None:
                own_client.close()
            if cluster is not None:
                cluster.close()
    report.totals = store.results.counts()
    report.seconds = time.monotonic() - began
    return report


#: The schemes of a Dask scheduler's address (``tcp://HOST:PORT``; no scheme is tcp).
SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


def check_scheduler_address(address: object) -> str:
    """A Dask scheduler's address, its syntax checked (``[SCHEME://]HOST:PORT``, PORT in
    1..65535; ``inproc://NAME``) before any point runs; SweepError says what is wrong."""
    if not isinstance(address, str):
        raise SweepError(f"scheduler must be an address tcp://HOST:PORT, got "
                         f"{type(address).__name__} {address!r}")  # fmt: skip
    scheme, sep, rest = address.partition("://")
    if not sep:
        scheme, rest = "tcp", address
    if scheme not in SCHEMES:
        raise SweepError(f"scheduler {address!r}: unknown scheme {scheme!r}; schemes: "
                         f"{', '.join(SCHEMES)}")  # fmt: skip
    if scheme == "inproc":
        if not rest:
            raise SweepError(f"scheduler {address!r} names no in-process scheduler")
        return address
    host, colon, port = rest.rpartition(":")
    host = host.strip("[]")  # an IPv6 host: [::1]:8786
    bad = not colon or not host or any(c.isspace() or c in "/?#@" for c in host)
    if bad or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise SweepError(f"scheduler must be an address [SCHEME://]HOST:PORT (tcp://HOST:8786), "
                         f"got {address!r}")  # fmt: skip
    return address


def check_outputs_places(results: Path, histories: Path | None) -> None:
    """Refuse, before any point runs, a results file or a histories folder that could not be
    written (:func:`ilic.io.files.check_writable_place`): a folder in the results file's
    place, a file in the histories folder's, a place where nothing can be made."""
    from ilic.io.files import check_writable_place

    check_writable_place(results)
    if histories is not None:
        if histories.exists() and not histories.is_dir():
            raise SweepError(f"cannot keep the points' histories in {histories}: it is a file")
        check_writable_place(histories, folder=True)


def point_task(
    sweep: Sweep, point: Point, fingerprint: str, histories: Path | None = None
) -> PointTask:
    """What a worker gets for ``point``."""
    data = sweep.experiment_at(point.values).data
    history = None if histories is None else str(histories.resolve() / f"point_{point.key}.npz")
    return PointTask(sweep.name, fingerprint, point.index, point.key, point.values, data,
                     sweep.growth_tolerance, history=history)  # fmt: skip


@contextmanager
def _event_loop_errors_silenced() -> Iterator[None]:
    """Keep the errors that Dask's event loop logs through tornado (a callback that fails
    because Ctrl-C interrupted the call it served) off stderr while a sweep talks to its
    cluster: the sweep reports what failed in one line, and a point's failure in its row."""
    logger = logging.getLogger("tornado.application")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        logger.setLevel(level)


def connect(scheduler: str | None, workers: int | None):
    """(a Client, the LocalCluster it runs on or None) for a scheduler address or a new
    local cluster of ``workers`` processes; ClusterError if no scheduler answers."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        if workers is not None:
            raise InputError("workers is for a local cluster; a scheduler has its own workers")
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT), None
        except (OSError, TimeoutError, ValueError) as e:
            raise ClusterError(
                f"no Dask scheduler answers at {scheduler} (waited {CONNECT_TIMEOUT:g} s): {e}"
            ) from e
    if workers is None:
        from ilic.sim.batch import available_cores

        workers = available_cores()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"workers must be an integer >= 1, got {workers!r}")
    cluster = LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR,
    )  # fmt: skip
    try:
        return Client(cluster), cluster
    except BaseException:
        cluster.close()
        raise


def _worker_version() -> dict[str, Any]:
    """This worker's ilic and compiled loop, after importing what a point needs (so that the
    first point's time is its own)."""
    import ilic
    import ilic.analysis.monotonic
    import ilic.experiments.experiment_file
    import ilic.learning
    import ilic.sweep.point  # noqa: F401
    from ilic.sim import compiled

    return {"ilic": ilic.__version__, "compiled_loop": compiled.UNAVAILABLE}


def check_workers(client) -> int:
    """The number of workers, after checking that each runs this ilic (ClusterError)."""
    import ilic

    try:
        versions = client.run(_worker_version)
    except Exception as e:
        raise ClusterError(f"the workers of {client.scheduler.address} cannot run ilic: {e}") from e
    for address, info in versions.items():
        if info["ilic"] != ilic.__version__:
            raise ClusterError(f"worker {address} runs ilic {info['ilic']}, this machine "
                               f"{ilic.__version__}: install the same release there")  # fmt: skip
    return len(versions)


def _run(client, sweep: Sweep, tasks: list[PointTask], store: ResultsStore,
         report: SweepReport, progress: bool, on_row) -> None:  # fmt: skip
    from distributed import as_completed

    files = client.scatter([sweep.files], broadcast=True)[0]
    futures = {}
    for task in tasks:
        future = client.submit(run_point, task, files, key=f"ilic-point-{task.fingerprint}-"
                               f"{task.key}", pure=False)  # fmt: skip
        futures[future.key] = (future, task)
    bar = _bar(len(tasks), sweep.name) if progress else None
    try:
        for future in _arrivals(as_completed([f for f, _ in futures.values()])):
            task = futures[future.key][1]
            try:
                row = future.result()
            except Exception as e:  # the point's worker died too often, or Dask failed
                row = _failed_row(task, e)
            future.release()
            store.add(row)
            report.ran += 1
            outcome = row.get("outcome") or "error"
            report.outcomes[outcome] = report.outcomes.get(outcome, 0) + 1
            if outcome == "error" and len(report.errors) < 10:
                report.errors.append(f"point {task.index} {task.values}: {row.get('reason')}")
            if on_row is not None:
                on_row(row, client)
            if bar is not None:
                bar.set_postfix_str(_postfix(report.outcomes), refresh=False)
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        pending = [f for f, _ in futures.values() if not f.done()]
        if pending:
            client.cancel(pending)


def _arrivals(completed, poll: float = 0.1):
    """The futures of ``completed`` (a ``distributed.as_completed``) as they finish, waiting
    in this thread between them, so that Ctrl-C stops the sweep here (not inside Dask's
    event loop, which then logs its own traceback)."""
    while not completed.is_empty():
        batch = completed.next_batch(block=False)
        if not batch:
            time.sleep(poll)
        yield from batch


def _failed_row(task: PointTask, error: Exception) -> dict[str, Any]:
    from distributed import KilledWorker

    if isinstance(error, KilledWorker):
        reason = (f"KilledWorker: the point's worker died each time it ran it (Dask's "
                  f"distributed.scheduler.allowed-failures): {error}")  # fmt: skip
    else:
        reason = f"{type(error).__name__}: {error}"
    return {"point": task.index, "key": task.key, **task.values, "outcome": "error",
            "reason": reason}  # fmt: skip


def _bar(total: int, name: str):
    from tqdm import tqdm

    return tqdm(total=total, unit="point", desc=name, leave=True)


def _postfix(outcomes: dict[str, int]) -> str:
    done = sum(outcomes.values()) - outcomes.get("error", 0)
    return f"done {done}, failed {outcomes.get('error', 0)}, diverged {outcomes['diverged']}"

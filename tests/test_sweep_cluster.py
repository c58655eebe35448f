"""A sweep on a real dask.distributed LocalCluster of two worker processes: 24 points
complete; one worker process killed mid-sweep (SIGKILL) still leaves every point complete, the
points it was running rerun on a live worker; a rerun skips them all. And a scheduler address
that does not answer is said to be one."""

from __future__ import annotations

import os
import signal
import socket
from pathlib import Path

import pytest
from signal_support import default_signals

from ilic.errors import ClusterError
from ilic.sweep import Axis, make_sweep, read_results, read_sweep_file, run_sweep
from ilic.sweep.runner import CONNECT_TIMEOUT


def tiny_sweep():
    """24 tiny TT3000 points (300 samples, 3 trials): 4 γ x 3 K_p scales x 2 plants."""
    return make_sweep(
        "cluster", "tt3000",
        [Axis("law.gamma", values=(0.3, 0.6, 0.9, 1.2)),
         Axis("gains.kp", index=0, scale=True, values=(0.5, 1.0, 2.0)),
         Axis("plant.scenario", values=("ideal", "realistic"))],
        trials=3, fixed={"trial.samples": 300},
    )  # fmt: skip


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address="127.0.0.1:0")  # fmt: skip
    with Client(cluster) as connected:
        yield connected
    cluster.close()


def test_a_killed_worker_does_not_lose_a_point_and_a_rerun_skips_them_all(client, tmp_path):
    sweep = tiny_sweep()
    path = tmp_path / "results.parquet"
    killed: dict[str, object] = {}

    def kill_a_busy_worker(row, client) -> None:
        if killed:
            return
        busy = {address: keys for address, keys in client.processing().items() if keys}
        if not busy:
            return
        address, keys = next(iter(busy.items()))
        pid = client.run(os.getpid, workers=[address])[address]
        killed.update(pid=pid, points={str(k).rsplit("-", 1)[1] for k in keys})
        os.kill(pid, signal.SIGKILL)

    report = run_sweep(sweep, results=path, client=client, progress=False,
                       on_row=kill_a_busy_worker)  # fmt: skip
    assert killed, "no worker was busy when the first row arrived"
    assert report.points == report.ran == 24 and report.skipped == 0 and report.failed == 0
    rows = read_results(path).rows
    assert len(rows) == 24 and len({r["key"] for r in rows}) == 24
    assert all(r["outcome"] in ("monotonic", "converged_after_growth", "diverged") for r in rows)
    rerun = {r["key"]: r for r in rows if r["key"] in killed["points"]}
    assert rerun, "the killed worker's points are in the results"
    for row in rerun.values():  # the points it was running finished on a live worker
        assert not row["worker"].endswith(f":{killed['pid']}")
    before = path.read_bytes()
    again = run_sweep(sweep, results=path, client=client, progress=False)
    assert again.ran == 0 and again.skipped == 24 and again.points == 24
    assert path.read_bytes() == before
    assert again.totals == report.totals


def test_a_sweep_over_both_engines_runs_on_the_cluster(client, tmp_path):
    """plant.engine is a sweep axis: the TT3000 on ilic's engine and on MuJoCo, ideal and
    realistic, on the LocalCluster's two worker processes; the two engines give the same
    outcome on the ideal plant."""
    sweep = make_sweep(
        "engines", "tt3000",
        [Axis("plant.engine", values=("ilic", "mujoco")),
         Axis("plant.scenario", values=("ideal", "realistic"))],
        trials=3, fixed={"trial.samples": 600},
    )  # fmt: skip
    path = tmp_path / "engines.parquet"
    report = run_sweep(sweep, results=path, client=client, progress=False)
    assert report.points == report.ran == 4 and report.failed == 0
    rows = {(r["plant.engine"], r["plant.scenario"]): r for r in read_results(path).rows}
    assert set(rows) == {(e, s) for e in ("ilic", "mujoco") for s in ("ideal", "realistic")}
    ideal_ilic, ideal_mujoco = rows["ilic", "ideal"], rows["mujoco", "ideal"]
    assert ideal_ilic["outcome"] == ideal_mujoco["outcome"]
    workers = {r["worker"] for r in rows.values()}
    assert all(w for w in workers)


def test_a_scheduler_that_does_not_answer(tmp_path) -> None:
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    with pytest.raises(ClusterError) as caught:
        run_sweep(tiny_sweep(), results=tmp_path / "r.parquet", scheduler=address,
                  progress=False)  # fmt: skip
    assert str(caught.value).startswith(
        f"no Dask scheduler answers at {address} (waited {CONNECT_TIMEOUT:g} s): "
    )
    assert CONNECT_TIMEOUT < 10


def test_ctrl_c_keeps_every_row_written_and_a_rerun_resumes(tmp_path) -> None:
    """``ilic sweep`` in its own process, SIGINT once rows are in the file: exit 130 with one
    line, the workers gone, the rows kept, and the rerun runs only the others."""
    import subprocess
    import sys
    import time

    from ilic.sweep import design

    sweep_file = tmp_path / "slow.toml"
    sweep_file.write_text(
        'name = "slow"\nexperiment = "tt3000"\ntrials = 6\n[set]\ntrial.samples = 600\n'
        '[[axis]]\nfield = "law.gamma"\nlow = 0.2\nhigh = 1.2\ncount = 12\n'
        '[[axis]]\nfield = "plant.scenario"\nvalues = ["ideal", "realistic"]\n'
    )
    results = tmp_path / "slow.parquet"
    ilic = Path(sys.executable).with_name("ilic")  # the console script beside this Python
    command = [str(ilic), "sweep", str(sweep_file), "--results", str(results), "--workers", "2",
               "--no-progress"]  # fmt: skip
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, preexec_fn=default_signals)  # fmt: skip
    deadline = time.monotonic() + 120
    while not results.exists() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 130, (out, err)
    assert err.count("\n") == 1 and "Traceback" not in err, err  # one line, as any stop
    kept = read_results(results).rows
    total = len(design(read_sweep_file(sweep_file)))
    assert 0 < len(kept) < total
    rerun = run_sweep(read_sweep_file(sweep_file), results=results, workers=1, progress=False)
    assert rerun.skipped == len(kept) and rerun.ran == total - len(kept)
    assert len(read_results(results).rows) == total

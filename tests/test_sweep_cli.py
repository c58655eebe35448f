"""``ilic sweep`` and ``ilic sweep-plot``: a run on a local cluster of one worker, its table
and JSON, the rerun that skips every point, the map, and the bad inputs (one line, exit 2)."""

from __future__ import annotations

import json
import socket

import pytest

from ilic.cli.main import main
from ilic.sweep import experiment_fields, read_results

SWEEP = """name = "cli"
experiment = "tt3000"
trials = 2

[set]
trial.samples = 300

[[axis]]
field = "law.gamma"
values = [0.4, 0.8]

[[axis]]
field = "gains.kp"
index = 0
scale = true
values = [0.5, 1.0]
"""


@pytest.fixture()
def sweep_file(tmp_path):
    path = tmp_path / "cli.toml"
    path.write_text(SWEEP)
    return path


def test_sweep_then_plot(sweep_file, tmp_path, capsys) -> None:
    results, histories = tmp_path / "cli.csv", tmp_path / "histories"
    assert main(["sweep", str(sweep_file), "--results", str(results), "--workers", "1",
                 "--no-progress", "--histories", str(histories)]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "ran 4 points (skipped 0 already in" in out and "on 1 worker in" in out
    assert f"wrote {results}" in out
    rows = read_results(results).rows
    assert len(rows) == 4 and {r["law.gamma"] for r in rows} == {0.4, 0.8}
    from ilic.io.history import History

    for row in rows:  # the histories asked for, one per point, with the point's values
        history = History.load(row["history"])
        assert len(history) == row["trials_run"] == 2
        assert history.metadata["sweep"]["values"]["law.gamma"] == row["law.gamma"]
        assert history.metadata["learner"] and "x_ideal" in history.reference
    assert main(["sweep", str(sweep_file), "--results", str(results), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert (report["ran"], report["skipped"], report["points"]) == (0, 4, 4)
    assert sum(report["totals"].values()) == 4
    assert main(["sweep-plot", str(results), "--x", "kp", "--json"]) == 0
    plotted = json.loads(capsys.readouterr().out)
    assert plotted["x"] == "gains.kp[0] scale" and plotted["y"] == "law.gamma"
    assert plotted["points"] == 4 and plotted["figure"] == str(results.with_suffix(".png"))
    assert results.with_suffix(".png").stat().st_size > 10_000
    eq17 = plotted["agreement"]["eq17"]  # plant inversion: p = |1 - γ| < 1 at every point
    assert eq17["predicted_yes"]["points"] == 4
    assert plotted["agreement"]["monotonic_check"]["not_predicted"] == 4  # no static L
    assert main(["sweep-plot", str(results)]) == 0
    assert "eq. 17: holds (p < 1)" in capsys.readouterr().out


def test_dry_run_and_set(sweep_file, tmp_path, capsys) -> None:
    results = tmp_path / "plan.parquet"
    settings = ["--set", "plant.scenario=realistic", "--set", "law.kind=model_based"]
    assert main(["sweep", str(sweep_file), "--results", str(results), "--dry-run", "--json",
                 *settings]) == 0  # fmt: skip
    plan = json.loads(capsys.readouterr().out)
    assert (plan["points"], plan["to_run"]) == (4, 4) and not results.exists()


def one_line_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    return err.strip()


def test_bad_inputs(sweep_file, tmp_path, capsys) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text(SWEEP.replace('field = "law.gamma"', 'field = "law.gama"'))
    assert one_line_error(capsys, ["sweep", str(bad), "--dry-run"]) == (
        f"error: {bad}: axis 'law.gama': 'law.gama' is not a field of experiment 'tt3000'; "
        f"fields: {', '.join(experiment_fields())}"
    )
    bad.write_text(SWEEP.replace("values = [0.4, 0.8]", "values = []"))
    assert one_line_error(capsys, ["sweep", str(bad), "--dry-run"]) == (
        f"error: {bad}: axis 1: axis 'law.gamma': values is empty; give at least one value"
    )
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    assert one_line_error(capsys, ["sweep", str(sweep_file), "--scheduler", address,
                                   "--results", str(tmp_path / "r.parquet")]).startswith(
        f"error: no Dask scheduler answers at {address} (waited 5 s): "
    )  # fmt: skip
    other = tmp_path / "other.parquet"
    assert main(["sweep", str(sweep_file), "--results", str(other), "--dry-run"]) == 0
    capsys.readouterr()
    from ilic.sweep import read_sweep_file
    from ilic.sweep.runner import results_metadata
    from ilic.sweep.store import ResultsStore

    store = ResultsStore.open(other, results_metadata(read_sweep_file(sweep_file)))
    store.add({"point": 0, "key": "k", "law.gamma": 0.5, "gains.kp[0] scale": 1.0,
               "outcome": "monotonic"})  # fmt: skip
    store.flush()
    assert one_line_error(capsys, ["sweep", str(sweep_file), "--results", str(other),
                                   "--set", "trials=3", "--dry-run"]) == (
        f"error: {other} holds the points of another sweep ('cli': its experiment differs: "
        "trials 2 here, 3 in this sweep); refusing to mix them: give this sweep another "
        "results file"
    )  # fmt: skip
    assert one_line_error(capsys, ["sweep", str(sweep_file), "--results", "r.json"]) == (
        "error: results file must end in .parquet or .csv, got r.json"
    )
    assert one_line_error(capsys, ["sweep-plot", str(other), "--x", "nope"]) == (
        f"error: no axis 'nope' in {other}; axes: 'law.gamma', 'gains.kp[0] scale'"
    )
    for name, damage, message in (
        ("truncated.csv", lambda lines: lines[:2] + [lines[2][:6]],
         "line 3: not one value per column of the header (truncated?)"),
        ("nan.csv", lambda lines: [*lines[:2], lines[2].replace(",0.5,", ",nan,")],
         "line 3: axis 'law.gamma' is nan"),
        ("twice.csv", lambda lines: [*lines, lines[2]], "line 4: point k again (a sweep "
         "writes one row a point)"),
        ("outcome.csv", lambda lines: [*lines[:2], lines[2].replace("monotonic", "monoton")],
         "line 3: outcome 'monoton' is none of monotonic, converged_after_growth, diverged, "
         "error"),
        ("no_axis.csv", lambda lines: [lines[0], lines[1].replace("law.gamma", "law.gama"),
                                       *lines[2:]], "line 3: no value of axis 'law.gamma'"),
    ):  # fmt: skip
        results = tmp_path / name
        ResultsStore.open(tmp_path / "rows.csv", store.metadata).add(store.results.rows[0])
        lines = (tmp_path / "rows.csv").read_text().splitlines()
        results.write_text("\n".join(damage(lines)) + "\n")
        assert one_line_error(capsys, ["sweep-plot", str(results)]) == (
            f"error: {results}, {message}"
        )
    for extra in (["--dry-run"], ["--workers", "1"]):  # refused before any point runs
        assert one_line_error(capsys, ["sweep", str(sweep_file), "--results", str(tmp_path /
                                       "k.csv"), "--set", "trials=5000000", *extra]).startswith(
            f"error: {sweep_file}: 5000000 trials of 300 samples x 3 joints (each point's run) "
            "would need about"
        )  # fmt: skip
    assert not (tmp_path / "k.csv").exists()
    assert one_line_error(capsys, ["sweep", str(sweep_file), "--results", str(tmp_path / "k.csv"),
                                   "--histories", str(bad), "--workers", "1"]) == (
        f"error: cannot keep the points' histories in {bad}: it is a file"
    )  # fmt: skip
    assert one_line_error(capsys, ["sweep", "no_such_sweep"]).startswith(
        "error: sweep file not found: no_such_sweep (bundled sweeps: tt3000_map)"
    )

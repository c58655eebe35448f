"""Fresh hostile inputs, each refused as bad input: a reference whose time or duration no
memory holds, a log or feedforward row with more values than its header has columns, a bag
option given with a CSV log; and the viewer's, the history's and the sweep's API refuse
wrong types with an IlicError that names the argument.

CLI cases: exit 2, one line on stderr (no traceback), every input's sha256 unchanged and no
output written.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest

import ilic
import ilic.reference
from ilic.cli.main import main
from ilic.errors import IlicError, InputError, SweepError
from ilic.io.history import History
from ilic.sweep.axis import Axis
from ilic.sweep.maps import agreement
from ilic.viz import animate, load_history, port_in_use, robot_for_history, select_trials

FS = "100"
JOINTS = ["joint1", "joint2", "joint3"]

#: A small experiment: the TT3000 in joint space, two waypoints, 51 samples at 100 Hz.
SMALL = """name = "small"
trials = 2

[robot]
name = "tt3000"

[task]
kind = "joint"

[reference]
kind = "waypoints"
waypoints = [[0.0, 0.0, 2.0, 1.9], [0.5, 0.01, 2.1, 1.8]]

[target]
inertia = [50.0, 40.0, 40.0]
damping = [200.0, 200.0, 200.0]
stiffness = [800.0, 1000.0, 1000.0]

[gains]
design = "given"
kp = [16000.0, 2191.0, 444.0]
kv = [1385.0, 139.0, 28.0]

[law]
kind = "constant"
L = [0.5, 0.1, 0.05]

[trial]
sampling_rate = 100.0
"""

#: (case, (old text, new text) in SMALL, the start of the message after "FILE, line N: ").
FILE_CASES = [
    ("a waypoint at 1e308 s", ("[0.5, 0.01, 2.1, 1.8]", "[1e308, 0.01, 2.1, 1.8]"),
     "trial: a trial of 1e+308 s at 100 Hz has more samples than any memory holds"),
    ("a duration of 1e308 s",
     ("[0.5, 0.01, 2.1, 1.8]]", "[0.5, 0.01, 2.1, 1.8]]\nduration = 1e308"),
     "trial: a trial of 1e+308 s at 100 Hz has more samples than any memory holds"),
]  # fmt: skip


def csv_text(header: list[str], rows) -> str:
    body = "\n".join(",".join(repr(float(v)) for v in row) for row in rows)
    return ",".join(header) + "\n" + body + "\n"


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """The experiment files of FILE_CASES, a learner state, its log with a row too long, and
    a feedforward with a row too long."""
    folder = tmp_path_factory.mktemp("fresh")
    (folder / "small.toml").write_text(SMALL)
    for number, (case, (old, new), _) in enumerate(FILE_CASES):
        assert old in SMALL, case
        (folder / f"case{number}.toml").write_text(SMALL.replace(old, new, 1))
    time = np.arange(60) / float(FS)
    q, _, _ = ilic.reference.paper_reference(244.0).evaluate(time)
    rows = [(t, *r) for t, r in zip(time, q, strict=True)]
    (folder / "t.csv").write_text(csv_text(["time", *JOINTS], rows))
    argv = ["learn-init", "--trajectory", str(folder / "t.csv"), "--fs", FS, "--Mm", "50,40,40",
            "--Cm", "200,200,200", "--Km", "800,1000,1000", "--L", "0.5,0.1,0.05", "--out",
            str(folder / "s.npz")]  # fmt: skip
    assert main(argv) == 0
    columns = ["time", *(f"{c}_{j}" for c in "qFm" for j in JOINTS)]
    rows = [(t, *r, *([0.0] * 6)) for t, r in zip(time, q, strict=True)]
    log = csv_text(columns, rows).splitlines()
    (folder / "log.csv").write_text("\n".join(log) + "\n")
    log[10] += ",7.0"  # one value more than the header's columns
    (folder / "long_row.csv").write_text("\n".join(log) + "\n")
    feedforward = csv_text(["time", *(f"m_{j}" for j in JOINTS)],
                           [(t, 0, 0, 0) for t in np.arange(51) / 100.0]).splitlines()  # fmt: skip
    feedforward[5] += ",1.0,2.0"
    (folder / "m_long_row.csv").write_text("\n".join(feedforward) + "\n")
    return folder


def sha256_of(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


STEP = ["learn-step", "--state", "{D}/s.npz", "--out", "{D}/out/m.csv"]

#: (case, argv with {D} for the inputs' folder, the start of the message on stderr).
OPTION_CASES = [
    ("learn-step: a log row longer than its header", [*STEP, "--log", "{D}/long_row.csv"],
     "error: {D}/long_row.csv, line 11: 11 values, but the header names 10 columns"),
    ("learn-step: --start with a CSV log", [*STEP, "--log", "{D}/log.csv", "--start", "1.0"],
     "error: --start need a bag or MCAP --log, got {D}/log.csv"),
    ("simulate: a feedforward row longer than its header", ["simulate", "{D}/small.toml",
     "--feedforward", "{D}/m_long_row.csv", "--log-out", "{D}/out/l.csv"],
     "error: {D}/m_long_row.csv, line 6: 6 values, but the header names 4 columns"),
]  # fmt: skip


@pytest.mark.parametrize(("case", "number"), [(c[0], i) for i, c in enumerate(FILE_CASES)],
                         ids=[c[0] for c in FILE_CASES])  # fmt: skip
def test_an_experiment_file_case(case, number, inputs, capsys) -> None:
    path = inputs / f"case{number}.toml"
    before = sha256_of(inputs)
    out = inputs / "out" / f"l{number}.csv"
    status = main(["simulate", str(path), "--log-out", str(out)])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert status == 2, (case, err)
    assert err.count("\n") == 1 and err.startswith(f"error: {path}, line "), err
    assert FILE_CASES[number][2] in err, err
    assert sha256_of(inputs) == before and not out.exists()


@pytest.mark.parametrize(("case", "argv", "message"), OPTION_CASES,
                         ids=[c[0] for c in OPTION_CASES])  # fmt: skip
def test_an_option_case(case, argv, message, inputs, capsys) -> None:
    before = sha256_of(inputs)
    status = main([a.replace("{D}", str(inputs)) for a in argv])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert status == 2, (case, err)
    assert err.count("\n") == 1 and err.startswith(message.replace("{D}", str(inputs))), err
    after = sha256_of(inputs)
    assert {k: after.get(k) for k in before} == before  # inputs unchanged
    assert set(after) - set(before) <= {"s.npz.lock"}  # no output (the state's lock may stay)


def test_a_bag_start_is_still_read_with_a_bag(inputs, capsys) -> None:
    """--start stays a bag's option: with a bag it is not the reason for a refusal."""
    (inputs / "bag").mkdir(exist_ok=True)
    argv = [*STEP, "--log", str(inputs / "bag"), "--joint-states", "/j", "--wrench", "/w",
            "--start", "1.0"]  # fmt: skip
    status = main([a.replace("{D}", str(inputs)) for a in argv])
    err = capsys.readouterr().err
    assert status == 2 and "--start" not in err, err
    (inputs / "bag").rmdir()


# -- the API ------------------------------------------------------------------------------
def test_the_api_refuses_wrong_types_naming_the_argument(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # nothing may be written
    cases = [
        # (what, the IlicError subclass, a pattern the message must match)
        (lambda: load_history(None), InputError, "path: a history's path must be a path"),
        (lambda: load_history(5), InputError, "path: a history's path must be a path, got int"),
        (lambda: animate(None), InputError, "path: a history's path must be a path"),
        (lambda: robot_for_history(None), InputError, "history must be an ilic History"),
        (lambda: robot_for_history("h.npz"), InputError, "history must be an ilic History"),
        (lambda: select_trials(None, None), InputError, "history must be an ilic History"),
        (lambda: port_in_use("abc"), InputError, r"port must be an integer in 0\.\.65535"),
        (lambda: port_in_use(-1), InputError, "port must be an integer in 0..65535, got -1"),
        (lambda: port_in_use(70000), InputError, "port must be an integer in 0..65535"),
        (lambda: port_in_use(True), InputError, "port must be an integer"),
        (lambda: History.save(History.__new__(History), None), InputError,
         "path: a history's path must be a path, got NoneType"),
        (lambda: agreement(None), InputError, "rows must be a list of results' rows"),
        (lambda: agreement(["a"]), InputError, "rows must be a list of results' rows"),
        (lambda: Axis("law.gamma", values=(math.nan,)), SweepError, "values must be finite"),
        (lambda: Axis("law.gamma", values=(0.5, math.inf)), SweepError,
         "values must be finite, got inf"),
    ]  # fmt: skip
    for make, kind, message in cases:
        with pytest.raises(kind, match=message) as raised:
            make()
        assert isinstance(raised.value, IlicError)
    assert not any(tmp_path.iterdir())

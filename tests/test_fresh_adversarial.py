"""Fresh hostile inputs, each refused as bad input: a reference whose time or duration no
memory holds, a log or feedforward row with more values than its header has columns, a bag
option given with a CSV log; and the viewer's, the history's and the sweep's API refuse
wrong types with an IlicError that names the argument.

CLI cases: exit 2, one line on stderr (no traceback), every input's sha256 unchanged and no
output written.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from small_inputs import FS, SMALL, assert_refused, sha256_of

import ilic
import ilic.reference
from ilic.cli.main import main
from ilic.errors import IlicError, InputError, SweepError
from ilic.io.history import History
from ilic.sweep.axis import Axis
from ilic.sweep.maps import agreement
from ilic.viz import animate, load_history, port_in_use, robot_for_history, select_trials

JOINTS = ["joint1", "joint2", "joint3"]


#: (case, (old text, new text) in SMALL, the start of the message after "FILE, line N: ").
FILE_CASES = [
    ("a waypoint at 1e308 s", ("[0.5, 0.01, 2.1, 1.8]", "[1e308, 0.01, 2.1, 1.8]"),
     "reference.waypoints: 1e+308 is beyond ±1e+15, where the trial's arithmetic overflows"),
    ("a duration of 1e308 s",
     ("[0.5, 0.01, 2.1, 1.8]]", "[0.5, 0.01, 2.1, 1.8]]\nduration = 1e308"),
     "reference.duration: 1e+308 is beyond ±1e+15"),
    ("a duration of 1e14 s",
     ("[0.5, 0.01, 2.1, 1.8]]", "[0.5, 0.01, 2.1, 1.8]]\nduration = 1e14"),
     "trial: a trial of 10000000000000001 samples x 3 joints would need about"),
    ("1e17 trials", ("trials = 2", "trials = 100000000000000000"),
     "trials: 100000000000000000 trials would need about"),
    ("-1 trials", ("trials = 2", "trials = -1"), "trials must be an integer >= 1, got -1"),
    ("a target stiffness of 1e308", ("stiffness = [800.0,", "stiffness = [1e308,"),
     "target.stiffness: 1e+308 is beyond ±1e+15"),
    ("a target stiffness of 1e14", ("stiffness = [800.0,", "stiffness = [1e14,"),
     "target.stiffness: the target's stiffness makes a mode of 1.41e+06 rad/s, beyond 1e+05 "
     "rad/s (1000 x the 100 Hz sampling rate)"),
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


STEP = ["learn-step", "--state", "{D}/s.npz", "--out", "{D}/out/m.csv"]

#: (case, argv with {D} for the inputs' folder, the start of the message on stderr).
OPTION_CASES = [
    ("robot-info: --q 1e308", ["robot-info", "tt3000", "--q", "1e308,0,0"],
     "error: --q: joint1 = 1e+308 is far outside joint1's range"),
    ("run: --port -5 without --view", ["run", "{D}/small.toml", "--trials", "1", "--port", "-5",
     "--no-figures", "--no-viewer", "--out", "{D}/out/r"], "error: --port must be in 1..65535"),
    ("check-gains: --Mm 1e308", ["check-gains", "--fs", "100", "--Mm", "1e308", "--Cm",
     "200,200,200", "--Km", "800,1000,1000", "--L", "0.5"],
     "error: --Mm: 1e+308 is beyond ±1e+15, where the trial's arithmetic overflows"),
    ("check-gains: --L 1e308", ["check-gains", "--fs", "100", "--Mm", "50,40,40", "--Cm",
     "200,200,200", "--Km", "800,1000,1000", "--L", "1e308"], "error: --L: 1e+308 is beyond"),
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
    assert_refused(status, err, f"error: {path}, line ", case)
    assert FILE_CASES[number][2] in err, err
    assert sha256_of(inputs) == before and not out.exists()


@pytest.mark.parametrize(("case", "argv", "message"), OPTION_CASES,
                         ids=[c[0] for c in OPTION_CASES])  # fmt: skip
def test_an_option_case(case, argv, message, inputs, capsys) -> None:
    before = sha256_of(inputs)
    status = main([a.replace("{D}", str(inputs)) for a in argv])
    assert_refused(status, capsys.readouterr().err, message.replace("{D}", str(inputs)), case)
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


# -- a history's metadata -----------------------------------------------------------------
@pytest.fixture(scope="module")
def history_dir(tmp_path_factory) -> Path:
    """A history directory of one trial written by ilic.learn (51 samples at 100 Hz)."""
    folder = tmp_path_factory.mktemp("history")
    robot = ilic.load_robot("tt3000")
    time = np.arange(51) / float(FS)
    q, _, _ = ilic.reference.paper_reference(244.0).evaluate(time)
    setup = ilic.Setup(
        robot,
        ilic.JointSpace(robot),
        ilic.TargetImpedance([50.0, 40.0, 40.0], [200.0] * 3, [800.0, 1e3, 1e3]),
        ilic.FeedbackGains([16000.0, 400.0, 200.0], [1600.0, 40.0, 20.0]),
        ilic.reference.SampledTrajectory(time, q),
        ilic.TrialSettings(100.0, 51),
    )
    ilic.learn(setup, ilic.LearningLaw(np.diag([0.5, 0.1, 0.05])), 1, path=folder / "h",
               progress=False)  # fmt: skip
    return folder / "h"


#: (command, metadata field, its value, the message after "HISTORY is damaged: ").
METADATA_CASES = [
    ("export", "sampling_rate", "x", "its metadata's sampling_rate must be a number > 0 [Hz], "
     "got 'x'"),
    ("export", "sampling_rate", 0, "its metadata's sampling_rate must be a number > 0"),
    ("export", "sampling_rate", -100.0, "its metadata's sampling_rate must be a number > 0"),
    ("export", "samples", -1, "its metadata's samples must be an integer >= 1, got -1"),
    ("export", "samples", "60", "its metadata's samples must be an integer >= 1, got '60'"),
    ("export", "joint_names", 5, "its metadata's joint_names must be a list of names, got 5"),
    ("export", "joint_names", ["a"], "its metadata's joint_names name 1 joints, its reference "
     "q_d has 3"),
    ("export", "Kp", "x", "its metadata's Kp must be a square matrix of numbers, got 'x'"),
    ("export", "Kp", [[1.0]], "its metadata's Kp must be 3 x 3, got shape (1, 1)"),
    ("export", "impedance", {"Mm": [[1.0]]},
     "its metadata's impedance Mm must be 3 x 3, got shape (1, 1)"),
    ("export", "impedance", {"Mm": np.eye(3).tolist()}, "its metadata's impedance has no Cm"),
    ("export", "urdf", "/dev/zero", "its metadata's urdf '/dev/zero' is not a regular file: it "
     "is a character device"),
    ("view", "sampling_rate", "x", "its metadata's sampling_rate must be a number > 0"),
    ("view", "urdf", 5, "its metadata's urdf must be text, got int 5"),
]  # fmt: skip


@pytest.mark.parametrize(("command", "field", "value", "message"), METADATA_CASES,
                         ids=[f"{c[0]} {c[1]}={c[2]!r}" for c in METADATA_CASES])  # fmt: skip
def test_a_history_s_hostile_metadata_is_bad_input(command, field, value, message, history_dir,
                                                   tmp_path, capsys) -> None:  # fmt: skip
    import json
    import shutil

    folder = tmp_path / "h"
    shutil.copytree(history_dir, folder)
    manifest = folder / "history.json"
    info = json.loads(manifest.read_text())
    info["metadata"][field] = value
    manifest.write_text(json.dumps(info))
    before = sha256_of(tmp_path)
    out = tmp_path / "out"
    argv = (["export", str(folder), "--out", str(out / "m")] if command == "export"
            else ["view", str(folder), "--html", str(out / "v.html")])  # fmt: skip
    status = main(argv)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert status == 2, err
    assert err.startswith(f"error: {folder} is damaged: {message}"), err
    assert err.count("\n") == 1
    assert sha256_of(tmp_path) == before and not out.exists()


def test_export_never_replaces_a_file_that_is_not_an_export(history_dir, inputs, tmp_path,
                                                             capsys) -> None:  # fmt: skip
    """--out STEM names STEM.csv and STEM.npz: a trajectory or a learner state there stays."""
    before = sha256_of(inputs)
    for stem, name, what in (("t", "t.csv", "a file with the header 'time,joint1"),
                             ("s", "s.npz", "an archive of other arrays")):  # fmt: skip
        status = main(["export", str(history_dir), "--out", str(inputs / stem)])
        err = capsys.readouterr().err
        assert status == 2 and err.count("\n") == 1, err
        assert err.startswith(f"error: refusing to replace {inputs / name}: it is {what}"), err
    assert sha256_of(inputs) == before
    out = tmp_path / "again"
    for _ in range(2):  # an earlier export is replaced
        assert main(["export", str(history_dir), "--out", str(out)]) == 0
    capsys.readouterr()


def test_a_history_ilic_wrote_loads_with_its_metadata(history_dir) -> None:
    history = History.load(history_dir)
    assert history.metadata["sampling_rate"] == 100.0 and history.metadata["samples"] == 51


def test_the_viewer_refuses_a_history_s_robot_its_urdf_does_not_describe(
    history_dir, tmp_path
) -> None:
    import json
    import shutil

    from ilic.errors import HistoryError

    folder = tmp_path / "h"
    shutil.copytree(history_dir, folder)
    manifest = folder / "history.json"
    info = json.loads(manifest.read_text())
    info["metadata"]["robot"] = "no_such_robot"
    manifest.write_text(json.dumps(info))
    with pytest.raises(HistoryError, match="recorded on robot 'no_such_robot', its URDF .* "
                                           "describes robot 'tt3000'"):  # fmt: skip
        robot_for_history(History.load(folder))


# -- a sweep's dry run checks what the run checks -----------------------------------------
SWEEP = """name = "s"
experiment = "small.toml"
trials = 1
sampling = "grid"

[[axis]]
field = "law.L"
index = [0]
values = [0.1, 0.2]
"""

#: (case, (old, new) in SWEEP, options after --dry-run, the start of the message).
SWEEP_CASES = [
    ("results in /proc", ('sampling = "grid"', 'sampling = "grid"\nresults = "/proc/r.csv"'),
     [], "error: cannot write /proc/r.csv: "),
    ("--results in /proc", None, ["--results", "/proc/x.csv"], "error: cannot write /proc/x.csv"),
    ("--results under a file", None, ["--results", "{D}/small.toml/x.csv"],
     "error: cannot write --results {D}/small.toml/x.csv: {D}/small.toml is not a "
            "directory"),
    ("histories a file", ('sampling = "grid"', 'sampling = "grid"\nhistories = "t.csv"'),
     [], "error: cannot keep the points' histories in {D}/t.csv: it is a file"),
    ("--histories a file", None, ["--histories", "{D}/t.csv"],
     "error: cannot keep the points' histories in {D}/t.csv: it is a file"),
    ("--scheduler garbage", None, ["--scheduler", "not a url"],
     "error: scheduler must be an address [SCHEME://]HOST:PORT (tcp://HOST:8786), got 'not a "
     "url'"),
    ("--scheduler without a port", None, ["--scheduler", "tcp://host"],
     "error: scheduler must be an address"),
    ("--scheduler of another scheme", None, ["--scheduler", "http://host:8786"],
     "error: scheduler 'http://host:8786': unknown scheme 'http'"),
    ("an axis of trials -1", ('field = "law.L"\nindex = [0]\nvalues = [0.1, 0.2]',
                              'field = "trials"\nvalues = [2, -1]'), [],
     "error: {D}/sw.toml: at trials = -1: {D}/small.toml, line 2: trials: trials must be "
            "an integer >= 1, got -1"),
    ("an axis of sampling rates 0", ('field = "law.L"\nindex = [0]\nvalues = [0.1, 0.2]',
                                     'field = "trial.sampling_rate"\nvalues = [100.0, 0.0]'), [],
     "error: {D}/sw.toml: axis 'trial.sampling_rate' = 0.0: no experiment builds with it: "),
    ("an axis of delays beyond the trial",
     ('field = "law.L"\nindex = [0]\nvalues = [0.1, 0.2]', 'field = "plant.delay"\n'
      "values = [0, 1000]"), [], "error: {D}/sw.toml: axis 'plant.delay' = 1000: no experiment "
     "builds with it: "),
]  # fmt: skip


@pytest.mark.parametrize(("case", "change", "options", "message"), SWEEP_CASES,
                         ids=[c[0] for c in SWEEP_CASES])  # fmt: skip
def test_a_sweep_s_dry_run_refuses_what_its_run_would(case, change, options, message, inputs,
                                                      monkeypatch, capsys) -> None:  # fmt: skip
    monkeypatch.chdir(inputs)
    old, new = change or ('name = "s"', 'name = "s"')
    assert old in SWEEP, case
    sweep = inputs / "sw.toml"
    sweep.write_text(SWEEP.replace(old, new, 1))
    before = sha256_of(inputs)
    extra = [o.replace("{D}", str(inputs)) for o in options]
    if "--results" not in extra and "results" not in new:
        extra += ["--results", str(inputs / "out" / "r.csv")]
    status = main(["sweep", str(sweep), "--dry-run", *extra])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert status == 2, (case, err)
    assert err.count("\n") == 1 and err.startswith(message.replace("{D}", str(inputs))), err
    assert sha256_of(inputs) == before and not (inputs / "out").exists()


def test_a_sweep_s_dry_run_of_a_good_sweep_still_says_what_would_run(
    inputs, monkeypatch, capsys
) -> None:
    monkeypatch.chdir(inputs)
    (inputs / "sw.toml").write_text(SWEEP)
    before = sha256_of(inputs)
    assert (
        main(
            [
                "sweep",
                str(inputs / "sw.toml"),
                "--dry-run",
                "--results",
                str(inputs / "out" / "r.csv"),
                "--scheduler",
                "tcp://127.0.0.1:8786",
            ]
        )
        == 0
    )
    assert "2 points to run" in capsys.readouterr().out
    assert sha256_of(inputs) == before and not (inputs / "out").exists()


# -- the API, more ------------------------------------------------------------------------
def test_the_api_refuses_booleans_shapes_and_empty_lists_naming_the_argument(
    inputs, history_dir, tmp_path, monkeypatch
) -> None:
    import dataclasses

    from ilic.experiments.compare import readme_table
    from ilic.io import Checkpoints, read_log, write_feedforward, write_log
    from ilic.viz import LiveView

    monkeypatch.chdir(tmp_path)  # nothing may be written
    record = History.load(history_dir)[0]
    cases = [
        (lambda: ilic.TargetImpedance(True, True, True), "inertia \\(M_m\\) must be numeric, "
         "got booleans: True"),
        (lambda: ilic.TargetImpedance([50.0, True, 40.0], [1.0] * 3, [1.0] * 3),
         "inertia \\(M_m\\) must be numeric, got booleans"),
        (lambda: ilic.FeedbackGains(np.array([True, True, True]), [1.0] * 3),
         "must be numeric, got booleans"),
        (lambda: ilic.LearningLaw(np.zeros((3, 3, 3))), "learning gain L must be a diagonal "
         "\\(m,\\) or an \\(n, m\\) matrix, got shape \\(3, 3, 3\\)"),
        (lambda: ilic.learn(None, None, 1, progress="yes"), "setup must be an ilic.Setup"),
        (lambda: read_log(inputs / "log.csv", [], ("joint1",)), "joints must name at least "
         "one, got an empty list"),
        (lambda: read_log(inputs / "log.csv", JOINTS, ()), "axes must name at least one"),
        (lambda: read_log(inputs / "log.csv", ["joint1", "joint1"], JOINTS),
         "joints must be distinct, non-empty names, got 'joint1' twice"),
        (lambda: Checkpoints([]), "paths must name at least one history, got an empty list"),
        (lambda: write_feedforward("m.csv", np.arange(3.0), np.zeros((3, 3)), ["a,b", "c", "d"]),
         "joints: 'a,b' cannot name a CSV column: it holds ','"),
        (lambda: write_log("l.csv", read_log(inputs / "log.csv", JOINTS, JOINTS),
                           ["a\nb", "c", "d"], JOINTS),
         "joints: 'a.nb' cannot name a CSV column: it holds '.n'"),
        (lambda: write_log("l.csv", read_log(inputs / "log.csv", JOINTS, JOINTS),
                           ["", "c", "d"], JOINTS),
         "joints must be distinct, non-empty names, got an empty name ''"),
        (lambda: dataclasses.replace(record, q=np.zeros((5, 3))), "TrialRecord.q must have "
         "shape \\(51, 3\\) like q, got \\(5, 3\\)"),
        (lambda: dataclasses.replace(record, w=np.zeros((51, 2))), "TrialRecord.xd must have "
         "shape \\(51, 2\\) like x|TrialRecord.w must have shape \\(51, 3\\)"),
        (lambda: dataclasses.replace(record, contact=np.zeros(3, dtype=bool)),
         "TrialRecord.contact must have shape \\(51,\\)"),
        (lambda: LiveView("x"), "port must be an integer in 0..65535 or None"),
        (lambda: LiveView(fps=True), "fps must be a positive number"),
        (lambda: LiveView(ghost="x"), "ghost must be 'auto'"),
        (lambda: readme_table("x"), "figure must be the path of a .png file, got 'x'"),
        (lambda: readme_table("x.png", trials=0), "trials must be an integer >= 1, got 0"),
        (lambda: readme_table("/proc/x.png"), "cannot write /proc/x.png"),
    ]  # fmt: skip
    for make, message in cases:
        with pytest.raises(IlicError, match=message):
            make()
    assert not any(tmp_path.iterdir())
    LiveView(None)  # the first free port from 7000: not an error


def test_learn_refuses_progress_that_is_not_a_boolean(history_dir) -> None:
    history = History.load(history_dir)
    from ilic.experiments.source import experiment_from_history

    experiment = experiment_from_history(history, str(history_dir))
    with pytest.raises(InputError, match="progress must be True or False, got str 'yes'"):
        ilic.learn(experiment.setup, experiment.law, 1, progress="yes")


def test_view_refuses_an_empty_trials_list(history_dir, tmp_path, capsys) -> None:
    out = tmp_path / "v.html"
    assert main(["view", str(history_dir), "--trials", "", "--html", str(out)]) == 2
    assert capsys.readouterr().err == "error: --trials must name trials (e.g. 0,-1), got ''\n"
    assert not out.exists()

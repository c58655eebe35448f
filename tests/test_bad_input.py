"""Bad input is refused, not accepted: an experiment file's key that its kind does not read,
a name that is not one folder, joint values far beyond the URDF's limits, delays as long as
the trial, cutoffs above Nyquist, a log with a column twice; and the API refuses wrong types
(None, text, a list of text, nan, a dict) with an IlicError that names the argument.

CLI cases: exit 2, one line on stderr (no traceback), every input's sha256 unchanged.
"""

from __future__ import annotations

import math
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from small_inputs import FS, GAINS, SMALL, assert_refused, sha256_of

import ilic
import ilic.reference
from ilic.cli.main import main
from ilic.errors import (
    ExperimentFileError,
    HistoryError,
    IlicError,
    InputError,
    JointNotFoundError,
    LogError,
    SweepError,
)
from ilic.experiments.contact import TableTask, waypoint_path
from ilic.experiments.experiment import Experiment
from ilic.experiments.experiment_file import parse_experiment
from ilic.io.history import Checkpoints, History
from ilic.io.logs import TrialLog, read_feedforward, read_log, write_feedforward, write_log
from ilic.learner import LearnerState
from ilic.sweep import make_sweep
from ilic.sweep.axis import Axis

JOINTS = ["joint1", "joint2", "joint3"]

GIVEN = 'design = "given"\nkp = [16000.0, 2191.0, 444.0]\nkv = [1385.0, 139.0, 28.0]'


def before_trial(table: str) -> tuple[str, str]:
    """A table inserted before [trial]."""
    return "[trial]", f"{table}\n\n[trial]"


#: (case, (old text, new text) in SMALL, the start of the message after "FILE, line N: ").
FILE_CASES = [
    ("name climbs out of out/", ('name = "small"', 'name = "../../x"'),
     "name must be one folder name"),
    ("name empty", ('name = "small"', 'name = ""'), "name must be a non-empty string, got ''"),
    ("name is ..", ('name = "small"', 'name = ".."'), "name must be one folder name"),
    ("name with a NUL", ('name = "small"', 'name = "a\\u0000b"'), "name must be one folder"),
    ("name of 300 characters", ('name = "small"', f'name = "{"x" * 300}"'),
     "name must be one folder name"),
    ("robot.name empty", ('name = "tt3000"', 'name = ""'),
     "robot.name must be a non-empty string, got ''"),
    ("robot.urdf blank", ('name = "tt3000"', 'urdf = "  "'), "robot.urdf must be a non-empty"),
    ("joint task with a start", ('kind = "joint"', 'kind = "joint"\nstart = "yoga"'),
     "task.start is not a setting of kind 'joint' (only of 'position', 'pose')"),
    ("joint task with a frame", ('kind = "joint"', 'kind = "joint"\nframe = "link3"'),
     "task.frame is not a setting of kind 'joint'"),
    ("waypoints 50 m beyond joint1's limit", ("[0.5, 0.01, 2.1, 1.8]", "[0.5, 50.0, 2.1, 1.8]"),
     "reference.waypoints: row 2: joint1 = 50 is far outside joint1's range"),
    ("waypoints 20 rad beyond joint3's", ("[0.5, 0.01, 2.1, 1.8]", "[0.5, 0.01, 2.1, -20.0]"),
     "reference.waypoints: row 2: joint3 = -20 is far outside joint3's range"),
    ("plant.delay 1e9", before_trial("[plant]\ndelay = 1000000000"),
     "plant: plant.actuators.delay (1000000000 samples) must be shorter than the trial (51"),
    ("plant.delay the trial's length", before_trial("[plant]\ndelay = 51"),
     "plant: plant.actuators.delay (51 samples) must be shorter than the trial"),
    ("law.lead the trial's length", ('L = [0.5, 0.1, 0.05]', 'L = [0.5, 0.1, 0.05]\nlead = 51'),
     "law.lead: law.lead must be a whole number of samples >= 0 and shorter than the trial"),
    ("sensing.velocity_cutoff above Nyquist", before_trial("[sensing]\nvelocity_cutoff = 1000.0"),
     "sensing.velocity_cutoff: must not exceed the Nyquist frequency 50 Hz"),
    ("learner.derivative_cutoff above Nyquist",
     before_trial("[learner]\nderivative_cutoff = 1000.0"),
     "learner.derivative_cutoff: cutoff_hz must lie between one cycle per trial"),
    ("learner.derivative_cutoff per axis above Nyquist",
     before_trial("[learner]\nderivative_cutoff = [10.0, 10.0, 60.0]"),
     "learner.derivative_cutoff: cutoff_hz[2] must lie between"),
    ("law.q_cutoff above Nyquist", ('L = [0.5, 0.1, 0.05]', 'L = [0.5, 0.1, 0.05]\nq_cutoff = 1e3'),
     "law.q_cutoff: law.q_cutoff must be below the Nyquist frequency 50 Hz"),
    ("kp with design matched", ('design = "given"', 'design = "matched"'),
     "gains.kp is not a setting of design 'matched' (only of 'given'): gains.design = 'matched' "
     "reads at"),
    ("at with design given", ('design = "given"', 'design = "given"\nat = 0.1'),
     "gains.at is not a setting of design 'given'"),
    ("max_sag with design matched", (GIVEN, 'design = "matched"\nmax_sag = 0.01'),
     "gains.max_sag is not a setting of design 'matched' (only of 'gravity')"),
    ("L with plant_inversion", ('kind = "constant"', 'kind = "plant_inversion"'),
     "law.L is not a setting of kind 'plant_inversion' (only of 'constant')"),
    ("gamma with constant", ('L = [0.5, 0.1, 0.05]', 'L = [0.5, 0.1, 0.05]\ngamma = 0.5'),
     "law.gamma is not a setting of kind 'constant'"),
    ("regularization with constant", ('L = [0.5, 0.1, 0.05]',
                                      'L = [0.5, 0.1, 0.05]\nregularization = 0.1'),
     "law.regularization is not a setting of kind 'constant' (only of 'norm_optimal')"),
    ("lead with tracking", ('kind = "constant"\nL = [0.5, 0.1, 0.05]',
                            'kind = "tracking"\nlead = 2'),
     "law.lead is not a setting of kind 'tracking'"),
    ("gamma with pd", ('kind = "constant"\nL = [0.5, 0.1, 0.05]', 'kind = "pd"\ngamma = 0.5'),
     "law.gamma is not a setting of kind 'pd': kind 'pd' (the PD loop alone) learns nothing"),
    ("q_order without q_cutoff", ('L = [0.5, 0.1, 0.05]', 'L = [0.5, 0.1, 0.05]\nq_order = 2'),
     "law.q_order is read only with law.q_cutoff"),
    ("waypoints with kind paper", ('kind = "waypoints"', 'kind = "paper"'),
     "reference.waypoints is not a setting of kind 'paper' (only of 'waypoints'): "
     "reference.kind = 'paper' reads none of them"),
    ("file with kind waypoints", ('kind = "waypoints"', 'kind = "waypoints"\nfile = "t.csv"'),
     "reference.file is not a setting of kind 'waypoints' (only of 'csv')"),
    ("stiffness without a plane", before_trial('[environment]\nkind = "none"\nstiffness = 1.0'),
     "environment.stiffness is not a setting of kind 'none' (only of 'plane')"),
    ("derivative_cutoff with central differences",
     before_trial('[learner]\ndifferentiation = "central"\nderivative_cutoff = 10.0'),
     "learner.derivative_cutoff is not a setting of differentiation 'central' (only of 'fft')"),
    ("end_window with central differences",
     before_trial('[learner]\ndifferentiation = "central"\nend_window = 1.0'),
     "learner.end_window is not a setting of differentiation 'central'"),
    ("safeguard settings with the safeguard off",
     before_trial("[learner]\nsafeguard = false\nsafeguard_growth = 2.0"),
     "learner.safeguard_growth is read only with learner.safeguard"),
    ("contact_normal without identification",
     before_trial('[learner]\ncontact_stiffness = "none"\ncontact_normal = [1.0, 0.0, 0.0]'),
     "learner.contact_normal is read only with learner.contact_stiffness"),
    ("a negative encoder resolution", before_trial("[sensing]\nencoder_resolution = [-1.0, 0, 0]"),
     "sensing.encoder_resolution: must be >= 0 (0: exact), got -1"),
    ("a negative sensing seed", before_trial("[sensing]\nseed = -1"),
     "sensing.seed: must be an integer >= 0, got -1"),
    ("force noise of the wrong length", before_trial("[sensing]\nforce_noise = [1.0]"),
     "sensing.force_noise: expected 3 values (one per task axis), got 1"),
]  # fmt: skip


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """The experiment files of FILE_CASES, a trajectory CSV, a learner state and its logs."""
    folder = tmp_path_factory.mktemp("bad_input")
    (folder / "small.toml").write_text(SMALL)
    for number, (case, (old, new), _) in enumerate(FILE_CASES):
        assert old in SMALL, case
        (folder / f"case{number:02d}.toml").write_text(SMALL.replace(old, new, 1))
    time = np.arange(60) / float(FS)
    q, _, _ = ilic.reference.paper_reference(244.0).evaluate(time)
    pairs = zip(time, q, strict=True)
    rows = "\n".join(",".join(repr(float(v)) for v in (t, *r)) for t, r in pairs)
    (folder / "t.csv").write_text("time,joint1,joint2,joint3\n" + rows + "\n")
    argv = ["learn-init", "--trajectory", str(folder / "t.csv"), "--fs", FS, *GAINS, "--L",
            "0.5,0.1,0.05", "--out", str(folder / "s.npz")]  # fmt: skip
    assert main(argv) == 0
    columns = ["time", *(f"{c}_{j}" for c in "qFm" for j in JOINTS)]
    values = [[t, *row, *([0.0] * 6)] for t, row in zip(time, q, strict=True)]
    body = "\n".join(",".join(repr(float(v)) for v in row) for row in values)
    (folder / "log.csv").write_text(",".join(columns) + "\n" + body + "\n")
    twice = [*columns, "q_joint2"]
    body = "\n".join(",".join(repr(float(v)) for v in [*row, row[2]]) for row in values)
    (folder / "twice.csv").write_text(",".join(twice) + "\n" + body + "\n")
    feedforward = "\n".join(f"{t!r},0,0,0,0" for t in time)
    (folder / "m_twice.csv").write_text("time,m_joint1,m_joint2,m_joint3,m_joint1\n" + feedforward)
    return folder


def run_cli(argv: list[str], capsys) -> tuple[int, str]:
    code = main(argv)
    return code, capsys.readouterr().err


INIT = ["learn-init", "--trajectory", "{D}/t.csv", "--fs", FS, *GAINS, "--L", "0.5,0.1,0.05",
        "--out", "{D}/out/s.npz", "--force"]  # fmt: skip
STEP = ["learn-step", "--state", "{D}/s.npz", "--out", "{D}/out/m.csv"]

#: (case, argv with {D} for the inputs' folder, the start of the message on stderr).
OPTION_CASES = [
    ("learn-init --delay the trial's length", [*INIT, "--delay", "60"],
     "error: --delay (60 samples) must be shorter than the trial (60 samples, 0.6 s)"),
    ("learn-init --delay 1e9", [*INIT, "--delay", "1000000000"],
     "error: --delay (1000000000 samples) must be shorter than the trial"),
    ("learn-init --cutoff above Nyquist", [*INIT, "--cutoff", "1000"],
     "error: --cutoff: cutoff_hz must lie between one cycle per trial 1.667 Hz and the Nyquist"),
    ("learn-init --q-cutoff above Nyquist", [*INIT, "--q-cutoff", "1000"],
     "error: --q-cutoff must lie in (0, 50) Hz, got 1000"),
    ("learn-init --cutoff with central differences", [*INIT, "--differentiation", "central",
     "--cutoff", "5"], "error: --cutoff is a setting of the FFT derivatives; --differentiation "
     "central reads none"),
    ("learn-init --end-degree with central differences", [*INIT, "--differentiation",
     "central", "--end-degree", "3"], "error: --end-degree is a setting of the FFT derivatives"),
    ("learn-init --q-order without --q-cutoff", [*INIT, "--q-order", "2"],
     "error: --q-order is the order of the Q-filter of --q-cutoff"),
    ("learn-step: a log with a column twice", [*STEP, "--log", "{D}/twice.csv"],
     "error: {D}/twice.csv: column 'q_joint2' appears twice in the header"),
    ("simulate: a feedforward with a column twice", ["simulate", "{D}/small.toml",
     "--feedforward", "{D}/m_twice.csv", "--log-out", "{D}/out/l.csv"],
     "error: {D}/m_twice.csv: column 'm_joint1' appears twice in the header"),
]  # fmt: skip


@pytest.mark.parametrize(("case", "number"), [(c[0], i) for i, c in enumerate(FILE_CASES)],
                         ids=[c[0] for c in FILE_CASES])  # fmt: skip
def test_an_experiment_file_case(case, number, inputs, capsys) -> None:
    """``simulate`` refuses the file before any trial: exit 2, one line naming the file, the
    line and the key; nothing changed, nothing written."""
    path = inputs / f"case{number:02d}.toml"
    before = sha256_of(inputs)
    out = inputs / "out" / f"l{number}.csv"
    status, err = run_cli(["simulate", str(path), "--log-out", str(out)], capsys)
    assert_refused(status, err, f"error: {path}", case)
    assert FILE_CASES[number][2] in err, err
    assert sha256_of(inputs) == before and not out.exists()


@pytest.mark.parametrize(("case", "argv", "message"), OPTION_CASES,
                         ids=[c[0] for c in OPTION_CASES])  # fmt: skip
def test_an_option_case(case, argv, message, inputs, capsys) -> None:
    before = sha256_of(inputs)
    filled = [a.replace("{D}", str(inputs)) for a in argv]
    status, err = run_cli(filled, capsys)
    assert_refused(status, err, message.replace("{D}", str(inputs)), case)
    after = sha256_of(inputs)
    assert {k: after.get(k) for k in before} == before  # inputs unchanged
    assert set(after) - set(before) <= {"s.npz.lock"}  # no output (the state's lock may stay)


def test_the_small_experiment_is_good(inputs, capsys, tmp_path) -> None:
    """The base of FILE_CASES runs: each case's refusal is its change's."""
    status, err = run_cli(["simulate", str(inputs / "small.toml"), "--log-out",
                           str(tmp_path / "l.csv")], capsys)  # fmt: skip
    assert status == 0, err


def test_a_sweep_that_switches_kind_drops_what_the_new_kind_does_not_read() -> None:
    """A new gains.design (or reference.kind, law.kind, ...) drops the old kind's settings
    unless they are given anew, as a new law.kind drops its law's."""
    spec = parse_experiment(SMALL)
    matched = spec.with_values({"gains.design": "matched"})
    assert "kp" not in matched.data["gains"] and "kv" not in matched.data["gains"]
    with pytest.raises(ExperimentFileError, match="gains.kp is not a setting of design 'matched'"):
        spec.with_values({"gains.design": "matched", "gains.kp": [1.0, 1.0, 1.0]})
    with pytest.raises(SweepError, match="name names the default results file"):
        make_sweep("a\nb", "tt3000", [Axis("law.gamma", values=(0.5,))])


# -- the API ------------------------------------------------------------------------------
def api_cases() -> list[tuple]:
    robot = ilic.load_robot("tt3000")
    time = np.arange(60) / 100.0
    q, _, _ = ilic.reference.paper_reference(244.0).evaluate(time)
    trajectory = ilic.reference.SampledTrajectory(time, q)
    impedance = ilic.TargetImpedance([50.0, 40.0, 40.0], [200.0] * 3, [800.0, 1000.0, 1000.0])
    gains = ilic.FeedbackGains([16000.0, 400.0, 200.0], [1600.0, 40.0, 20.0])
    settings = ilic.TrialSettings(100.0, 60)
    task = ilic.JointSpace(robot)
    parts = (robot, task, impedance, gains, trajectory, settings)
    setup = ilic.Setup(*parts)
    law = ilic.LearningLaw(np.diag([0.5, 0.1, 0.05]))
    zeros = np.zeros((60, 3))
    log = TrialLog(time, zeros, zeros, zeros)
    urdf = Path(ilic.robot.bundled_urdf("tt3000")).read_text()
    far = np.array(q)
    far[30, 0] = 50.0
    a = ilic.analysis
    record = ilic.run_trial(setup)
    inversion = ilic.PlantInversionLaw.for_setup(setup, 0.5)
    optimal = ilic.NormOptimalLaw.for_setup(setup)
    return [
        # (what, the IlicError subclass, a pattern the message must match)
        (lambda: TableTask(start="ab", slide=[0.1, 0.0], table_height=0.2), InputError,
         "start must be numeric, got 'ab'"),
        (lambda: TableTask([0.4, 0.0], [0.1, 0.0], None), InputError,
         "table_height must be numeric, got None"),
        (lambda: TableTask([0.4, 0.0], [0.1, 0.0], 0.2, approach_height=math.nan), InputError,
         "approach_height must be finite"),
        (lambda: TableTask([0.4, 0.0], [0.1, 0.0], 0.2, press_depth="1"), InputError,
         "press_depth must be numeric"),
        (lambda: ilic.load_robot(urdf), InputError, "name_or_path: load_robot takes a robot name "
         "or the path of a URDF file, not the URDF's text .* write the text to a .urdf file"),
        (lambda: ilic.load_robot("x" * 300), InputError, "name_or_path: .*longer than a file"),
        (lambda: ilic.load_robot(""), InputError, "name_or_path: load_robot takes"),
        (lambda: ilic.load_robot("tt3000", package_dirs=None), InputError, "package_dirs must be"),
        (lambda: ilic.load_robot("tt3000", package_dirs=math.nan), InputError, "package_dirs"),
        (lambda: ilic.load_robot("tt3000", locked_joints=["a"]), JointNotFoundError,
         "locked_joints: "),
        (lambda: TrialLog(time, "q", zeros, zeros), LogError, "log q must be an array of real "
         "numbers, got str 'q'"),
        (lambda: TrialLog(time, zeros, {"a": 1}, zeros), LogError, "log force must be an array"),
        (lambda: TrialLog(None, zeros, zeros, zeros), LogError, "log time must be an array"),
        (lambda: TrialLog(time, zeros, zeros, zeros, source=5), LogError, "log source must be"),
        (lambda: LearnerState.load(None), InputError, "path: a learner state's path must be a "
         "path, got NoneType"),
        (lambda: History.load(["a", "b"]), InputError, "a history's path must be a path"),
        (lambda: History.load(math.nan), InputError, "a history's path must be a path"),
        (lambda: Checkpoints(None), InputError, "paths must be a list of history paths"),
        (lambda: Checkpoints([None]), InputError, "paths must be a list of history paths"),
        (lambda: Checkpoints(["h.npz"], share="x"), InputError, "share must be numeric"),
        (lambda: write_log("/nonexistent/l.csv", log, JOINTS[:2], JOINTS), InputError,
         "joints has 2 names, the log's q 3 columns"),
        (lambda: write_log("/nonexistent/l.csv", log, JOINTS, ["x", "y", "z", "w"]), InputError,
         "axes has 4 names, the log's F 3 columns"),
        (lambda: write_log("/nonexistent/l.csv", log, "joint1", JOINTS), InputError,
         "joints must be a list of names, got 'joint1'"),
        (lambda: write_log("/nonexistent/l.csv", log, ["a", "a", "b"], JOINTS), InputError,
         "joints must be distinct, non-empty names, got .a. twice"),
        (lambda: write_log(None, log, JOINTS, JOINTS), InputError, "path must be a file's path"),
        (lambda: write_log("l.csv", "log", JOINTS, JOINTS), InputError, "log must be an ilic "
         "TrialLog"),
        (lambda: write_feedforward("/nonexistent/m.csv", time, zeros, JOINTS[:2]), InputError,
         r"m must have shape \(60, 2\)"),
        (lambda: write_feedforward("/nonexistent/m.csv", "t", zeros, JOINTS), InputError,
         "time must be numeric"),
        (lambda: read_log("l.csv", None, JOINTS), InputError, "joints must be a list of names"),
        (lambda: read_log("l.csv", JOINTS, "xyz"), InputError, "axes must be a list of names"),
        (lambda: read_feedforward(None, JOINTS), InputError, "path must be a file's path"),
        (lambda: ilic.JointSpace(None), InputError, "robot must be an ilic.RobotModel"),
        (lambda: ilic.JointSpace(robot, axes=math.nan), InputError, "axes must be a list"),
        (lambda: ilic.FramePosition("tt3000", "link3"), InputError, "robot must be an ilic."
         "RobotModel"),
        (lambda: ilic.FramePosition(robot, None), InputError, "frame must be a frame's name"),
        (lambda: ilic.FramePose(robot, ["link3"]), InputError, "frame must be a frame's name"),
        (lambda: ilic.make_task_space(None, "joint"), InputError, "robot must be"),
        (lambda: ilic.make_task_space(robot, "ab"), InputError, "spec: a task space must be"),
        (lambda: ilic.FreeSpace(None), InputError, "dim must be an integer >= 1"),
        (lambda: ilic.FreeSpace("3"), InputError, "dim must be an integer >= 1"),
        (lambda: ilic.Sensing(encoders="x"), InputError, "encoders must be an ilic.sim."
         "EncoderQuantizer or None"),
        (lambda: ilic.Sensing(force_noise=[1.0]), InputError, "force_noise must be an ilic.sim."
         "ForceSensorNoise"),
        (lambda: ilic.Sensing(seed=math.nan), InputError, "seed must be an integer"),
        (lambda: ilic.ModelBasedGain(None, impedance), InputError, "task must be an ilic."
         "TaskSpace"),
        (lambda: ilic.ModelBasedGain(task, "50,40,40"), InputError, "impedance must be an ilic."
         "TargetImpedance"),
        (lambda: ilic.ModelBasedGain(task, impedance, environment="plane"), InputError,
         "environment must be an ilic.Environment or None"),
        (lambda: ilic.TrackingLaw(np.eye(3), np.eye(3), {"a": 1}), InputError, "task must be"),
        (lambda: ilic.TrackingLaw(np.eye(3), np.eye(3), task, q_filter=5.0), InputError,
         "q_filter must be an ilic.QFilter or None"),
        (lambda: ilic.InertialDifferences(links=None), InputError, "plant.inertia.links must be"),
        (lambda: ilic.ideal_response(setup, rtol="x"), InputError, "rtol must be numeric"),
        (lambda: ilic.ideal_response(setup, atol=math.nan), InputError, "atol must be finite"),
        (lambda: ilic.ideal_response(setup, max_step={}), InputError, "max_step must be numeric"),
        (lambda: ilic.learn(setup, law, 1, trial_runner="x", progress=False), InputError,
         "trial_runner must be a function"),
        (lambda: ilic.learn(setup, law, 1, limits="urdf", progress=False), InputError,
         "limits must be an ilic Limits or None"),
        (lambda: ilic.learn(setup, law, 1, precision="half", progress=False), InputError,
         "precision must be one of double, single"),
        (lambda: ilic.run_trial(setup, initial_state=math.nan), InputError,
         r"initial_state must be a pair \(q, v\)"),
        (lambda: ilic.run_trial(setup, initial_state={"q": 1}), InputError, "initial_state must"),
        (lambda: ilic.run_trials(math.nan), InputError, "setups must be a list"),
        (lambda: ilic.run_trials([setup], {"a": 1}), InputError, "feedforwards must be a list"),
        (lambda: ilic.Setup(*parts[:4], ilic.reference.SampledTrajectory(time, far), settings),
         InputError, r"joint_reference: joint1 = 50 at t = 0.3 s is far outside joint1's range"),
        (lambda: ilic.Setup(*parts, plant=ilic.Plant(actuators=ilic.Actuators(delay=60))),
         InputError, r"plant.actuators.delay \(60 samples\) must be shorter than the trial"),
        (lambda: ilic.Setup(*parts, sensing=ilic.Sensing(velocity_cutoff_hz=80.0)), InputError,
         "sensing.velocity_cutoff_hz must not exceed the Nyquist frequency 50 Hz"),
        (lambda: Experiment("../x", setup, law, ""), InputError, "name must be one folder name"),
        (lambda: Experiment("", setup, law, ""), InputError, "name must be one folder name"),
        (lambda: Experiment(None, setup, law, ""), InputError, "name must be text"),
        (lambda: Experiment("x", setup, ilic.LearningLaw(np.eye(3), delay_samples=60), ""),
         InputError, r"law.delay_samples \(60\) must be shorter than the trial \(60 samples\)"),
        (lambda: Experiment("x", setup, ilic.LearningLaw(np.eye(3), ilic.QFilter(80.0)), ""),
         InputError, "cutoff_hz must be below the Nyquist frequency 50 Hz"),
        (lambda: Experiment("x", setup, law, "", measurement=ilic.Measurement(80.0)), InputError,
         "cutoff_hz must lie between one cycle per trial"),
        (lambda: ilic.experiments.bundled_experiment(None), ExperimentFileError,
         "name: no bundled"),
        (lambda: ilic.experiments.panda_table(sampling_rate=None), InputError,
         "sampling_rate must be numeric, got None"),
        (lambda: ilic.experiments.ur5_table(substeps="2"), InputError, "substeps must be an "
         "integer"),
        (lambda: ilic.experiments.ur5_table(learning_rate=[0.5]), InputError, "learning_rate must"),
        (lambda: ilic.experiments.panda_table(time_scale={}), InputError, "time_scale must be"),
        (lambda: ilic.experiments.tt3000_paper(plane_z1=None), InputError, "plane_z1 must be"),
        (lambda: ilic.experiments.tt3000_paper(substeps=math.nan), InputError, "substeps must"),
        (lambda: waypoint_path([[0.0, 0.0], [1.0, 1.0]], "ab"), InputError, "duration must be"),
        (lambda: a.check_gains(None, law), InputError, "setup must be an ilic.Setup"),
        (lambda: a.check_gains(setup, "L"), InputError, "law must be an ilic.LearningLaw"),
        (lambda: a.check_gains(setup, law, record="x"), InputError, "record must be an ilic."
         "TrialRecord"),
        (lambda: a.check_gains(setup, law, monotonic=False, order="x"), InputError,
         "order must be one of"),
        (lambda: a.check_gains(setup, law, monotonic=False, source=["a"]), InputError,
         "source must be a dict"),
        (lambda: a.eq17_profile(setup, law, "ab"), InputError, "trajectory must be numeric"),
        (lambda: a.eq17_profile(setup, law, robot="tt3000"), InputError, "robot must be an ilic."
         "RobotModel or None"),
        (lambda: a.design_constant_gain({"a": 1}), InputError, "setup must be an ilic.Setup"),
        (lambda: a.design_constant_gain(setup, samples=None), InputError, "samples must be an "
         "integer"),
        (lambda: a.matched_pd_gains(setup, "ab"), InputError, "q must be numeric"),
        (lambda: a.design_gains(["a"]), InputError, "setup must be an ilic.Setup"),
        (lambda: a.monotonic_convergence(setup, None), InputError, "law must be an ilic."
         "LearningLaw"),
        (lambda: a.monotonic_convergence(setup, law, segments=math.nan), InputError,
         "segments must be an integer"),
        (lambda: replace(record, q="q"), InputError, "TrialRecord.q must be an array of numbers"),
        (lambda: replace(record, force=["a", "b"]), InputError, "TrialRecord.force must be an "),
        (lambda: replace(record, time=None), InputError, "TrialRecord.time must be an array"),
        (lambda: ilic.PlantInversionLaw.for_setup(None), InputError, "setup must be an ilic."
         "Setup"),
        (lambda: ilic.NormOptimalLaw.for_setup("setup"), InputError, "setup must be an ilic."),
        (lambda: ilic.TrackingLaw.for_setup(["a"]), InputError, "setup must be an ilic.Setup"),
        (lambda: ilic.ModelBasedGain.for_setup(math.nan), InputError, "setup must be an ilic."),
        (lambda: replace(inversion, gains="1,2,3"), InputError, "gains must be an ilic."
         "FeedbackGains"),
        (lambda: replace(inversion, q_filter=5.0), InputError, "q_filter must be an ilic.QFilter"),
        (lambda: replace(optimal, task=None), InputError, "task must be an ilic.TaskSpace"),
        (lambda: replace(optimal, impedance={}), InputError, "impedance must be an ilic."
         "TargetImpedance"),
        (lambda: Axis("law.gamma", values=math.nan), SweepError, "values must be a list"),
        (lambda: Axis("law.gamma", values=(0.5,), index=None), SweepError, "index must be"),
        (lambda: make_sweep("s", "tt3000", [Axis("gains.at", values=(0.5,))]), SweepError,
         "gains.at is not a setting of design 'given'"),
    ]  # fmt: skip


def test_the_api_refuses_wrong_types_naming_the_argument(tmp_path, monkeypatch) -> None:
    """Each case raises its IlicError subclass (never a TypeError, an AttributeError or an
    OSError from deep inside), and the message names the argument."""
    monkeypatch.chdir(tmp_path)  # nothing may be written, and nowhere near the sources
    for make, kind, message in api_cases():
        with pytest.raises(kind, match=message) as raised:
            make()
        assert isinstance(raised.value, IlicError)
    assert not any(tmp_path.iterdir())


def test_a_deeply_nested_history_json_is_a_history_error(tmp_path) -> None:
    robot = ilic.load_robot("tt3000")
    time = np.arange(60) / 100.0
    q, _, _ = ilic.reference.paper_reference(244.0).evaluate(time)
    setup = ilic.Setup(robot, ilic.JointSpace(robot), ilic.TargetImpedance([1.0] * 3, [1.0] * 3,
                       [1.0] * 3), ilic.FeedbackGains([16000.0, 400.0, 200.0], [1600.0, 40.0,
                       20.0]), ilic.reference.SampledTrajectory(time, q),
                       ilic.TrialSettings(100.0, 60))  # fmt: skip
    ilic.learn(setup, ilic.LearningLaw(np.eye(3) * 0.1), 1, path=tmp_path / "h", progress=False)
    manifest = tmp_path / "h" / "history.json"
    before = manifest.read_bytes()
    shutil.copytree(tmp_path / "h", tmp_path / "deep")
    (tmp_path / "deep" / "history.json").write_text("[" * 100000 + "]" * 100000)
    with pytest.raises(HistoryError, match="not a readable ilic history: nested deeper than 100"):
        History.load(tmp_path / "deep")
    assert manifest.read_bytes() == before

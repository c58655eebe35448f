"""The small inputs of the command-line tests: a TT3000 trajectory on a 60-sample grid at
100 Hz, its URDF, a 2-trial history (.npz and folder), a learner state made from that URDF,
a trial log on its grid and the bundled experiment file; and a small experiment file's text
(:data:`SMALL`) for the cases that edit one."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import numpy as np

import ilic
from ilic.cli.main import main
from ilic.experiments.experiment_file import bundled_experiment
from ilic.robot import bundled_urdf

#: The target impedance given to learn-init, eq. 9: M_m, C_m, K_m per joint.
GAINS = ["--Mm", "50,40,40", "--Cm", "200,200,200", "--Km", "800,1000,1000"]
#: The sampling rate [Hz].
FS = "100"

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


def write_small_inputs(folder: Path) -> None:
    """Write t.csv, arm.urdf, h.npz, hdir/, s.npz, log.csv and exp.toml into ``folder``."""
    time_ = np.arange(60) / float(FS)
    q, _, _ = ilic.reference.paper_reference(244.0).evaluate(time_)
    rows = "\n".join(
        ",".join(repr(float(v)) for v in (t, *row)) for t, row in zip(time_, q, strict=True)
    )
    (folder / "t.csv").write_text("time,joint1,joint2,joint3\n" + rows + "\n")
    shutil.copy(bundled_urdf("tt3000"), folder / "arm.urdf")
    robot = ilic.load_robot("tt3000")
    settings = ilic.TrialSettings(float(FS), 60)
    trajectory = ilic.reference.SampledTrajectory(time_, q)
    impedance = ilic.TargetImpedance([50.0, 40.0, 40.0], [200.0] * 3, [800.0, 1000.0, 1000.0])
    gains = ilic.FeedbackGains([16000.0, 400.0, 200.0], [1600.0, 40.0, 20.0])
    setup = ilic.Setup(robot, ilic.JointSpace(robot), impedance, gains, trajectory, settings)
    history = ilic.learn(setup, ilic.LearningLaw(np.diag([0.5, 0.1, 0.05])), 2, progress=False)
    history.save(folder / "h.npz")
    history.save(folder / "hdir")
    argv = ["learn-init", "--robot", str(folder / "arm.urdf"), "--trajectory",
            str(folder / "t.csv"), "--fs", FS, *GAINS, "--L", "0.5,0.1,0.05", "--cutoff", "10",
            "--out", str(folder / "s.npz")]  # fmt: skip
    assert main(argv) == 0
    log = "\n".join(
        ",".join(repr(float(v)) for v in (t, *row, 0, 0, 0, 0, 0, 0))
        for t, row in zip(time_, q, strict=True)
    )
    header = ",".join(["time", *(f"{c}_joint{j}" for c in "qFm" for j in (1, 2, 3))])
    (folder / "log.csv").write_text(header + "\n" + log + "\n")
    shutil.copy(bundled_experiment("tt3000"), folder / "exp.toml")


def sha256_of(folder: Path) -> dict[str, str]:
    """sha256 of every regular file under ``folder``, by its path relative to it (FIFOs and
    sockets are skipped; a file above 64 MB, such as a sparse one, by its size and
    modification time)."""
    digests = {}
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            status = path.stat()
            digests[str(path.relative_to(folder))] = (
                f"{status.st_size}:{status.st_mtime_ns}" if status.st_size > 2**26
                else hashlib.sha256(path.read_bytes()).hexdigest()
            )  # fmt: skip
    return digests


def assert_refused(status: int, err: str, start: str, case: str = "") -> None:
    """A command refused its input as bad: exit 2 and one line on stderr that starts with
    ``start``, no traceback."""
    assert "Traceback" not in err
    assert status == 2, (case, err)
    assert err.count("\n") == 1 and err.startswith(start), err

"""What the ``ilic`` subcommands share: exit codes, the parser that turns bad usage into one
line, the check that no output is an input, JSON output, the options and setup of the gain
commands, and the small text formats of options."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_BUG = 0, 1, 2, 3


class Parser(argparse.ArgumentParser):
    """argparse that exits 2 with one line, like every other bad input."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise BadInput(f"{self.prog}: {message}")

    def _print_message(self, message: str, file: Any = None) -> None:
        """Print help or usage; unlike argparse's, a failed write (a full device) is not
        ignored, so that it is reported."""
        if message:
            (file or sys.stderr).write(message)


class BadInput(Exception):
    """Bad usage of a command: printed as one line, exit 2."""


PathArgument = str | os.PathLike | None


def _identity(path: Path) -> tuple[Path, tuple[int, int] | None]:
    """The path with symlinks and ``..`` resolved, and its (device, inode) if it exists."""
    resolved = Path(os.path.realpath(path))
    try:
        status = os.stat(resolved)
    except OSError:
        return resolved, None
    return resolved, (status.st_dev, status.st_ino)


def _within(inner: Path, outer: Path) -> bool:
    return inner == outer or outer in inner.parents


def check_outputs(
    inputs: Mapping[str, PathArgument],
    outputs: Mapping[str, PathArgument],
    folders: Mapping[str, PathArgument] | None = None,
) -> None:
    """Refuse, before anything is computed, an output that is one of the inputs: the same
    path once symlinks and ``..`` are resolved, the same file under another name (a hard
    link: same device and inode), or a directory that holds an input or is inside one (an
    output directory's files would replace it). Also refuse two outputs that are one file,
    an output whose place is a file (``out/x`` where ``out`` is a file), a file output
    that exists and is not a regular file (a directory, a FIFO, a device such as
    ``/dev/null``) or whose name ends in ``/`` (a folder's name), and an
    output that is the lock file ``X.lock`` of a file ``X`` (a learner state's, which a
    ``learn-step`` holds). ``inputs``, ``outputs`` (files) and ``folders`` (output
    directories, e.g. a history) map an option's name (``--log``) to its path; None and
    names that are not files (``tt3000``) are skipped. Raises OutputError naming both."""
    from ilic.errors import OutputError
    from ilic.io.files import LOCK_SUFFIX, names_a_folder

    known = [
        (option, Path(value), *_identity(Path(value)))
        for option, value in inputs.items()
        if value is not None and os.path.lexists(value)
    ]
    written: list[tuple[str, Path, Path]] = []
    files = {option: value for option, value in outputs.items() if value is not None}
    for option, value in {**files, **(folders or {})}.items():
        if value is None:
            continue
        path = Path(value)
        if option in files and isinstance(value, str) and names_a_folder(value):
            raise OutputError(f"cannot write {option} {value}: it names a folder, not a file; "
                              "give the name of a file in it")  # fmt: skip
        resolved, inode = _identity(path)
        if path.name.endswith(LOCK_SUFFIX) and len(path.name) > len(LOCK_SUFFIX):
            locked = path.with_name(path.name[: -len(LOCK_SUFFIX)])
            if os.path.lexists(locked):
                raise OutputError(f"{option} {path} is the lock file of {locked}: an output "
                                  "never replaces a lock; choose another path")  # fmt: skip
        for other, given, target, other_inode in known:
            same_file = inode is not None and inode == other_inode
            if same_file or _within(target, resolved) or _within(resolved, target):
                what = "is" if same_file or target == resolved else "overlaps"
                raise OutputError(
                    f"{option} {path} {what} the input {other} {given}: an output never "
                    "replaces an input; choose another path"
                )
        for other, given, target in written:
            if target == resolved:
                raise OutputError(f"{option} {path} is also {other} {given}; choose another path")
        for parent in resolved.parents:
            if parent.exists():
                if not parent.is_dir():
                    raise OutputError(f"cannot write {option} {path}: {parent} is not a directory")
                break
        if option in files:
            from ilic.io.files import refuse_special_output

            try:
                refuse_special_output(path)
            except OutputError as e:
                what = str(e).replace("cannot write ", f"cannot write {option} ", 1)
                raise OutputError(what) from None
        written.append((option, path, resolved))


#: The options that name one output file (or an export's stem), by command: a value that
#: ends in ``/`` names a folder and is refused (:func:`refuse_folder_names`).
FILE_OUTPUTS = {
    "check-gains": ("profile",),
    "export": ("out",),
    "learn-init": ("out",),
    "learn-step": ("out",),
    "simulate": ("log_out",),
    "sweep": ("results",),
    "view": ("html",),
}


def refuse_folder_names(command: str, args: argparse.Namespace) -> None:
    """Refuse a file output (:data:`FILE_OUTPUTS`) given as ``DIR/``: it would otherwise be
    written as a file named ``DIR`` (likewise ``DIR/.``)."""
    from ilic.errors import OutputError
    from ilic.io.files import names_a_folder

    for name in FILE_OUTPUTS.get(command, ()):
        value = getattr(args, name, None)
        if isinstance(value, str) and names_a_folder(value):
            option = "--" + name.replace("_", "-")
            raise OutputError(f"cannot write {option} {value}: it names a folder, not a file; "
                              "give the name of a file in it")  # fmt: skip


def command_parser(subparsers: Any, name: str, doc: str) -> argparse.ArgumentParser:
    """The parser of subcommand ``name``: ``doc`` (its module's docstring) is the description,
    its first line the one-line help of ``ilic --help``; defaults are shown."""
    return subparsers.add_parser(
        name,
        help=doc.splitlines()[0],
        description=doc,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )


#: ``ilic.sim.engine.ENGINES``, written out so that building a parser imports no simulator
#: (tests/test_cli.py checks they agree).
ENGINES = ("ilic", "mujoco")


def add_engine_option(parser: argparse.ArgumentParser) -> None:
    """``--engine``: what integrates the plant (docs/mujoco_plant.md)."""
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default=None,
        help="what integrates the plant (docs/mujoco_plant.md): 'ilic' (ilic's trial loop, the "
        "contact a formula) or 'mujoco' (MuJoCo compiles the URDF, contact by geometry); "
        "default: the experiment's own",
    )


def with_engine_option(experiment: Any, engine: str | None) -> Any:
    """The experiment on ``--engine``'s engine (None: unchanged)."""
    if engine is None:
        return experiment
    from ilic.experiments.scenarios import with_engine

    return with_engine(experiment, engine)


def add_precision_option(parser: argparse.ArgumentParser) -> None:
    """``--single-precision``: keep a history's trials to float32 (docs/histories.md)."""
    parser.add_argument(
        "--single-precision",
        action="store_true",
        help="store the history's trials in single precision (float32, smaller; the last "
        "trial stays exact); default: exact float64",
    )


def print_json(value: Any, indent: int | None = 2) -> None:
    """Print standard JSON (non-finite numbers as null); ``indent=None``: on one line."""
    from ilic.io import strict_json

    print(strict_json.dumps(value, indent=indent), flush=True)


def robot_input(name_or_path: str | None) -> str | None:
    """``--robot``'s file, if it names one (a bundled or example-robot-data name does not)."""
    if name_or_path is None or not os.path.lexists(name_or_path):
        return None
    return name_or_path


#: The options that describe a setup, which ``--from`` reads from its file instead.
SETUP_OPTIONS = ("--robot", "--lock", "--task", "--Mm", "--Cm", "--Km", "--Kp", "--Kv",
                 "--trajectory", "--environment", "--fs", "--paper")  # fmt: skip


def add_gain_options(parser: argparse.ArgumentParser) -> None:
    """The robot, target, PD gains, trajectory and environment options of the gain commands."""
    parser.add_argument(
        "--from",
        dest="source",
        metavar="FILE",
        default=None,
        help="read robot, task, target, PD gains, reference, environment, f_s and learning law "
        "from an experiment file (.toml, or a bundled name) or a history (a directory or .npz) "
        "instead of the "
        "options below",
    )
    parser.add_argument("--robot", default="tt3000", help="tt3000, e-r-d name, or URDF path")
    parser.add_argument("--lock", default="", help="comma-separated joints to lock")
    parser.add_argument("--task", default="joint", help="joint | frame:NAME[:position|pose][@axes]")
    parser.add_argument("--Mm", help="target inertia M_m (eq. 9)")
    parser.add_argument("--Cm", help="target damping C_m")
    parser.add_argument("--Km", help="target stiffness K_m")
    parser.add_argument("--Kp", help="PD stiffness K_p (eq. 7); needed for the monotonic check")
    parser.add_argument("--Kv", help="PD damping K_v (eq. 7)")
    parser.add_argument("--trajectory", default="paper", help="paper | FILE.npz | FILE.csv")
    parser.add_argument("--environment", default="none",
                        help="none | plane:AXIS:OFFSET:STIFFNESS[:DAMPING[:MASS]]")  # fmt: skip
    parser.add_argument("--fs", type=float, default=244.0, help="sampling rate f_s [Hz]")
    parser.add_argument(
        "--paper", action="store_true", help="the paper's Section 5 setup with its gains (eq. 63)"
    )
    parser.add_argument("--json", action="store_true", help="print JSON")


def gain_inputs(args: argparse.Namespace) -> dict[str, PathArgument]:
    """The input files of the gain commands' options (``--from``, ``--robot``,
    ``--trajectory``)."""
    trajectory = None if args.paper or args.trajectory == "paper" else args.trajectory
    return {
        "--from": robot_input(getattr(args, "source", None)),
        "--robot": None if args.paper else robot_input(args.robot),
        "--trajectory": trajectory,
    }


def source_experiment(args: argparse.Namespace):
    """The experiment of ``--from`` (None without it); the setup's options may not be given
    with it (the file is the one source of truth)."""
    if args.source is None:
        return None
    given = [a.split("=", 1)[0] for a in getattr(args, "argv", [])]
    clash = [option for option in SETUP_OPTIONS if option in given]
    if clash:
        raise BadInput(
            f"--from {args.source} gives the robot, gains, target, reference, environment and "
            f"f_s; drop {', '.join(clash)}"
        )
    from ilic.experiments.source import load_source

    return load_source(args.source)


def checked_law(law, q_filter=None):
    """(the LearningLaw that the gain checks evaluate, whether the monotonic check applies,
    a note) for an experiment's law: a LearningLaw as it is; the plant-inversion law by its
    instantaneous part L_∞ (:func:`ilic.analysis.eq17.eq17_gain`)."""
    from ilic.analysis.eq17 import eq17_gain
    from ilic.laws.eq16 import LearningLaw

    gain = eq17_gain(law)
    chosen = q_filter if q_filter is not None else getattr(law, "q_filter", None)
    if isinstance(law, LearningLaw):
        return LearningLaw(law.gain, chosen), True, None
    note = (
        "plant-inversion law: eq. 17 checks its instantaneous part L_inf = γ M̂ J⁺ M_m^-1; its "
        "update inverts the linearised loop, so it contracts by 1 - γ at every frequency on the "
        "nominal model and the monotonic check of a static L does not apply"
    )
    return LearningLaw(gain.gain, chosen), False, note


def gain_setup(args: argparse.Namespace):
    """Setup from the command line (``--paper``: the TT3000 experiment with eq. 63 gains)."""
    from ilic.experiments.tt3000 import paper_gains_setup, tt3000_paper
    from ilic.impedance import TargetImpedance
    from ilic.io.text import load_trajectory, parse_environment, parse_matrix
    from ilic.reference import paper_reference
    from ilic.robot import load_robot
    from ilic.sim.setup import FeedbackGains, Setup, TrialSettings, samples_within
    from ilic.tasks.factory import make_task_space

    if args.paper:
        experiment = tt3000_paper()
        setup, law = paper_gains_setup(experiment)
        return setup, law.gain
    robot = load_robot(args.robot, locked_joints=[j for j in args.lock.split(",") if j])
    task = make_task_space(robot, args.task)
    for name in ("Mm", "Cm", "Km"):
        if getattr(args, name) is None:
            raise BadInput(f"--{name} is required (or use --paper)")
    m = task.dim
    impedance = TargetImpedance(parse_matrix(args.Mm, m, "--Mm"), parse_matrix(args.Cm, m, "--Cm"),
                                parse_matrix(args.Km, m, "--Km"))  # fmt: skip
    if args.trajectory == "paper":
        if robot.nv != 3:
            raise BadInput(f"--trajectory paper is the TT3000's eq. 61; robot {robot.name!r} "
                            f"has {robot.nv} joints: give a trajectory file")  # fmt: skip
        reference = paper_reference(args.fs)
        samples = 3600  # T = 3600 / f_s (Section 5.2), samples t_i = i / f_s, i < 3600
    else:
        reference = load_trajectory(args.trajectory, robot.joint_names,
                                    (robot.lower_limits, robot.upper_limits))  # fmt: skip
        samples = samples_within(reference.duration, args.fs)
    n = robot.nv
    if (args.Kp is None) != (args.Kv is None):
        raise BadInput("give both --Kp and --Kv, or neither")
    kp = parse_matrix(args.Kp, n, "--Kp") if args.Kp is not None else np.eye(n)
    kv = parse_matrix(args.Kv, n, "--Kv") if args.Kv is not None else np.eye(n)
    environment = parse_environment(args.environment, task)
    settings = TrialSettings(args.fs, samples)
    setup = Setup(robot, task, impedance, FeedbackGains(kp, kv), reference, settings, environment)
    return setup, None


def parse_gain(text: str, n: int, m: int) -> np.ndarray:
    from ilic.io.text import parse_matrix

    return parse_matrix(text, n, "--L") if n == m else parse_rectangular(text, n, m)


def parse_rectangular(text: str, n: int, m: int) -> np.ndarray:
    try:
        rows = [[float(v) for v in row.split(",")] for row in text.split(";") if row]
    except ValueError:
        raise BadInput(f"--L: cannot read {text!r} as numbers") from None
    array = np.array(rows) if rows and all(len(r) == len(rows[0]) for r in rows) else None
    if array is None or array.shape != (n, m):
        raise BadInput(f"--L: expected a {n}x{m} matrix (rows separated by ';'), got {text!r}")
    from ilic._validation import MAX_MAGNITUDE

    if not np.all(np.isfinite(array)) or np.abs(array).max() > MAX_MAGNITUDE:
        raise BadInput(f"--L: values must be finite and within ±{MAX_MAGNITUDE:g}, got {text!r}")
    return array


def without_options(argv: list[str], options: tuple[str, ...]) -> list[str]:
    """argv without the given options (and their values; ``--json`` has none)."""
    out, skip = [], False
    for arg in argv:
        if skip:
            skip = False
            continue
        name = arg.split("=", 1)[0]
        if name in options:
            skip = name != "--json" and "=" not in arg
            continue
        out.append(arg)
    return out


def parse_cutoffs(text: str) -> list[float | None]:
    """``--q-cutoff`` text: one cutoff [Hz], or one per joint with ``none`` for unfiltered."""
    try:
        return [None if c.strip() in ("none", "-") else float(c) for c in text.split(",")]
    except ValueError:
        raise BadInput(f"--q-cutoff: cannot read {text!r} (Hz, or per joint, 'none')") from None


def print_learning_summary(summary: dict) -> None:
    """The per-trial table of a run's summary, led by what the learner sees: RMS ŵ per axis
    (the measured impedance error it computes from each log, eq. 13), sup|X_e − X_k| per axis
    (the motion against the ideal response, eqs. 21–22), the peak force against F_e; then the
    simulator's true w, labelled so, with the reason where it does not fall; the reductions
    the README's headline gives."""
    axes = summary["axes"]
    header = "".join(f"{'RMS ŵ ' + a:>16}" for a in axes)
    header += "".join(f"{'sup|Xe-X| ' + a:>19}" for a in axes)
    print(f"\n{'trial':>5}{header}{'peak F [N]':>12}   F_e {summary['ideal_peak_force']:.4g} N")
    for row in summary["trials"]:
        cells = "".join(f"{v:>16.4g}" for v in row["rms_w_measured"])
        cells += "".join(f"{v:>19.4g}" for v in row["sup_ideal_error"])
        print(f"{row['trial']:>5}{cells}{row['peak_force']:>12.4g}")
    last = summary["trials"][-1]
    error = last["peak_force"] / summary["ideal_peak_force"] - 1 if summary["ideal_peak_force"] \
        else 0.0  # fmt: skip
    print("\nfrom trial 0 to the last: RMS ŵ "
          + ", ".join(f"{a} {r:.4g}x" for a, r in zip(axes, summary["rms_w_measured_reduction"],
                                                       strict=True))
          + "; sup|Xe-X| "
          + ", ".join(f"{a} {r:.4g}x" for a, r in zip(axes, summary["ideal_error_reduction"],
                                                       strict=True))
          + f"; peak force {last['peak_force']:.4g} N against F_e {summary['ideal_peak_force']:.4g}"
          f" N ({100 * error:+.2g} %)")  # fmt: skip
    true = summary["w_reduction"]
    line = "the simulator's true w (not seen by the learner), sup from trial 0 to the last: " + \
        ", ".join(f"{a} {r:.4g}x" for a, r in zip(axes, true, strict=True))  # fmt: skip
    print(line)
    flat = [a for a, r in zip(axes, true, strict=True) if r < 2.0]
    if flat:
        print(
            f"  (on {', '.join(flat)} the true w at the samples is what the learner cannot "
            "measure — with the rig's quantised encoders, the PD loop's chatter between counts: "
            "ŵ, measured from the log, is what learning reduces)"
        )
    written = "figures, trials.html and summary.json" if summary.get("viewer") else "summary.json"
    print(f"\nwrote {summary['history']}, {written} in {summary['out']}")

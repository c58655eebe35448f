"""A contact task on any arm: a frame that moves along a path, presses on a compliant
surface and leaves it — :func:`contact_task` builds the :class:`Experiment` in one call::

    robot = ilic.load_robot("xarm7")
    table = ilic.CompliantSurface([0, 0, 1], 0.30, 1e4)            # z = 0.30 m, 10⁴ N/m
    path = waypoint_path([[0.0, 0.4, 0.0, 0.34], [0.6, 0.4, 0.0, 0.285],
                          [1.6, 0.4, 0.15, 0.285], [2.2, 0.4, 0.15, 0.34]], duration=2.5)
    experiment = contact_task(robot, "link_eef", table, path, start="home")
    history = ilic.learn(experiment.setup, experiment.law, 10)

Design (the defaults; each can be replaced):

- **Task**: X = the frame's translation (:class:`~ilic.tasks.frame_position.FramePosition`),
  or with ``orientation="hold"`` its full pose (:class:`~ilic.tasks.frame_pose.FramePose`)
  with φ measured from the frame's orientation at the start, held at φ = 0.
- **Reference**: the path (the frame's translation X_d*(t), e.g. quintic blends between
  waypoints, eq. 61's s(τ)) turned into q_d(t) by Gauss–Newton inverse kinematics on a
  250 Hz grid, warm-started from ``start`` and, on a redundant arm, pulled in the null space
  towards ``start``; a quintic spline through the solutions gives exact q̇_d, q̈_d, and
  X_d = h(q_d). An unreachable or near-singular path is reported before any trial runs.
- **Target** (eq. 9): M_m = 2 kg on translations (0.05 kg m² on orientations), K_m = ω² M_m,
  C_m = 2ζω M_m, ω² = 1000 s⁻² (5 Hz), ζ = 0.9 (:func:`target_impedance`).
- **PD gains** (eq. 7): matched to the target at the configuration q̄ of mid-trial
  (:func:`ilic.analysis.design.matched_pd_gains`: K_p = (K_m/M_m) M(q̄),
  K_v = (C_m/M_m) M(q̄)), so the m → w map is nearly static (docs/eq17_long_trials.md);
  ``gains="gravity"`` stiffens the joints whose trial-0 gravity sag would exceed
  ``max_sag`` (:func:`ilic.analysis.design.gravity_gains`); or FeedbackGains as given.
- **Learning law** (eq. 16): L the operator that inverts the nominal loop, γ = ½
  (:mod:`ilic.laws.plant_inversion`; the contact stiffness identified from each trial), the
  law that reduces ŵ at least 10× in 10 trials on every example-robot-data arm ilic accepts
  (tests/test_arms.py); ``law="model_based"`` is L(q) = γ R(q) J⁺(q) (M_m + M_E)⁻¹
  (:class:`~ilic.laws.eq16.ModelBasedGain`, eq. 17's task-space contraction |1 − γ| at every
  sample), which the bundled Panda and UR5 tables use and which on lighter or heavier arms
  than the 2 kg target converges more slowly in contact.
- **Sampling**: f_s = 500 Hz, 2 RK4 substeps per sample.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic.analysis.design import gravity_gains, matched_pd_gains
from ilic.environments.base import Environment
from ilic.environments.compliant_surface import CompliantSurface
from ilic.environments.free_space import FreeSpace
from ilic.errors import InputError, InverseKinematicsError
from ilic.experiments.experiment import Experiment
from ilic.impedance import TargetImpedance
from ilic.laws.base import UpdateLaw
from ilic.laws.eq16 import LearningLaw, ModelBasedGain
from ilic.laws.plant_inversion import PlantInversionLaw
from ilic.laws.q_filter import QFilter
from ilic.reference import PiecewiseQuintic, SampledTrajectory, Trajectory
from ilic.robot import RobotModel, load_robot
from ilic.sim.sensing import Sensing
from ilic.sim.setup import (
    MAX_SAMPLING_RATE,
    FeedbackGains,
    Setup,
    TrialSettings,
    check_trial_size,
    samples_within,
)
from ilic.tasks.base import TaskSpace
from ilic.tasks.frame_pose import FramePose
from ilic.tasks.frame_position import FramePosition
from ilic.tasks.inverse_kinematics import solve_ik

NATURAL_FREQUENCY = float(np.sqrt(1000.0))  # ω [rad/s]: K_m/M_m = ω² = 1000 s⁻²
DAMPING_RATIO = 0.9  # ζ: C_m/M_m = 2ζω
TRANSLATION_INERTIA = 2.0  # μ [kg]
ROTATION_INERTIA = 0.05  # [kg m²] (orientation axes)
LEARNING_RATE = 0.5  # γ
SAMPLING_RATE = 500.0  # f_s [Hz]
REFERENCE_GRID = 250.0  # [Hz] inverse-kinematics grid of the joint reference
MAX_SAG = 0.01  # [rad | m] trial-0 gravity sag allowed per joint by gains="gravity"
LAWS = ("plant_inversion", "model_based")


def target_impedance(
    inertia: Sequence[float],
    natural_frequency: float = NATURAL_FREQUENCY,
    damping_ratio: float = DAMPING_RATIO,
) -> TargetImpedance:
    """M_m = diag(inertia), C_m = 2ζω M_m, K_m = ω² M_m (the same ratios on every axis);
    ``natural_frequency`` ω [rad/s], ``damping_ratio`` ζ."""
    omega = check.positive(natural_frequency, "natural_frequency", "rad/s")
    zeta = check.positive(damping_ratio, "damping_ratio")
    mass = np.diag(np.asarray(inertia, dtype=float))
    return TargetImpedance(mass, 2 * zeta * omega * mass, omega**2 * mass)


def waypoint_path(points: ArrayLike, duration: float | None = None) -> PiecewiseQuintic:
    """Rest-to-rest quintic blends (eq. 61's s(τ)) through waypoints ``points`` (K, 1 + d),
    each row (t [s], x_1, ..., x_d) at increasing times; the path holds the last point until
    ``duration`` (default: the last waypoint's time)."""
    table = check.finite_array(points, "waypoints")
    if table.ndim != 2 or table.shape[0] < 2 or table.shape[1] < 2:
        raise InputError(
            f"waypoints must be at least two rows (t [s], x_1, ..., x_d), got shape {table.shape}"
        )
    times = table[:, 0]
    if times[0] != 0.0:
        raise InputError(f"the first waypoint must be at t = 0 s, got t = {times[0]:g} s")
    if np.any(np.diff(times) <= 0):
        i = int(np.argmax(np.diff(times) <= 0)) + 1
        raise InputError(f"waypoint times must increase, got t = {times[i]:g} s after "
                         f"{times[i - 1]:g} s (row {i})")  # fmt: skip
    end = float(times[-1]) if duration is None else check.scalar(duration, "duration", "s")
    if end < times[-1]:
        raise InputError(f"duration {end:g} s ends before the last waypoint at {times[-1]:g} s")
    columns = [list(zip(times, table[:, j], strict=True)) for j in range(1, table.shape[1])]
    return PiecewiseQuintic.from_waypoints(columns, duration=end)


@dataclass(frozen=True)
class TableTask:
    """A table and a press-and-slide on it, in world axes: the hand starts
    ``approach_height`` above the table at ``start``, goes down to ``press_depth`` below its
    surface, slides by ``slide``, lifts off and comes to rest (:meth:`path`)."""

    start: np.ndarray  # (x, y) [m] of the press point
    slide: np.ndarray  # (dx, dy) [m] of the slide along the table
    table_height: float  # [m] z of the table top
    approach_height: float = 0.04  # [m] above the table at rest, start and end
    press_depth: float = 0.015  # [m] reference depth below the table while pressing

    #: Timeline [s] at time_scale 1: descend, slide, lift, end.
    TIMELINE = {"descend": (0.25, 0.85), "slide": (0.95, 1.95), "lift": (2.05, 2.65), "end": 3.0}

    def __post_init__(self) -> None:
        for name in ("start", "slide"):
            value = check.finite_array(getattr(self, name), name)
            if value.shape != (2,):
                raise InputError(f"{name} must be a finite (x, y) pair [m], got {value.tolist()}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "table_height", check.scalar(self.table_height, "table_height",
                                                              "m"))  # fmt: skip
        for name in ("approach_height", "press_depth"):
            object.__setattr__(self, name, check.positive(getattr(self, name), name, "m"))

    def waypoints(self, time_scale: float = 1.0) -> np.ndarray:
        """Rows (t [s], x, y, z [m]) of the press-and-slide, for :func:`waypoint_path`."""
        s, line = time_scale, self.TIMELINE
        (x0, y0), (dx, dy) = self.start, self.slide
        up = self.table_height + self.approach_height
        down = self.table_height - self.press_depth
        return np.array([
            [0.0, x0, y0, up],
            [s * line["descend"][0], x0, y0, up],
            [s * line["descend"][1], x0, y0, down],
            [s * line["slide"][0], x0, y0, down],
            [s * line["slide"][1], x0 + dx, y0 + dy, down],
            [s * line["lift"][0], x0 + dx, y0 + dy, down],
            [s * line["lift"][1], x0 + dx, y0 + dy, up],
        ])  # fmt: skip

    def path(self, time_scale: float = 1.0) -> PiecewiseQuintic:
        """The translation X_d*(t) = (x, y, z) as quintic blends (before inverse kinematics)."""
        return waypoint_path(self.waypoints(time_scale), time_scale * self.TIMELINE["end"])

    def surface(self, stiffness: float = 1.0e4, damping: float = 0.0) -> CompliantSurface:
        """The table top z = table_height as a compliant plane on (x, y, z)."""
        return CompliantSurface([0.0, 0.0, 1.0], self.table_height, stiffness, damping)


def joint_reference(
    task: TaskSpace,
    target: Callable[[np.ndarray], np.ndarray],
    duration: float,
    seed: np.ndarray,
    *,
    posture: Callable[[float], np.ndarray] | None = None,
    grid_rate: float = REFERENCE_GRID,
    min_singular_value: float = 1e-2,
) -> SampledTrajectory:
    """q_d(t): inverse kinematics of ``target(times)`` (K, dim) on a ``grid_rate`` grid,
    each point warm-started from the last, as a quintic spline (exact derivatives).

    Reports a reference that leaves the workspace or passes near a singularity before any
    trial runs: InverseKinematicsError naming the time (smallest singular value of J below
    ``min_singular_value``)."""
    count = int(round(duration * grid_rate)) + 1
    times = np.linspace(0.0, duration, count)
    targets = target(times)
    q = np.array(seed, dtype=float)
    qs = np.empty((count, task.robot.nv))
    for i, t in enumerate(times):
        try:
            q = solve_ik(task, targets[i], q, posture=None if posture is None else posture(t))
        except InverseKinematicsError as e:
            raise InverseKinematicsError(f"reference at t = {t:.3f} s: {e}") from e
        smallest = float(np.linalg.svd(task.jacobian(q), compute_uv=False).min())
        if smallest < min_singular_value:
            raise InverseKinematicsError(
                f"the reference passes near a singularity of {task.label} at t = {t:.3f} s: "
                f"smallest singular value of J is {smallest:.3g} (< {min_singular_value:g})"
            )
        qs[i] = q
    return SampledTrajectory(times, qs)


def start_configuration(robot: RobotModel, start: ArrayLike | str | None) -> np.ndarray:
    """``start`` as a configuration: a posture name (``neutral`` or the SRDF's), values, or
    None for the robot's first SRDF posture (neutral when it has none)."""
    if start is None:
        return robot.posture(next(iter(robot.postures), "neutral"))
    if isinstance(start, str):
        return robot.posture(start)
    return robot.configuration(start, "start")


def task_surface(surface: Environment, task: TaskSpace) -> Environment:
    """A surface given on the frame's translation (x, y, z) extended to the task's axes
    (zeros on the orientation axes of a pose task); one of the task's size as it is."""
    if surface.dim == task.dim:
        return surface
    if isinstance(surface, CompliantSurface) and surface.dim == 3:
        rows = [task.full_axis_names.index(a) for a in ("x", "y", "z")]
        selected = list(task.axes)
        missing = [task.full_axis_names[r] for r in rows if r not in selected]
        if missing and np.any(surface.normal[[rows.index(r) for r in rows if r not in selected]]):
            raise InputError(
                f"the surface's normal {surface.normal.tolist()} has components on axes "
                f"{missing} that the task {task.label} does not have"
            )
        normal = np.zeros(task.dim)
        for k, row in enumerate(rows):
            if row in selected:
                normal[selected.index(row)] = surface.normal[k]
        return replace(surface, normal=normal)
    raise InputError(
        f"the surface has {surface.dim} axes, the task {task.label} has {task.dim}: give a "
        "CompliantSurface on (x, y, z) or on the task's axes"
    )


def contact_task(
    robot: RobotModel | str,
    frame: str,
    surface: Environment | None,
    path: Trajectory,
    *,
    start: ArrayLike | str | None = None,
    orientation: str = "free",
    posture: bool = True,
    target: TargetImpedance | None = None,
    gains: FeedbackGains | str = "matched",
    gains_at: float | None = None,
    max_sag: float | ArrayLike = MAX_SAG,
    law: str | UpdateLaw | Callable[[Setup], UpdateLaw] = "plant_inversion",
    rate: float = LEARNING_RATE,
    q_filter: QFilter | None = None,
    sampling_rate: float = SAMPLING_RATE,
    substeps: int = 2,
    sensing: Sensing | None = None,
    name: str | None = None,
    grid_rate: float = REFERENCE_GRID,
) -> Experiment:
    """An arm's ``frame`` following ``path`` (its world translation X_d*(t), (x, y, z) [m])
    against ``surface`` (a :class:`CompliantSurface` on (x, y, z), or None for free space),
    ready for :func:`ilic.learn` (the module docstring gives the design).

    ``robot``: a RobotModel or a name for :func:`ilic.load_robot`. ``start``: the
    configuration the inverse kinematics starts from (a posture name, values, or None for
    the SRDF's first posture); ``orientation``: ``"free"`` (X = translation) or ``"hold"``
    (X = pose, the start orientation held); ``posture``: pull a redundant arm's null space
    towards ``start``. ``gains``: ``"matched"`` (at mid-trial, or at time ``gains_at`` [s]),
    ``"gravity"`` (matched, stiffened until the trial-0 sag is below ``max_sag``) or
    FeedbackGains. ``law``: ``"plant_inversion"`` or ``"model_based"`` (rate γ = ``rate``,
    optional ``q_filter``), an UpdateLaw, or a function of the Setup that returns one.
    """
    check.instance(robot, RobotModel | str, "robot", "an ilic.RobotModel or a robot name")
    check.instance(frame, str, "frame", "a frame's name")
    if surface is not None:
        check.instance(surface, Environment, "surface", "an ilic.CompliantSurface or None")
    check.instance(posture, bool, "posture", "True or False")
    if q_filter is not None:
        check.instance(q_filter, QFilter, "q_filter", "an ilic.QFilter or None")
    arm = load_robot(robot) if isinstance(robot, str) else robot
    if orientation not in ("free", "hold"):
        raise InputError(f"orientation must be 'free' or 'hold', got {orientation!r}")
    if not isinstance(path, PiecewiseQuintic | SampledTrajectory) and not hasattr(path, "evaluate"):
        raise InputError(f"path must be a trajectory of (x, y, z) [m], got {type(path).__name__}")
    if path.dim != 3:
        raise InputError(f"path must have 3 coordinates (x, y, z) [m], got {path.dim}")
    settings = _trial_settings(path.duration, sampling_rate, substeps, arm.nv,
                               3 if orientation == "free" else 6)  # fmt: skip
    grid_rate = check.positive(grid_rate, "grid_rate", "Hz")
    if grid_rate > MAX_SAMPLING_RATE:
        raise InputError(f"grid_rate must be <= {MAX_SAMPLING_RATE:g} Hz, got {grid_rate:g}")
    seed = start_configuration(arm, start)
    if orientation == "hold":
        data = arm.model.createData()
        pin.framesForwardKinematics(arm.model, data, seed)
        rotation = data.oMf[arm.frame_id(frame)].rotation.copy()
        task: TaskSpace = FramePose(arm, frame, reference_rotation=rotation)
    else:
        task = FramePosition(arm, frame)
    held = np.zeros(task.dim - 3)  # φ = 0: the start orientation

    def translation(times: np.ndarray) -> np.ndarray:
        return np.hstack([path.evaluate(times)[0], np.tile(held, (len(times), 1))])

    pull = (lambda t: seed) if posture and task.dim < arm.nv else None
    reference = joint_reference(
        task, translation, path.duration, seed, posture=pull, grid_rate=grid_rate
    )
    if target is None:
        target = target_impedance([TRANSLATION_INERTIA] * 3 + [ROTATION_INERTIA] * (task.dim - 3))
    environment = FreeSpace(task.dim) if surface is None else task_surface(surface, task)
    n = arm.nv
    setup = Setup(
        robot=arm,
        task=task,
        impedance=target,
        gains=FeedbackGains(np.eye(n), np.eye(n)),  # placeholder until designed below
        joint_reference=reference,
        settings=settings,
        environment=environment,
        sensing=sensing,
    )
    at = 0.5 * path.duration if gains_at is None else check.scalar(gains_at, "gains_at", "s")
    if not 0.0 <= at <= path.duration:
        raise InputError(f"gains_at must lie in [0, {path.duration:g}] s, got {at:g}")
    q_bar = reference.evaluate([at])[0][0]
    if isinstance(gains, FeedbackGains):
        designed = gains
    elif gains == "matched":
        designed = matched_pd_gains(setup, q_bar)
    elif gains == "gravity":
        designed = gravity_gains(setup, max_sag, matched_pd_gains(setup, q_bar))
    else:
        raise InputError(f"gains must be 'matched', 'gravity' or FeedbackGains, got {gains!r}")
    setup = replace(setup, gains=designed)
    learning = _law(setup, law, rate, q_filter)
    notes = (
        f"{arm.name}, X = {task.label} ({task.dim}-D, {n} joints), target M_m = "
        f"diag({np.diag(target.inertia).round(4).tolist()}); PD gains "
        f"{gains if isinstance(gains, str) else 'given'}; law "
        f"{law if isinstance(law, str) else type(learning).__name__}"
        f" (rate {rate:g}); {_describe(environment)}; f_s = {sampling_rate:g} Hz, "
        f"T = {path.duration:g} s"
    )
    return Experiment(name or f"{arm.name}_{frame}", setup, learning, notes)


def _trial_settings(
    duration: float, sampling_rate: float, substeps: int, joints: int, axes: int
) -> TrialSettings:
    """The trial's timing, checked (its rate, substeps and size within the memory budget)
    before the inverse kinematics samples the path."""
    duration = check.positive(duration, "the path's duration", "s")
    samples_within(duration, sampling_rate)  # the rate's range, and a count that exists
    rate = float(sampling_rate)
    samples = int(round(duration * rate)) + 1
    check_trial_size(samples, joints, axes)
    return TrialSettings(rate, samples, substeps=substeps)


def _law(setup: Setup, law: Any, rate: float, q_filter: QFilter | None) -> UpdateLaw:
    if isinstance(law, str):
        if law == "model_based":
            return LearningLaw(ModelBasedGain.for_setup(setup, rate), q_filter)
        if law == "plant_inversion":
            return PlantInversionLaw.for_setup(setup, rate, q_filter=q_filter)
        raise InputError(f"law must be one of {', '.join(LAWS)}, got {law!r}")
    if hasattr(law, "update"):
        return law
    if callable(law):
        return law(setup)
    raise InputError(f"law must be a name, an UpdateLaw or a function of the Setup, got {law!r}")


def _describe(environment: Environment) -> str:
    if isinstance(environment, CompliantSurface):
        return (
            f"surface n = {environment.normal.round(4).tolist()}, offset {environment.offset:g}, "
            f"k_E = {environment.stiffness:g}"
        )
    return "free space"

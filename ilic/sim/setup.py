"""What one learning trial needs: gains (eq. 7), settings, references, and their bundle."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic.environments.base import Environment
from ilic.environments.compliant_surface import CompliantSurface
from ilic.environments.free_space import FreeSpace
from ilic.errors import BudgetError, InputError, TrajectoryError
from ilic.impedance import ErrorForm, TargetImpedance
from ilic.reference import Trajectory, check_covers
from ilic.robot import RobotModel
from ilic.sim.perturbations import Perturbations
from ilic.sim.plant import Plant, PlantModel, check_holds, check_integrable, resolve_plant
from ilic.sim.sensing import Sensing
from ilic.tasks.base import TaskSpace
from ilic.tasks.joint_space import JointSpace

if TYPE_CHECKING:
    from ilic.sim.mujoco_plant.arm import MujocoArm


@dataclass(frozen=True)
class FeedbackGains:
    """The joint PD loop of eq. 7: u = K_v(q̇_d − q̇) + K_p(q_d − q) + m_k.

    ``stiffness`` K_p [N m/rad or N/m] and ``damping`` K_v [N m s/rad or N s/m],
    symmetric positive definite; a vector is taken as a diagonal.
    """

    stiffness: np.ndarray
    damping: np.ndarray

    def __post_init__(self) -> None:
        size = np.atleast_1d(check.finite_array(self.stiffness, "Kp")).shape[0]
        if size == 0:
            raise InputError("Kp must not be empty: give one gain per joint")
        object.__setattr__(
            self, "stiffness", check.symmetric_positive_definite(self.stiffness, size, "Kp")
        )
        object.__setattr__(
            self, "damping", check.symmetric_positive_definite(self.damping, size, "Kv")
        )

    @property
    def dim(self) -> int:
        """The number of joints n."""
        return int(self.stiffness.shape[0])


#: The highest controller rate [Hz]: joint controllers run at 0.1–40 kHz.
MAX_SAMPLING_RATE = 1e5
#: The fewest samples of a trial (the off-line differentiation and the Q-filter need a few).
MIN_SAMPLES = 8
#: The most RK4 substeps per sample: beyond, a trial takes hours and gains nothing.
MAX_SUBSTEPS = 1000


@dataclass(frozen=True)
class TrialSettings:
    """Timing of one trial: ``samples`` at ``sampling_rate`` f_s, t_i = i/f_s.

    The controller holds u over each sample (zero-order hold); the arm is
    integrated with ``substeps`` classical Runge–Kutta (RK4) steps per sample.
    A state with a joint speed above ``runaway_speed`` [rad/s or m/s] counts as
    divergence.
    """

    sampling_rate: float  # f_s [Hz]
    samples: int  # N, samples per trial
    substeps: int = 2
    runaway_speed: float = 100.0

    def __post_init__(self) -> None:
        rate = check.positive(self.sampling_rate, "sampling_rate", "Hz")
        if rate > MAX_SAMPLING_RATE:
            raise InputError(
                f"sampling_rate must be <= {MAX_SAMPLING_RATE:g} Hz (a robot controller's "
                f"rate), got {rate:g}"
            )
        for name in ("samples", "substeps"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise InputError(f"{name} must be an integer >= 1, got {value!r}")
        if self.samples < MIN_SAMPLES:
            raise InputError(f"samples must be >= {MIN_SAMPLES} (a trial), got {self.samples}")
        check.integer(self.substeps, "substeps", 1, MAX_SUBSTEPS)
        check.positive(self.runaway_speed, "runaway_speed", "rad/s")

    @property
    def dt(self) -> float:
        """Sample period [s]."""
        return 1.0 / self.sampling_rate

    @property
    def duration(self) -> float:
        """T = N / f_s [s]."""
        return self.samples / self.sampling_rate

    @property
    def time(self) -> np.ndarray:
        """Sample times t_i = i / f_s [s], shape (N,)."""
        return np.arange(self.samples) / self.sampling_rate


def samples_within(duration: float, sampling_rate: float) -> int:
    """N, the count of samples t_i = i / f_s that lie in [0, ``duration``]; the rate is
    checked first (finite, > 0, at most MAX_SAMPLING_RATE), and a count no memory holds
    is a BudgetError."""
    rate = check.positive(sampling_rate, "sampling_rate", "Hz")
    if rate > MAX_SAMPLING_RATE:
        raise InputError(
            f"sampling_rate must be <= {MAX_SAMPLING_RATE:g} Hz (a robot controller's rate), "
            f"got {rate:g}"
        )
    count = np.floor(float(duration) * rate + 1e-9) + 1
    if not np.isfinite(count):
        raise BudgetError(f"a trial of {duration:g} s at {rate:g} Hz has more samples than any "
                          "memory holds")  # fmt: skip
    return int(count)


def check_trial_size(samples: int, joints: int, axes: int) -> None:
    """Raise BudgetError where one trial of ``samples`` would need more memory than the
    budget (its record, the references and the learner's arrays)."""
    check.within_budget(
        samples * (8 * (7 * joints + 7 * axes) + 1 + joints) + samples * 8 * 3 * (joints + axes),
        f"a trial of {samples} samples x {joints} joints",
    )


@dataclass(frozen=True)
class SampledReference:
    """A reference sampled on the trial grid: positions, velocities, accelerations (N, dim)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


@dataclass(frozen=True)
class Setup:
    """Everything a trial needs: robot, task space, target impedance (eq. 9),
    PD gains (eq. 7), joint reference q_d(t), task reference X_d(t), environment (eq. 6).

    ``task_reference`` defaults to X_d = h(q_d) (for :class:`JointSpace`, X_d = q_d).
    ``initial_position``/``initial_velocity`` default to q_d(0), q̇_d(0) (A6); a
    given initial state must match them within ``initial_tolerance``.
    ``sensing`` (encoders, force-sensor noise) and ``perturbations``
    (Section 4: b_q0, b_d, b_n) are off by default. For a task other than X = q, a joint
    reference along which σ_min(J) < ``singularity_threshold`` is rejected (None: no check).

    ``plant`` is how the simulated arm differs from ``robot`` (:class:`ilic.sim.plant.Plant`:
    inertial errors, payload, joint friction, saturation, delay); None is the ideal plant,
    the model itself. The controller, the learning laws and the gain checks use ``robot``
    only; the simulator integrates :attr:`plant_model`. The environment is the true surface.
    """

    robot: RobotModel
    task: TaskSpace
    impedance: TargetImpedance
    gains: FeedbackGains
    joint_reference: Trajectory
    settings: TrialSettings
    environment: Environment | None = None
    task_reference: Trajectory | None = None
    initial_position: np.ndarray | None = None
    initial_velocity: np.ndarray | None = None
    initial_tolerance: float = 1e-6
    error_form: ErrorForm = "eq13"
    desired_force: np.ndarray | None = field(default=None, repr=False)
    sensing: Sensing | None = None
    perturbations: Perturbations | None = None
    singularity_threshold: float | None = 1e-3
    plant: Plant | None = None

    def __post_init__(self) -> None:
        check.instance(self.robot, RobotModel, "robot", "an ilic.RobotModel (ilic.load_robot)")
        check.instance(self.task, TaskSpace, "task", "an ilic.TaskSpace (e.g. ilic.JointSpace)")
        check.instance(self.impedance, TargetImpedance, "impedance", "an ilic.TargetImpedance")
        check.instance(self.gains, FeedbackGains, "gains", "an ilic.FeedbackGains")
        check.instance(self.settings, TrialSettings, "settings", "an ilic.TrialSettings")
        for name in ("joint_reference", "task_reference"):
            value = getattr(self, name)
            if value is None and name == "task_reference":
                continue
            if not all(hasattr(value, a) for a in ("dim", "duration", "evaluate")):
                raise InputError(
                    f"{name} must be a trajectory (dim, duration, evaluate(t); e.g. "
                    f"ilic.reference.SampledTrajectory), got {type(value).__name__} {value!r}"
                )
        if self.environment is not None:
            check.instance(self.environment, Environment, "environment", "an ilic.Environment")
        if self.sensing is not None:
            check.instance(self.sensing, Sensing, "sensing", "an ilic.Sensing")
        if self.perturbations is not None:
            check.instance(self.perturbations, Perturbations, "perturbations",
                           "an ilic.Perturbations")  # fmt: skip
        n, m = self.robot.nv, self.task.dim
        check_trial_size(self.settings.samples, n, m)
        tolerance = float(check.finite_array(self.initial_tolerance, "initial_tolerance"))
        if tolerance < 0:
            raise InputError(f"initial_tolerance must be >= 0, got {tolerance}")
        if self.singularity_threshold is not None:
            check.positive(self.singularity_threshold, "singularity_threshold")
        if self.task.robot is not self.robot:
            raise InputError("task space was built on a different RobotModel than setup.robot")
        if self.impedance.dim != m:
            raise InputError(
                f"impedance has dimension {self.impedance.dim} but the task space "
                f"{self.task.label} has {m} axes"
            )
        if self.gains.dim != n:
            raise InputError(
                f"Kp and Kv must be {n}x{n} for robot {self.robot.name!r}, "
                f"got {self.gains.dim}x{self.gains.dim}"
            )
        if self.joint_reference.dim != n:
            raise InputError(
                f"joint_reference has {self.joint_reference.dim} coordinates, "
                f"robot {self.robot.name!r} has {n} joints"
            )
        if self.task_reference is not None and self.task_reference.dim != m:
            raise InputError(
                f"task_reference has {self.task_reference.dim} coordinates, the task space has {m}"
            )
        env = self.environment if self.environment is not None else FreeSpace(m)
        if env.dim != m:
            raise InputError(f"environment has dimension {env.dim}, the task space has {m}")
        object.__setattr__(self, "environment", env)
        if self.error_form not in ("eq13", "eq44"):
            raise InputError(f"error_form must be 'eq13' or 'eq44', got {self.error_form!r}")
        if self.desired_force is not None:
            object.__setattr__(
                self,
                "desired_force",
                check.samples(self.desired_force, self.settings.samples, m, "desired_force"),
            )
        duration = (self.settings.samples - 1) * self.settings.dt
        check_covers(self.joint_reference, duration, "joint_reference")
        if self.task_reference is not None:
            check_covers(self.task_reference, duration, "task_reference")
        self._check_joint_range()
        self._check_initial_state()
        if self.singularity_threshold is not None and not isinstance(self.task, JointSpace):
            from ilic.tasks.inverse_kinematics import reach_report

            joint = self.joint_samples
            reach_report(self.task, joint.position, self.settings.time).check(
                self.singularity_threshold
            )
        self._check_plant()
        if self.sensing is not None:
            encoders = self.sensing.encoders
            if encoders is not None and encoders.n_joints != n:
                raise InputError(f"sensing.encoders has {encoders.n_joints} joints, the robot {n}")
            noise = self.sensing.force_noise
            if noise is not None and noise.std.size != m:
                raise InputError(f"sensing.force_noise has {noise.std.size} axes, the task {m}")
            cutoff, nyquist = self.sensing.velocity_cutoff_hz, self.settings.sampling_rate / 2
            if cutoff is not None and cutoff > nyquist * (1 + 1e-12):
                raise InputError(
                    f"sensing.velocity_cutoff_hz must not exceed the Nyquist frequency "
                    f"{nyquist:g} Hz (f_s / 2), got {cutoff:g}"
                )

    def _check_joint_range(self) -> None:
        """Refuse a joint reference more than a joint's range beyond its URDF limits (the
        wrong units or a typo; what a CSV reference is refused for)."""
        q = self.joint_samples.position
        far = self.robot.far_outside_range(q)
        if far is not None:
            i, j = far
            joint = self.robot.joint_names[j]
            lower, upper = self.robot.lower_limits[j], self.robot.upper_limits[j]
            raise InputError(
                f"joint_reference: {joint} = {q[i, j]:.6g} at t = {i * self.settings.dt:g} s "
                f"is far outside {joint}'s range [{lower:.6g}, {upper:.6g}] (the URDF's limits)"
            )

    def _check_plant(self) -> None:
        """The plant resolves on the robot, holds the arm at q_d(0) and integrates stably;
        on ilic's engine a frictional surface has a tangent in one unit (on MuJoCo's, friction
        acts along the world's tangent plane, which any task sees)."""
        if self.plant is not None and not isinstance(self.plant, Plant):
            raise InputError(f"plant must be an ilic.sim.plant.Plant or None, got {self.plant!r}")
        plant = self.plant_model
        if plant.delay >= self.settings.samples:
            raise InputError(
                f"plant.actuators.delay ({plant.delay} samples) must be shorter than the trial "
                f"({self.settings.samples} samples, {self.settings.duration:g} s): no command "
                "would reach the arm"
            )
        q0 = self.joint_samples.position[0]
        check_holds(plant, q0)
        if plant.mujoco is not None:
            self.mujoco_arm  # noqa: B018  # MuJoCo's refusals (a URDF, a mesh, a surface) now
        else:
            check_integrable(plant, q0, self.settings.dt / self.settings.substeps)
        env = self.environment
        if isinstance(env, CompliantSurface) and env.friction > 0 and plant.mujoco is None:
            units = self.task.units
            axes = range(self.task.dim) if env.friction_axes is None else env.friction_axes
            if len({units[j] for j in axes}) > 1:
                named = ", ".join(f"{self.task.axis_names[j]} [{units[j]}]" for j in axes)
                raise InputError(
                    "environment.friction_axes: tangential friction μ F_n needs the surface's "
                    f"tangent in the unit of its normal, but the axes {named} mix units; give "
                    "friction_axes with the axes of one unit (docs/plant.md: what tangential "
                    "means in joint space)"
                )

    @cached_property
    def plant_model(self) -> PlantModel:
        """The plant the simulator integrates (:func:`ilic.sim.plant.resolve_plant`)."""
        return resolve_plant(self.plant, self.robot)

    @property
    def mujoco_arm(self) -> MujocoArm | None:
        """The plant compiled by MuJoCo where it runs on MuJoCo (None: on ilic's engine); built
        once and shared by copies of this setup (:mod:`ilic.sim.mujoco_plant.arm`)."""
        if self.plant_model.mujoco is None:
            return None
        from ilic.sim.mujoco_plant.arm import ArmRequest, mujoco_arm

        return mujoco_arm(ArmRequest(
            self.robot, self.plant_model, self.task, self.environment,  # type: ignore[arg-type]
            self.settings.dt, self.settings.substeps, self.joint_samples.position,
            self.task_samples.position,
        ))  # fmt: skip

    @property
    def realised_environment(self) -> Environment:
        """The environment the plant realises: ``environment`` on ilic's engine; on MuJoCo the
        surface its contact realises, as its probe measured it
        (:class:`ilic.sim.mujoco_plant.surface.SurfaceProbe`), without the surface friction
        where ilic's surface cannot express it (a joint-space task, whose tangent mixes m and
        rad: MuJoCo's friction acts in the world's tangent plane)."""
        environment: Environment = self.environment  # type: ignore[assignment]  # set
        arm = self.mujoco_arm
        if arm is None or arm.probe is None or not isinstance(environment, CompliantSurface):
            return environment
        surface = arm.probe.environment(environment)
        if isinstance(self.task, JointSpace) and surface.friction > 0:
            surface = replace(surface, friction=0.0)
        return surface

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description of the setup (for histories and summaries)."""
        robot, settings = self.robot, self.settings
        return {
            "robot": robot.name,
            "urdf": str(robot.urdf_path) if robot.urdf_path else None,
            "locked_joints": robot.locked_joints,
            "joint_names": robot.joint_names,
            "task": self.task.label,
            "axes": list(self.task.axis_names),
            "units": list(self.task.units),
            "impedance": {
                "Mm": self.impedance.inertia.tolist(),
                "Cm": self.impedance.damping.tolist(),
                "Km": self.impedance.stiffness.tolist(),
            },
            "Kp": self.gains.stiffness.tolist(),
            "Kv": self.gains.damping.tolist(),
            "sampling_rate": settings.sampling_rate,
            "samples": settings.samples,
            "substeps": settings.substeps,
            "error_form": self.error_form,
            "environment": repr(self.environment),
            "environment_spec": self.environment.describe(),  # type: ignore[union-attr]
            "plant": self.describe_plant(),
        }

    def describe_plant(self) -> dict[str, Any]:
        """The simulated plant's differences from the model, the contact's included (which
        the learner is never given): for the history's metadata."""
        plant = self.plant_model.describe()
        env = self.environment
        contact = []
        if isinstance(env, CompliantSurface):
            if env.damping > 0:
                contact.append("surface_damping")
            if env.friction > 0:
                contact.append("surface_friction")
            if env.hunt_crossley:
                contact.append("hunt_crossley")
            if env.exponent != 1.0:
                contact.append("nonlinear_stiffness")
        plant["differences"] = [*plant["differences"], *contact]
        plant["actuators"]["delay_s"] = plant["actuators"]["delay_samples"] * self.settings.dt
        arm = self.mujoco_arm
        if arm is not None:
            plant["mujoco"] = arm.describe()
        return plant

    # -- sampled references --------------------------------------------------
    @cached_property
    def joint_samples(self) -> SampledReference:
        """q_d, q̇_d, q̈_d on the trial grid."""
        return SampledReference(*self.joint_reference.evaluate(self.settings.time))

    @cached_property
    def task_samples(self) -> SampledReference:
        """X_d, Ẋ_d, Ẍ_d on the trial grid (exact, not differenced)."""
        return SampledReference(*self.task_reference_at(self.settings.time))

    def task_reference_at(self, time: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X_d, Ẋ_d, Ẍ_d at any times in the trial."""
        if self.task_reference is not None:
            return self.task_reference.evaluate(time)
        q, v, a = self.joint_reference.evaluate(time)
        if isinstance(self.task, JointSpace):
            axes = list(self.task.axes)
            return q[:, axes], v[:, axes], a[:, axes]
        x, xd, xdd = (np.empty((len(q), self.task.dim)) for _ in range(3))
        for i in range(len(q)):
            kin = self.task.kinematics(q[i], v[i])
            x[i], xd[i] = kin.position, kin.velocity
            xdd[i] = kin.jacobian @ a[i] + kin.jacobian_dot_times_v
        return x, xd, xdd

    @property
    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q_k(0), q̇_k(0)) of eq. 11."""
        q = self.initial_position
        v = self.initial_velocity
        q = self.joint_samples.position[0] if q is None else q
        v = self.joint_samples.velocity[0] if v is None else v
        return np.array(q, dtype=float), np.array(v, dtype=float)

    def _check_initial_state(self) -> None:
        n = self.robot.nv
        q_ref, v_ref, _ = self.joint_reference.evaluate(np.zeros(1))
        for name, given, start, what in (
            ("initial_position", self.initial_position, q_ref[0], "q_d(0)"),
            ("initial_velocity", self.initial_velocity, v_ref[0], "q̇_d(0)"),
        ):
            if given is None:
                continue
            value = check.vector(given, n, name)
            object.__setattr__(self, name, value)
            gap = np.abs(value - start)
            if gap.max() > self.initial_tolerance:
                j = int(np.argmax(gap))
                raise TrajectoryError(
                    f"the reference starts away from the initial state: {what} = "
                    f"{np.round(start, 6).tolist()} but {name} = {np.round(value, 6).tolist()}; "
                    f"{self.robot.joint_names[j]} is off by {gap[j]:.4g} "
                    f"(tolerance {self.initial_tolerance:g})"
                )
        if self.task_reference is not None:
            q0, _ = self.initial_state
            x0 = self.task.position(q0)
            xd0 = self.task_reference.evaluate(np.zeros(1))[0][0]
            gap = np.abs(x0 - xd0)
            if gap.max() > max(self.initial_tolerance, 1e-6):
                j = int(np.argmax(gap))
                raise TrajectoryError(
                    f"task_reference starts at X_d(0) = {np.round(xd0, 6).tolist()} but the "
                    f"arm starts at h(q0) = {np.round(x0, 6).tolist()}; axis "
                    f"{self.task.axis_names[j]} is off by {gap[j]:.4g}"
                )

"""The trial loop of :func:`ilic.run_trial` in compiled code (``ilic.sim._rollout``).

Same method as the reference path in :mod:`ilic.sim.trial` (u held over each sample,
``substeps`` RK4 steps of (q, q̇) inside it, q̈ by Pinocchio's ABA), with the per-sample
loop in C++ (ilic/sim/_rollout.cpp): a numpy call on a 3–7 element array costs about as much
as a 3-joint ABA, so a Python loop cannot come near the cost of the dynamics themselves.

- The PD law's reference part K_v q̇_d + K_p q_d + m_k is computed here for all samples.
- The loop gets the plant's model (:attr:`ilic.sim.setup.Setup.plant_model`, with its
  inertial errors) as Pinocchio's text archive (``Model.saveToString``), so it needs
  the Pinocchio release it was built against (setup.py pins ``pin`` to it). Where it is not
  built, does not load or was built for another release, :data:`UNAVAILABLE` says why,
  :func:`supports` is False and :func:`ilic.run_trial` runs the reference path.
- Every difference of the plant runs in the loop: joint friction in every RK4 stage, the
  actuators' delay and saturation per sample, the plane's damping, Hunt–Crossley force and
  tangential friction; and the PD loop's quantised encoders with their on-line velocity.
- Per RK4 stage the environment needs X only: joint space needs no kinematics, a frame
  position needs forward kinematics and the frame placement, and the Jacobian is computed
  only for stages in contact (J is needed for f = JᵀF and the sliding velocity).
- X, Ẋ, Ẍ and F at the samples are computed after the loop, from the recorded q, q̇, q̈
  (a frame position's in C++ too: :func:`frame_position_signals`).

It covers free space and unilateral planes without inertia (:class:`FreeSpace`,
:class:`CompliantSurface` with ``mass = 0``) on :class:`JointSpace`, :class:`FramePosition`
and :class:`FramePose` tasks (a pose task's plane, and its tangent, must lie in the
translation); :func:`unsupported` says why another setup runs the reference loop.
The loop releases the GIL, so :mod:`ilic.sim.batch` runs trials on threads.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from types import ModuleType

import numpy as np
import pinocchio as pin  # first: it loads the Boost.Serialization that ilic.sim._rollout links

from ilic.environments.compliant_surface import CompliantSurface
from ilic.environments.free_space import FreeSpace
from ilic.errors import DivergenceError
from ilic.sim.sensing import EncoderQuantizer
from ilic.sim.setup import Setup
from ilic.tasks.frame_pose import FramePose
from ilic.tasks.frame_position import FramePosition
from ilic.tasks.joint_space import JointSpace


def _load_compiled_loop() -> tuple[ModuleType | None, str | None]:
    """(ilic.sim._rollout, None), or (None, why it cannot run here)."""
    try:
        from ilic.sim import _rollout
    except ImportError as error:
        if isinstance(error, ModuleNotFoundError) and error.name == "ilic.sim._rollout":
            return None, "it is not built (a source folder imported in place: pip install -e .)"
        return None, f"it does not load ({error}): reinstall ilic"
    if _rollout.pinocchio_version != pin.__version__:
        return None, (
            f"it was built against Pinocchio {_rollout.pinocchio_version} and Pinocchio "
            f"{pin.__version__} is installed: reinstall ilic, or pin=={_rollout.pinocchio_version}"
        )
    return _rollout, None


#: Why the compiled loop cannot run here (None: it runs).
_rollout, UNAVAILABLE = _load_compiled_loop()
if UNAVAILABLE is not None:
    warnings.warn(
        f"ilic's compiled trial loop is off, trials run the slower reference loop: {UNAVAILABLE}",
        RuntimeWarning,
        stacklevel=2,
    )


def supports(setup: Setup, encoders_in_loop: bool = False) -> bool:
    """Whether the compiled loop can run this setup (else use the reference path); the loop
    runs the PD loop's encoders too, so ``encoders_in_loop`` no longer changes the answer."""
    return unsupported(setup) is None


def unsupported(setup: Setup) -> str | None:
    """Why the compiled loop cannot run this setup (None: it can)."""
    environment, task = setup.environment, setup.task
    if UNAVAILABLE is not None:
        return f"the compiled loop is off: {UNAVAILABLE}"
    if setup.plant_model.mujoco is not None:
        return "its plant runs on MuJoCo"
    if not isinstance(task, JointSpace | FramePosition | FramePose):
        return f"its task space {type(task).__name__} is not joint space, a frame position or pose"
    if isinstance(environment, FreeSpace):
        return None
    if not isinstance(environment, CompliantSurface):
        return f"its environment {type(environment).__name__} is not a plane or free space"
    if environment.mass != 0:
        return "its plane has inertia (eq. 27 needs the coupled inertia M + JᵀM_E J)"
    if isinstance(task, FramePose):  # a plane in the translation (orientation free)
        if _world_normal(task, environment) is None:
            return "its plane's normal has components on the pose's orientation axes"
        if environment.friction > 0 and _world_tangent(task, environment) is None:
            return "its plane's tangent has components on the pose's orientation axes"
    return None


def _world_normal(task: FramePosition | FramePose, plane: CompliantSurface) -> np.ndarray | None:
    """The plane's normal as a world vector on the frame's translation; None if the
    normal has components on orientation axes (φ of a pose task)."""
    normal = np.zeros(6)
    normal[list(task.axes)] = plane.normal
    return None if np.any(normal[3:]) else normal[:3]


def _world_tangent(task: FramePosition | FramePose, plane: CompliantSurface) -> np.ndarray | None:
    """The plane's tangent projector T as a world 3×3 matrix on the frame's translation
    (Eᵀ T E, E the task's translation rows); None if it reaches orientation axes."""
    full = np.zeros((6, 6))
    axes = list(task.axes)
    full[np.ix_(axes, axes)] = plane.tangent
    return None if np.any(full[3:]) or np.any(full[:, 3:]) else full[:3, :3]


def _plane(setup: Setup) -> dict[str, object]:
    """The compiled loop's description of the environment (see ilic/sim/_rollout.cpp, Plane)."""
    environment, task = setup.environment, setup.task
    if isinstance(environment, FreeSpace):
        return {"frame": -1, "contact": False, "normal": np.zeros(setup.robot.nv),
                "offset": 0.0, "stiffness": 0.0, "damping": 0.0, "exponent": 1.0,
                "hunt_crossley": False, "friction": 0.0, "friction_speed": 1.0,
                "tangent": np.zeros((0, 0))}  # fmt: skip
    assert isinstance(environment, CompliantSurface)
    if isinstance(task, JointSpace):  # X = S q: Jᵀn = Sᵀn, a constant; the tangent SᵀTS
        frame, normal = -1, np.zeros(setup.robot.nv)
        normal[list(task.axes)] = environment.normal
        tangent = np.zeros((setup.robot.nv, setup.robot.nv))
        tangent[np.ix_(list(task.axes), list(task.axes))] = environment.tangent
    else:
        frame, normal = task.frame_id, _world_normal(task, environment)
        tangent = _world_tangent(task, environment)
        assert normal is not None  # checked by supports()
        if tangent is None:  # no friction (else checked by supports())
            tangent = np.zeros((3, 3))
    return {"frame": frame, "contact": True, "normal": normal, "offset": environment.offset,
            "stiffness": environment.stiffness, "damping": environment.damping,
            "exponent": environment.exponent, "hunt_crossley": environment.hunt_crossley,
            "friction": environment.friction, "friction_speed": environment.friction_speed,
            "tangent": tangent}  # fmt: skip


@dataclass(frozen=True)
class CompiledTrial:
    """One trial's arguments to the compiled loop. :meth:`run` releases the GIL for the
    loop and touches no Python-side Pinocchio data, so trials can run on threads."""

    setup: Setup
    trial: int
    arguments: dict[str, object]

    def run(self) -> dict[str, np.ndarray]:
        """q, q̇, q̈, u, the applied torque τ and where it saturated at every sample (each
        (N, n)); DivergenceError if the state runs away."""
        assert _rollout is not None, UNAVAILABLE  # supports() was checked
        states, accelerations, commanded, applied, saturated, diverged, last = _rollout.rollout(
            **self.arguments
        )
        n = self.setup.robot.nv
        if diverged >= 0:
            _raise_divergence(self.setup, last, n, diverged, self.trial)
        return {
            "q": np.ascontiguousarray(states[:, :n]),
            "v": np.ascontiguousarray(states[:, n:]),
            "a": accelerations,
            "u": commanded,
            "applied": applied,
            "saturated": saturated,
        }


def prepare(
    setup: Setup,
    m_k: np.ndarray,
    d_k: np.ndarray | None,
    q0: np.ndarray,
    v0: np.ndarray,
    trial: int,
    encoders: EncoderQuantizer | None = None,
    velocity_cutoff_hz: float | None = None,
) -> CompiledTrial:
    """The compiled loop's job for one trial from (q0, q̇0) (check :func:`supports` first);
    with ``encoders`` the PD loop sees quantised positions and their on-line velocity
    estimate (first order at ``velocity_cutoff_hz``: :class:`ilic.sim.sensing.OnlineVelocity`)."""
    settings = setup.settings
    kp, kv = setup.gains.stiffness, setup.gains.damping
    joint = setup.joint_samples
    plant = setup.plant_model
    # u_i = K_v(q̇_d − q̇) + K_p(q_d − q) + m_k = reference_part_i − [K_p K_v] y
    reference_part = joint.velocity @ kv.T + joint.position @ kp.T + m_k
    friction = plant.friction_on
    alpha = 1.0
    if encoders is not None and velocity_cutoff_hz is not None:
        alpha = 1.0 - float(np.exp(-2 * np.pi * velocity_cutoff_hz * settings.dt))
    arguments = {
        "model_archive": plant.model.saveToString(),
        **_plane(setup),
        "reference_part": reference_part,
        "feedback": np.hstack([kp, kv]),
        "disturbance": d_k,  # eq. 45: subtracted from the actuators' torque
        "q0": q0,
        "v0": v0,
        "dt": settings.dt,
        "substeps": settings.substeps,
        "runaway_speed": settings.runaway_speed,
        "coulomb": plant.coulomb if friction else None,
        "viscous": plant.viscous if friction else None,
        "smoothing_speed": plant.smoothing_speed if friction else None,
        "effort_limit": plant.effort_limit,
        "delay": plant.delay,
        "encoder_resolution": None if encoders is None else np.array(encoders.resolution),
        "velocity_alpha": alpha,
        "velocity0": None if encoders is None else joint.velocity[0],
    }
    return CompiledTrial(setup, trial, arguments)


def frame_position_signals(
    task: FramePosition, q: np.ndarray, v: np.ndarray, a: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X, Ẋ = J q̇ and Ẍ = J q̈ + J̇ q̇ of a frame-position task at every sample (selected
    axes), in C++: one forward kinematics per sample, no Python between them."""
    assert _rollout is not None, UNAVAILABLE  # callers check UNAVAILABLE
    archive = task.robot.model.saveToString()
    signals = _rollout.frame_translation_signals(archive, task.frame_id, q, v, a)
    rows = list(task.axes)
    return tuple(np.ascontiguousarray(signal[:, rows]) for signal in signals)


def _raise_divergence(setup: Setup, y: np.ndarray, n: int, sample: int, trial: int) -> None:
    """Raise DivergenceError for a non-finite state or a runaway joint."""
    settings = setup.settings
    time = settings.time[sample]
    where = f"trial {trial} diverged at t = {time:.4f} s (sample {sample} of {settings.samples})"
    if not np.all(np.isfinite(y)):
        raise DivergenceError(f"{where}: the state is not finite")
    speeds = np.abs(y[n:])
    if speeds.max() > settings.runaway_speed:
        j = int(np.argmax(speeds))
        raise DivergenceError(
            f"{where}: {setup.robot.joint_names[j]} speed {y[n + j]:.4g} exceeds "
            f"runaway_speed {settings.runaway_speed:g}"
        )
    raise AssertionError(f"{where}, but the state {y} is finite and within runaway_speed")


def lifted_available() -> bool:
    """Whether the compiled module has the linearised loop and its Riccati solve (a build
    older than them does not: :mod:`ilic.laws.lifted_loop` then runs them in numpy)."""
    return _rollout is not None and hasattr(_rollout, "norm_optimal_solve")


def lifted_loop(
    model: pin.Model,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    frame: int,
    axes: list[int],
    jacobians: np.ndarray,
    contact: np.ndarray,
    contact_stiffness: np.ndarray,
    kp: np.ndarray,
    kv: np.ndarray,
    target_inertia: np.ndarray,
    target_damping: np.ndarray,
    target_stiffness: np.ndarray,
    dt: float,
    substeps: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Φ, Γ, C, D of the nominal loop linearised at every sample, in C++ (the method of
    :func:`ilic.laws.lifted_loop.linearize_along`); ``frame`` >= 0 is a frame-position task's
    frame (its world-aligned translation Jacobian, rows ``axes``), else ``jacobians`` (N, m, n)
    gives J; ``contact_stiffness`` (N, m, m) is the surface's K̂_i, used where ``contact``."""
    assert _rollout is not None, UNAVAILABLE  # callers check lifted_available()
    return _rollout.lifted_loop(
        model.saveToString(), np.ascontiguousarray(q), np.ascontiguousarray(v),
        np.ascontiguousarray(a), int(frame), [int(j) for j in axes],
        np.ascontiguousarray(jacobians, dtype=float), np.ascontiguousarray(contact, dtype=bool),
        np.ascontiguousarray(contact_stiffness, dtype=float), kp, kv, target_inertia,
        target_damping, target_stiffness,
        float(dt), int(substeps),
    )  # fmt: skip


def norm_optimal_solve(
    transition: np.ndarray,
    input_: np.ndarray,
    output: np.ndarray,
    feedthrough: np.ndarray,
    error: np.ndarray,
    feedforward: np.ndarray,
    error_weight: np.ndarray,
    change_weight: np.ndarray,
    size_weight: np.ndarray,
) -> np.ndarray:
    """The norm-optimal update Δm by the Riccati recursion, in C++ (the method of
    :func:`ilic.laws.lifted_loop.norm_optimal_update`)."""
    assert _rollout is not None, UNAVAILABLE  # callers check lifted_available()
    return _rollout.norm_optimal_solve(
        transition, input_, output, feedthrough, error, feedforward,
        error_weight, change_weight, size_weight,
    )  # fmt: skip

"""The trial before it runs: trial k + 1 predicted on the nominal model with the surface the
learner identified, and the limits it would cross (docs/limits.md).

The learner knows the nominal model, the rig's PD gains, the reference and the delay it leads
by; :class:`NominalLoop` simulates the trial with those (:func:`ilic.run_trial`: the PD loop of
eq. 7 at f_s, the model's arm, the identified plane K̂_E) and the feedforward about to be handed
over. The model is not the plant, so where a measured trial k exists the prediction of trial
k + 1 is the model's, corrected by what the model missed of trial k,

    y_{k+1} ≈ y_model(m_{k+1}) + (ŷ_k − y_model(m_k)),

for y the commanded u, its rate and the contact force; the joint positions are the model's
(a limit margin is about the motion the reference commands). Before the first trial there is
nothing measured: the prediction is the model's alone.

The measured trial carries what no model predicts: the rig's noise, which the PD loop turns
into a commanded torque that jitters from sample to sample (on the realistic Panda its rate has
a standard deviation of 100–150 N m/s on joints 1–4). The correction ŷ_k − y_model(m_k) is
therefore its part below a tenth of the sampling rate (a zero-phase Butterworth filter: the
feedforward's own steps and the impact stay in the model's part), and the part above it gives an
*allowance* per joint, :data:`ALLOWANCE` times its largest magnitude, that the prediction keeps
free below each limit: the next trial's noise is another draw from the same spread, not the
one trial k had (and a burst the model does not know of, such as an impact or a joint's
stick-slip, is in that part too).

The model's predicted change itself is trusted to within :data:`MODEL_ERROR` of it (the arm's
inertias, payload and friction are not the model's): the prediction keeps
MODEL_ERROR |y_model(m_{k+1}) − y_model(m_k)| free below each limit too, so that a large
change of the feedforward is handed over only with room to spare, and a small one — learning
that has converged — close to the limit.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ilic.environments.compliant_surface import CompliantSurface
from ilic.environments.free_space import FreeSpace
from ilic.impedance import TargetImpedance
from ilic.laws.measurement import MeasuredTrial
from ilic.laws.surface_identification import SurfaceEstimate
from ilic.limits import ResolvedLimits
from ilic.reference import SampledTrajectory
from ilic.robot import RobotModel
from ilic.sim.plant import Actuators, Plant
from ilic.sim.setup import FeedbackGains, Setup, TrialSettings
from ilic.tasks.base import TaskSpace

#: The share by which the plant may differ from the model's predicted change of a trial: the
#: prediction of trial k + 1 is widened by MODEL_ERROR |y_model(m_{k+1}) − y_model(m_k)|.
MODEL_ERROR = 0.5
#: The allowance for the rig's noise: this many times the 99th percentile of the magnitude of
#: a measured signal's part above :data:`SMOOTHING` times the sampling rate.
ALLOWANCE = 1.0
SMOOTHING = 0.1


@dataclass(frozen=True)
class Crossing:
    """A limit a predicted trial crosses: which (``effort``, ``torque_rate``, ``contact_force``,
    ``joint_range``, ``feedforward_step``), on which joint or axis, when [s], by how much."""

    limit: str
    where: str
    time: float
    value: float
    bound: float

    def text(self) -> str:
        units = {"effort": "N m | N", "torque_rate": "N m/s | N/s", "contact_force": "N",
                 "joint_range": "rad | m", "feedforward_step": "N m | N"}  # fmt: skip
        what = {"effort": "|u|", "torque_rate": "|u̇|", "contact_force": "|F|",
                "joint_range": "q", "feedforward_step": "|m_{k+1} − m_k|"}[self.limit]  # fmt: skip
        relation = "outside" if self.limit == "joint_range" else ">"
        return (f"{self.limit} of {self.where}: {what} {self.value:.4g} {relation} "
                f"{self.bound:.4g} [{units[self.limit]}] at t = {self.time:.3f} s")  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        return {"limit": self.limit, "where": self.where, "time": self.time,
                "value": self.value, "bound": self.bound}  # fmt: skip


@dataclass(frozen=True)
class PredictedTrial:
    """Trial k + 1 as the learner predicts it: commanded u (N, n), its rate (N, n) [per s, the
    first sample's 0], the contact force's magnitude on the translational axes (N,), the joint
    positions q (N, n); how it was predicted (``anchored``: on a measured trial), and the
    allowances for the rig's noise kept free below each limit (module docstring): on u and on
    its rate per joint, on the force."""

    time: np.ndarray
    u: np.ndarray
    rate: np.ndarray
    force: np.ndarray
    q: np.ndarray
    anchored: bool
    u_allowance: np.ndarray | float = 0.0
    rate_allowance: np.ndarray | float = 0.0
    force_allowance: float = 0.0
    u_change: np.ndarray | float = 0.0  # y_model(m_{k+1}) − y_model(m_k), for the model error
    force_change: np.ndarray | float = 0.0

    @property
    def u_margin(self) -> np.ndarray:
        """What the prediction keeps free below the effort limit: noise and model error."""
        return self.u_allowance + MODEL_ERROR * np.abs(self.u_change)

    @property
    def rate_margin(self) -> np.ndarray:
        change = np.asarray(self.u_change, dtype=float)
        spread = MODEL_ERROR * np.abs(_rate(change, self.time)) if change.ndim else 0.0
        return self.rate_allowance + spread

    @property
    def force_margin(self) -> np.ndarray:
        return self.force_allowance + MODEL_ERROR * np.abs(self.force_change)

    def crossings(
        self,
        limits: ResolvedLimits,
        joints: tuple[str, ...],
        change: np.ndarray | None = None,
        scale: float = 1.0,
    ) -> list[Crossing]:
        """The first crossing of each limit on each joint (``change``: m_{k+1} − m_k, for the
        step), the bounds times ``scale`` (a margin, <= 1)."""
        found: list[Crossing] = []
        time = self.time

        def first(limit: str, excess: np.ndarray, values: np.ndarray, bounds: np.ndarray):
            for j in range(excess.shape[1]):
                hits = np.flatnonzero(excess[:, j])
                if hits.size:
                    i = int(hits[0])
                    found.append(Crossing(limit, joints[j], float(time[i]),
                                          float(values[i, j]), float(bounds[j])))  # fmt: skip

        u = np.abs(self.u) + self.u_margin
        effort = limits.effort * scale
        first("effort", u > effort, u, effort)
        rate = np.abs(self.rate) + self.rate_margin
        rate_bound = limits.torque_rate * scale
        first("torque_rate", rate > rate_bound, rate, rate_bound)
        force = self.force + self.force_margin
        force_bound = limits.contact_force * scale
        over = np.flatnonzero(force > force_bound)
        if over.size:
            i = int(over[0])
            found.append(Crossing("contact_force", "the contact", float(time[i]),
                                  float(force[i]), float(force_bound)))  # fmt: skip
        below, above = self.q < limits.lower, self.q > limits.upper
        outside = below | above
        bounds = np.where(below.any(axis=0), limits.lower, limits.upper)
        first("joint_range", outside, self.q, bounds)
        if change is not None:
            step = limits.feedforward_step
            first("feedforward_step", np.abs(change) > step * (1 + 1e-9), np.abs(change), step)
        return found

    def peaks(self) -> dict[str, Any]:
        """The predicted peaks as the limits are checked (the prediction plus what it keeps
        free for noise and model error), for the record and the one-line verdict."""
        n = self.u.shape[1]
        return {"u": (np.abs(self.u) + self.u_margin).max(axis=0).tolist(),
                "rate": (np.abs(self.rate) + self.rate_margin).max(axis=0).tolist(),
                "force": float((self.force + self.force_margin).max(initial=0.0)),
                "anchored": self.anchored,
                "allowance": {"u": np.broadcast_to(self.u_allowance, n).tolist(),
                              "rate": np.broadcast_to(self.rate_allowance, n).tolist(),
                              "force": float(self.force_allowance)}}  # fmt: skip


@dataclass(frozen=True)
class NominalLoop:
    """What the learner knows of the rig's loop to predict a trial: the nominal robot and task,
    the target impedance, the PD gains (eq. 7), the joint reference q_d, q̇_d, q̈_d and its
    time grid (N,), RK4 substeps per sample, and the delay d it leads by [samples]."""

    robot: RobotModel
    task: TaskSpace
    impedance: TargetImpedance
    gains: FeedbackGains
    time: np.ndarray
    position: np.ndarray  # q_d (N, n)
    velocity: np.ndarray  # q̇_d (N, n)
    acceleration: np.ndarray  # q̈_d (N, n)
    substeps: int = 2
    delay: int = 0
    _cache: dict = field(default_factory=dict, compare=False, repr=False)  # caches

    @classmethod
    def for_setup(cls, setup: Setup, delay: int = 0) -> NominalLoop:
        """The loop of a setup on its nominal model (not its plant)."""
        joint = setup.joint_samples
        return cls(setup.robot, setup.task, setup.impedance, setup.gains, setup.settings.time,
                   joint.position, joint.velocity, joint.acceleration, setup.settings.substeps,
                   delay)  # fmt: skip

    def setup(self, surface: SurfaceEstimate | None) -> Setup:
        """The nominal setup with the identified plane (free space without one); cached per
        surface (its reference's task samples are computed once)."""
        key = ("setup", None if surface is None else repr(surface.to_dict()))
        cached = self._cache.get(key)
        if cached is None:
            setups = [k for k in self._cache if k[0] == "setup"]
            for stale in setups[: max(len(setups) - 3, 0)]:
                del self._cache[stale]  # the last few surfaces only
            cached = self._cache[key] = self._setup(surface)
        return cached

    def _setup(self, surface: SurfaceEstimate | None) -> Setup:
        environment: Any = FreeSpace(self.task.dim)
        if surface is not None and surface.stiffness > 0 and surface.offset is not None:
            environment = CompliantSurface(surface.normal, surface.offset, surface.stiffness)
        reference = SampledTrajectory(self.time, self.position, self.velocity, self.acceleration)
        rate = 1.0 / float(self.time[1] - self.time[0])
        plant = Plant(actuators=Actuators(None, self.delay), label="nominal")
        return Setup(
            self.robot, self.task, self.impedance, self.gains, reference,
            TrialSettings(rate, len(self.time), self.substeps), environment,
            singularity_threshold=None, plant=plant,
        )  # fmt: skip

    def simulate(self, m: np.ndarray, surface: SurfaceEstimate | None) -> PredictedTrial:
        """The model's trial with feedforward m (N, n) on the identified plane."""
        from ilic.errors import DivergenceError
        from ilic.sim.trial import run_trial

        setup = self.setup(surface)
        try:
            record = run_trial(setup, m)
        except DivergenceError as error:  # a feedforward the model cannot follow
            huge = np.full((len(self.time), self.robot.nv), np.inf)
            del error
            return PredictedTrial(self.time, huge, huge, np.full(len(self.time), np.inf), huge,
                                  False)  # fmt: skip
        return PredictedTrial(self.time, record.u, _rate(record.u, self.time),
                              self.task.force_magnitude(record.force), record.q, False)  # fmt: skip

    def predict(
        self,
        following: np.ndarray,
        surface: SurfaceEstimate | None,
        measured: MeasuredTrial | None = None,
    ) -> PredictedTrial:
        """Trial k + 1 with m_{k+1} = ``following`` (module docstring): anchored on the measured
        trial k where one is given."""
        model = self.simulate(following, surface)
        if measured is None:
            return model
        correction, before = self.correction(measured, surface)
        u = model.u + correction.u
        force = model.force + correction.force
        return replace(correction, u=u, rate=_rate(u, self.time),
                       force=np.maximum(force, 0.0), q=model.q, u_change=model.u - before.u,
                       force_change=model.force - before.force)  # fmt: skip

    def as_measured(
        self, measured: MeasuredTrial, surface: SurfaceEstimate | None
    ) -> PredictedTrial:
        """Trial k as the prediction sees it: the model's trial with m_k, corrected by what the
        model missed, with the allowances for the rig's noise (module docstring)."""
        return self.predict(measured.m, surface, measured)

    def correction(
        self, measured: MeasuredTrial, surface: SurfaceEstimate | None
    ) -> tuple[PredictedTrial, PredictedTrial]:
        """What the model missed of trial k: ŷ_k − y_model(m_k), its part below SMOOTHING f_s in
        ``u`` and ``force``, the allowances from the rest (module docstring); and the model's
        trial with m_k. Cached per trial."""
        key = ("correction", id(measured), None if surface is None else repr(surface.to_dict()))
        cached = self._cache.get(key)
        if cached is not None and cached[0] is measured:
            return cached[1]
        before = self.simulate(measured.m, surface)
        u, u_noise = _split(self.commanded(measured) - before.u, self.time)
        missed_force = self.task.force_magnitude(measured.force) - before.force
        force, force_noise = _split(missed_force, self.time)
        correction = PredictedTrial(
            self.time, u, _rate(u, self.time), force, measured.q, True, _allowance(u_noise),
            _allowance(_rate(u_noise, self.time)), float(_allowance(force_noise)),
        )  # fmt: skip
        for stale in [k for k in self._cache if k[0] != "setup"]:
            del self._cache[stale]  # one trial's correction at a time
        self._cache[key] = (measured, (correction, before))
        return correction, before

    def commanded(self, measured: MeasuredTrial) -> np.ndarray:
        """The commanded u of a measured trial: its log's, or eq. 7 on its estimates."""
        if measured.u is not None and np.all(np.isfinite(measured.u)):
            return measured.u
        q_joint, v_joint = measured.q, _joint_velocity(measured, self.task)
        kp, kv = self.gains.stiffness, self.gains.damping
        return (self.velocity - v_joint) @ kv.T + (self.position - q_joint) @ kp.T + measured.m

    def describe(self) -> dict[str, Any]:
        """The loop's gains and settings, for a learner state (its arrays: :meth:`arrays`)."""
        return {"Kp": self.gains.stiffness.tolist(), "Kv": self.gains.damping.tolist(),
                "substeps": self.substeps, "delay": self.delay}  # fmt: skip

    def arrays(self) -> dict[str, np.ndarray]:
        """The joint reference q_d, q̇_d, q̈_d, for a learner state."""
        return {"nominal_q_ref": self.position, "nominal_qd_ref": self.velocity,
                "nominal_qdd_ref": self.acceleration}  # fmt: skip

    @classmethod
    def from_description(
        cls,
        robot: RobotModel,
        task: TaskSpace,
        impedance: TargetImpedance,
        time: np.ndarray,
        spec: dict[str, Any],
        arrays: dict[str, np.ndarray],
    ) -> NominalLoop:
        """The loop of :meth:`describe` and :meth:`arrays` (shapes checked)."""
        from ilic.errors import InputError

        n = robot.nv
        references = [np.asarray(arrays[key], dtype=float) for key in
                      ("nominal_q_ref", "nominal_qd_ref", "nominal_qdd_ref")]  # fmt: skip
        for array in references:
            if array.shape != (len(time), n) or not np.all(np.isfinite(array)):
                raise InputError(f"the nominal loop's joint reference must be finite, "
                                 f"({len(time)}, {n}); got {array.shape}")  # fmt: skip
        gains = FeedbackGains(np.asarray(spec["Kp"], dtype=float),
                              np.asarray(spec["Kv"], dtype=float))  # fmt: skip
        return cls(robot, task, impedance, gains, np.asarray(time, dtype=float), *references,
                   int(spec.get("substeps", 2)), int(spec.get("delay", 0)))  # fmt: skip


def _rate(u: np.ndarray, time: np.ndarray) -> np.ndarray:
    """u̇ per sample [per s]: (u_i − u_{i−1}) f_s, 0 at the first sample."""
    rate = np.zeros_like(u)
    rate[1:] = np.diff(u, axis=0) / np.diff(time)[:, None]
    return rate


def _split(signal: np.ndarray, time: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A measured signal (N,) or (N, n) as its part below :data:`SMOOTHING` f_s (a 4th-order
    zero-phase Butterworth filter) and the rest."""
    from scipy.signal import butter, sosfiltfilt

    sections = butter(4, 2 * SMOOTHING, output="sos")  # the cutoff as a share of Nyquist
    smooth = sosfiltfilt(sections, signal, axis=0, padlen=min(len(time) - 1, 3 * 13))
    return smooth, signal - smooth


def _allowance(noise: np.ndarray) -> np.ndarray:
    """:data:`ALLOWANCE` times the largest |noise| (per column)."""
    return ALLOWANCE * np.abs(noise).max(axis=0)


def _joint_velocity(measured: MeasuredTrial, task: TaskSpace) -> np.ndarray:
    """q̇ of a measured trial: its Ẋ̂ for X = q on every joint, else the FFT derivative of q̂."""
    from ilic.signals import fft_derivatives
    from ilic.tasks.joint_space import JointSpace

    n = task.robot.nv
    if isinstance(task, JointSpace) and list(task.axes) == list(range(n)):
        return measured.xd
    rate = measured.sampling_rate
    return fft_derivatives(measured.q, measured.dt, min(10.0, rate / 2))[1]

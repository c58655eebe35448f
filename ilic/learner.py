"""The learner between trials: one path from a logged trial to the next feedforward.

The paper learns off-line between trials (Remark 3, Section 5.2). :class:`Learner` is that
step, and the only one: :func:`ilic.learn` runs it on the log of each simulated trial
(:meth:`ilic.io.logs.TrialLog.from_record`: q after the encoders, F after the sensor, the m_k
applied), ``ilic learn-step`` on a CSV log from a rig. It

1. puts the log on the controller's grid (:meth:`ilic.io.logs.TrialLog.on_grid`);
2. estimates X̂ = h(q̂) on the nominal task, Ẋ̂ and Ẍ̂ off-line, ŵ (eq. 13 or 44) and
   contact from |F̂| (:class:`ilic.laws.measurement.Measurement`);
3. identifies the surface from the log (:mod:`ilic.laws.surface_identification`: K̂_E along
   a physical normal, the last good estimate kept where a trial's fit is ill-posed);
4. hands that measured trial to the law, m_{k+1} = law.update(trial) (eq. 16 and its
   variants), which reads nothing else but what it was built with;
5. watches itself (:mod:`ilic.laws.safeguard`): where learning grows it returns to the best
   trial's feedforward at a reduced learning rate, and says so.

What the learner carries from one trial to the next (the last surface estimate, the
safeguard's state) is a :class:`LearnerMemory`; every step leaves a review of its trial (RMS and
sup of ŵ, the peak force, the surface, the learning rate, any safeguard action), which
:func:`ilic.learn` keeps in the history and ``ilic learn-step`` in the learner state.

:class:`LearnerState` keeps a learner between logged trials on disk (an .npz file): the
robot, task, target impedance, reference, measurement and law, the current feedforward,
every trial's error norms, and the content digest of every log it learned from, so that
the same trial is never learned twice. A failed step never overwrites the state.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ilic import _validation as check
from ilic.environments.compliant_surface import CompliantSurface
from ilic.errors import DivergenceError, HistoryError, InputError, LimitError, LogError
from ilic.impedance import ErrorForm, TargetImpedance
from ilic.io import strict_json
from ilic.io.logs import TrialLog
from ilic.io.npz import load_npz_with_info, save_npz_atomically
from ilic.laws.base import UpdateLaw
from ilic.laws.constraints import ConstrainedUpdate, keep_limits
from ilic.laws.measurement import MeasuredTrial, Measurement
from ilic.laws.prediction import NominalLoop
from ilic.laws.q_filter import QFilter
from ilic.laws.safeguard import Safeguard, SafeguardState
from ilic.laws.specs import LAW_KINDS, law_from_spec
from ilic.laws.surface_identification import SurfaceEstimate, SurfaceIdentification
from ilic.limits import Limits
from ilic.robot import RobotModel, load_robot
from ilic.sim.setup import SampledReference, Setup
from ilic.tasks.base import TaskSpace
from ilic.tasks.factory import make_task_space
from ilic.tasks.frame_pose import FramePose

STATE_FORMAT = "ilic-learner-3"
#: Learner states this version reads.
STATE_FORMATS = ("ilic-learner-1", "ilic-learner-2", STATE_FORMAT)
__all__ = ["LAW_KINDS", "Learner", "LearnerMemory", "LearnerState", "LearningStep",
           "default_measurement", "law_from_spec"]  # fmt: skip


@dataclass
class LearnerMemory:
    """What the learner carries from trial to trial: the surface estimate it last had and the
    safeguard's state (:class:`ilic.laws.safeguard.SafeguardState`)."""

    surface: SurfaceEstimate | None = None
    safeguard: SafeguardState = field(default_factory=SafeguardState)

    @property
    def trials(self) -> int:
        """How many trials it has learned from."""
        return len(self.safeguard.rms)


@dataclass(frozen=True)
class LearningStep:
    """One learning step: the measured trial k the law saw (with the surface identified from
    it), m_{k+1}, and the trial's review (RMS and sup ŵ per axis, the peak force, the surface,
    the learning rate of the update, what the safeguard did, if anything)."""

    measured: MeasuredTrial
    feedforward: np.ndarray  # m_{k+1} (N, n)
    review: dict[str, Any] = field(default_factory=dict)
    stopped: LimitError | None = None  # the predicted trial k + 1 crosses a limit

    @property
    def action(self) -> dict[str, Any] | None:
        """What the safeguard did after this trial (None: nothing)."""
        return self.review.get("safeguard")


@dataclass(frozen=True)
class Learner:
    """From a log to the next feedforward (module docstring): the learner's nominal task
    X = h(q), target impedance (eq. 9), reference X_d, Ẋ_d, Ẍ_d on the controller's grid
    ``time``, the impedance error's form (eq. 13 or 44, with F_d), the measurement and the
    law, how it identifies the surface and how it watches itself."""

    task: TaskSpace
    impedance: TargetImpedance
    reference: SampledReference
    time: np.ndarray
    law: UpdateLaw
    measurement: Measurement
    error_form: ErrorForm = "eq13"
    desired_force: np.ndarray | None = None
    identification: SurfaceIdentification = field(default_factory=SurfaceIdentification)
    safeguard: Safeguard = field(default_factory=Safeguard)
    limits: Limits | None = None
    nominal: NominalLoop | None = None
    override_limits: bool = False

    def __post_init__(self) -> None:
        time = check.finite_array(self.time, "time")
        if time.ndim != 1 or time.size < 8:
            raise InputError(f"time must have shape (N,) with N >= 8, got {time.shape}")
        object.__setattr__(self, "time", time)
        m = self.task.dim
        if self.impedance.dim != m:
            raise InputError(f"impedance has {self.impedance.dim} axes, the task space {m}")
        for name in ("position", "velocity", "acceleration"):
            check.samples(getattr(self.reference, name), time.size, m, f"reference {name}")
        if self.error_form not in ("eq13", "eq44"):
            raise InputError(f"error_form must be 'eq13' or 'eq44', got {self.error_form!r}")
        self.measurement.check_grid(m, time.size, 1.0 / float(time[1] - time[0]))
        q_filter = getattr(self.law, "q_filter", None)
        if isinstance(q_filter, QFilter):  # refused before a trial runs, not after it
            q_filter.check_grid(self.task.robot.nv, time.size, 1.0 / float(time[1] - time[0]))
        check.instance(self.identification, SurfaceIdentification, "identification",
                       "an ilic SurfaceIdentification")  # fmt: skip
        self.identification.check_task(self.task)
        check.instance(self.safeguard, Safeguard, "safeguard", "an ilic Safeguard")
        if self.limits is not None:
            check.instance(self.limits, Limits, "limits", "an ilic Limits")
            if self.limits.active and self.nominal is None:
                raise InputError(
                    "limits need the rig's loop to predict a trial (the PD gains K_p, K_v and "
                    "the joint reference: learn-init --from, or --Kp and --Kv)"
                )
            self.limits.resolve(self.task.robot)  # bad limits fail now, not after a trial

    @classmethod
    def for_setup(
        cls,
        setup: Setup,
        law: UpdateLaw,
        measurement: Measurement | None = None,
        identification: SurfaceIdentification | None = None,
        safeguard: Safeguard | None = None,
        limits: Limits | None = None,
    ) -> Learner:
        """The learner of a setup's nominal task, target, reference and error form;
        ``measurement`` defaults to :func:`default_measurement`, ``identification`` to an
        estimate along a normal found from the force, ``safeguard`` to the defaults of
        :mod:`ilic.laws.safeguard`; ``limits`` (docs/limits.md) are kept on the setup's nominal
        loop, led by the law's delay."""
        identification = SurfaceIdentification() if identification is None else identification
        surface = setup.environment
        keeps = limits is not None and limits.active
        if keeps and isinstance(surface, CompliantSurface) and identification.prior(
            setup.task) is None and identification.mode == "estimate":  # fmt: skip
            # the first trial's prediction needs a surface: the experiment's, refined by the log
            identification = replace(identification, stiffness=surface.stiffness,
                                     normal=surface.normal, offset=surface.offset)  # fmt: skip
        return cls(
            setup.task,
            setup.impedance,
            setup.task_samples,
            setup.settings.time,
            law,
            default_measurement(setup.settings.sampling_rate) if measurement is None
            else measurement,
            setup.error_form,
            setup.desired_force,
            identification,
            Safeguard() if safeguard is None else safeguard,
            limits,
            NominalLoop.for_setup(setup, int(getattr(law, "delay_samples", 0)))
            if limits is not None and limits.active else None,
        )  # fmt: skip

    @property
    def sampling_rate(self) -> float:
        """f_s [Hz], the learner's grid's."""
        return 1.0 / float(self.time[1] - self.time[0])

    def measure(
        self, log: TrialLog, *, resample: bool = False, previous: SurfaceEstimate | None = None
    ) -> MeasuredTrial:
        """The measured trial of a log: on the grid, X̂, Ẋ̂, Ẍ̂, F̂, ŵ, contact, and the
        surface identified from it (``previous``: the estimate the learner had before)."""
        on_grid = log.on_grid(self.time, resample=resample)
        measured = self.measurement.estimate(
            on_grid, self.task, self.impedance, self.reference,
            error_form=self.error_form, desired_force=self.desired_force,
        )  # fmt: skip
        if previous is None:
            previous = self.identification.prior(self.task)
        surface = self.identification.identify(
            self.task, measured.x, measured.xd, measured.force, measured.contact, previous
        )
        return replace(measured, surface=surface)

    def update(self, measured: MeasuredTrial) -> np.ndarray:
        """m_{k+1} = law.update(measured), checked to be (N, n) and finite."""
        following = np.asarray(self.law.update(measured), dtype=float)
        expected = measured.m.shape
        if following.shape != expected:
            raise InputError(
                f"the learning law returned m_{{k+1}} of shape {following.shape}, "
                f"expected {expected}"
            )
        if not np.all(np.isfinite(following)):
            i = int(np.argwhere(~np.isfinite(following))[0, 0])
            raise DivergenceError(
                f"the learning update is not finite at t = {measured.time[i]:.4f} s "
                f"(sample {i} of {measured.samples})"
            )
        return following

    def step(
        self, log: TrialLog, memory: LearnerMemory | None = None, *, resample: bool = False
    ) -> LearningStep:
        """Measure a log, identify the surface, update, and let the safeguard decide
        m_{k+1} (module docstring); ``memory`` (updated in place; None: a first trial) is what
        the learner carried from the earlier trials."""
        memory = LearnerMemory() if memory is None else memory
        measured = self.measure(log, resample=resample, previous=memory.surface)
        return self.decide(measured, memory)

    def decide(self, measured: MeasuredTrial, memory: LearnerMemory) -> LearningStep:
        """m_{k+1} from a measured trial: the law's update, then the safeguard's decision;
        ``memory`` is updated in place."""
        proposed = self.update(measured)
        w = measured.w
        rms = np.sqrt((w**2).mean(axis=0))
        peak = self.peak_force(measured.force)
        trial = memory.trials
        rate = memory.safeguard.rate
        following, action = self.safeguard.step(memory.safeguard, rms, peak, measured.m, proposed)
        memory.surface = measured.surface
        kept, stopped, limits = None, None, None
        if self.keeps_limits:
            try:
                kept = self.keep_limits(following, measured.m, measured.surface, measured,
                                        trial + 1)  # fmt: skip
                following, limits = kept.feedforward, kept.to_dict()
            except LimitError as error:
                stopped, limits = error, {"stopped": str(error)}
        review = {
            "trial": trial,
            "rms_w": rms.tolist(),
            "sup_w": np.abs(w).max(axis=0).tolist(),
            "peak_force": peak,
            "contact_samples": int(measured.contact.sum()),
            "surface": None if measured.surface is None else measured.surface.to_dict(),
            "rate": rate if action is None else action["rate"],
            "safeguard": action,
            "limits": limits,
        }
        return LearningStep(measured, following, review, stopped)

    @property
    def keeps_limits(self) -> bool:
        """Whether the learner keeps limits (docs/limits.md)."""
        return self.limits is not None and self.limits.active and self.nominal is not None

    def keep_limits(
        self,
        proposed: np.ndarray,
        applied: np.ndarray | None,
        surface: SurfaceEstimate | None,
        measured: MeasuredTrial | None = None,
        following_trial: int = 0,
        plan: bool | None = None,
    ) -> ConstrainedUpdate:
        """m_{k+1} kept within the limits (:func:`ilic.laws.constraints.keep_limits`; in the
        ``check`` mode only checked) for trial ``following_trial``; a prediction that still
        crosses one is a LimitError naming it, unless ``override_limits``. ``plan`` (None: as
        the mode says) forces planning on or off."""
        from ilic.laws.norm_optimal import NormOptimalLaw

        assert self.limits is not None and self.nominal is not None
        resolved = self.limits.resolve(self.task.robot)
        law = self.law if isinstance(self.law, NormOptimalLaw) else None
        planning = self.limits.mode == "keep" if plan is None else plan
        try:
            kept = keep_limits(self.nominal, resolved, proposed, applied, surface, measured, law,
                               plan=planning)  # fmt: skip
        except LimitError as error:  # no plan keeps them
            if not self.override_limits:
                raise LimitError(f"the predicted trial {following_trial}: {error}") from None
            kept = keep_limits(self.nominal, resolved, proposed, applied, surface, measured,
                               plan=False)  # fmt: skip
        if kept.crossings and not self.override_limits:
            first = kept.crossings[0]
            raise LimitError(
                f"the predicted trial {following_trial} crosses a limit: {first.text()}"
                + (f" (and {len(kept.crossings) - 1} more)" if len(kept.crossings) > 1 else "")
                + "; the feedforward is not handed over (override: --override-limits)"
            )
        return kept

    def first_feedforward(self, m0: np.ndarray | None = None) -> tuple[np.ndarray, Any]:
        """m_0, the first trial's feedforward, kept within the limits on the model's prediction
        with the identification's prior surface, in either mode (no law has spoken yet):
        (m_0, the constrained update or None)."""
        count, n = len(self.time), self.task.robot.nv
        start = np.zeros((count, n)) if m0 is None else np.asarray(m0, dtype=float)
        if not self.keeps_limits:
            return start, None
        kept = self.keep_limits(start, None, self.identification.prior(self.task), plan=True)
        return kept.feedforward, kept

    def peak_force(self, force: np.ndarray) -> float:
        """The peak |F̂| [N] over the trial, on the task's translational axes (all axes where
        it has none): the force a sensor's overload limit sees."""
        return float(self.task.force_magnitude(force).max(initial=0.0))

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for a history's metadata."""
        return {
            "measurement": self.measurement.describe(),
            "error_form": self.error_form,
            "identification": self.identification.describe(),
            "safeguard": self.safeguard.describe(),
            "limits": None if self.limits is None else self.limits.describe(),
        }


def default_measurement(sampling_rate: float) -> Measurement:
    """The FFT filter at the Nyquist frequency ``sampling_rate / 2`` for every axis, contact
    where F̂ ≠ 0: what :func:`ilic.learn` uses when it is given no measurement."""
    return Measurement(check.positive(sampling_rate, "sampling_rate", "Hz") / 2)


class LearnerState:
    """A :class:`Learner` between logged trials, on disk (module docstring)."""

    def __init__(
        self,
        robot: RobotModel,
        learner: Learner,
        law_spec: dict[str, Any],
        feedforward: np.ndarray | None = None,
        norms: dict[str, list] | None = None,
        logs: list[dict[str, Any]] | None = None,
        memory: LearnerMemory | None = None,
        joint_reference: np.ndarray | None = None,
    ) -> None:
        self.robot, self.learner, self.law_spec = robot, learner, law_spec
        # a rig whose controller adds g(q) itself (docs/rigs.md): its logs' m and u are
        # without g(q̂), and it runs m − g(q_d); None: the rig runs m as it is
        self.joint_reference = joint_reference
        count, n = len(learner.time), robot.nv
        self.feedforward = np.zeros((count, n)) if feedforward is None else feedforward
        self.norms = norms or {"sup_w": [], "rms_w": [], "sup_reference_error": []}
        trials = len(self.norms["sup_w"])
        for key in ("contact_samples", "applied_feedforward_error", "peak_force", "surface",
                    "rate", "safeguard", "limits"):  # fmt: skip
            self.norms.setdefault(key, [None] * trials)
        self.logs = logs if logs is not None else [None] * trials
        self.memory = LearnerMemory() if memory is None else memory

    # -- construction ---------------------------------------------------------------
    @classmethod
    def from_setup(
        cls,
        setup: Setup,
        law_spec: dict[str, Any],
        measurement: Measurement,
        identification: SurfaceIdentification | None = None,
        safeguard: Safeguard | None = None,
        limits: Limits | None = None,
        gravity_compensated: bool = False,
    ) -> LearnerState:
        """A new state for a setup's nominal robot, task, target and reference; the law by
        ``law_spec`` (:func:`ilic.laws.specs.law_from_spec`), the measurement, how it
        identifies the surface, how it watches itself and the limits it keeps (on the setup's
        nominal loop: its PD gains and joint reference); ``gravity_compensated``: the rig's
        controller adds g(q) itself (docs/rigs.md)."""
        law = law_from_spec(law_spec, setup.robot, setup.task, setup.impedance)
        learner = Learner.for_setup(setup, law, measurement, identification, safeguard, limits)
        joint_reference = setup.joint_samples.position.copy() if gravity_compensated else None
        return cls(setup.robot, learner, dict(law_spec), joint_reference=joint_reference)

    @property
    def gravity_compensated(self) -> bool:
        """Whether the rig's controller adds g(q) itself (docs/rigs.md)."""
        return self.joint_reference is not None

    def rig_feedforward(self, m: np.ndarray) -> np.ndarray:
        """What the rig runs for m: m − g(q_d) where its controller adds g(q), else m."""
        if self.joint_reference is None:
            return m
        return m - np.array([self.robot.gravity(q) for q in self.joint_reference])

    def _full_log(self, log: TrialLog) -> TrialLog:
        """A gravity-compensated rig's log with g(q̂) added back to its m (and u)."""
        if self.joint_reference is None:
            return log
        gravity = np.array([self.robot.gravity(q) for q in log.q])
        return replace(log, m=log.m + gravity, u=None if log.u is None else log.u + gravity)

    @property
    def task(self) -> TaskSpace:
        return self.learner.task

    @property
    def time(self) -> np.ndarray:
        return self.learner.time

    @property
    def sampling_rate(self) -> float:
        return self.learner.sampling_rate

    @property
    def trials(self) -> int:
        return len(self.norms["sup_w"])

    def learned_from(self, log: TrialLog) -> int | None:
        """The trial whose log had this content, or None if it was never learned from."""
        digest = log.digest()
        for k, entry in enumerate(self.logs):
            if entry is not None and entry.get("sha256") == digest:
                return k
        return None

    # -- one step ---------------------------------------------------------------------
    def step(
        self, log: TrialLog, *, resample: bool = False, source: str | None = None
    ) -> LearningStep:
        """m_{k+1} from a logged trial; updates the state in memory (nothing on failure).

        Refuses (LogError) a log whose content it already learned from: its update would be
        applied twice."""
        earlier = self.learned_from(log)
        if earlier is not None:
            name = source or "this log"
            raise LogError(
                f"{name} was already learned from (trial {earlier}, content sha256 "
                f"{self.logs[earlier]['sha256'][:16]}...): learning from a trial twice applies "
                "its update twice; run the next trial with the latest feedforward and log that"
            )
        digest = log.digest()
        self._check_range(log)
        memory = copy.deepcopy(self.memory)  # the state changes only if the step succeeds
        written = self.rig_feedforward(self.feedforward)  # what the rig was given
        logged_m = log.m
        log = self._full_log(log)
        try:
            with np.errstate(over="raise", invalid="raise"):
                step = self.learner.step(log, memory, resample=resample)
        except (FloatingPointError, DivergenceError) as e:
            raise LogError(
                f"the update overflows ({e}): the log's values are out of range (largest |q| "
                f"{np.abs(log.q).max():.3g}, |F| {np.abs(log.force).max():.3g})"
            ) from e
        if step.stopped is not None and not self.learner.override_limits:
            raise step.stopped  # nothing changes: the feedforward is not handed over
        measured = step.measured
        w = measured.w
        if not np.all(np.isfinite(w)):
            raise LogError(
                f"the impedance error ŵ is not finite (an overflow): the log's values are out "
                f"of range (largest |q| {np.abs(log.q).max():.3g}, |F| "
                f"{np.abs(log.force).max():.3g})"
            )
        self.norms["sup_w"].append(np.abs(w).max(axis=0).tolist())
        self.norms["rms_w"].append(np.sqrt((w**2).mean(axis=0)).tolist())
        self.norms["sup_reference_error"].append(
            np.abs(self.learner.reference.position - measured.x).max(axis=0).tolist()
        )
        self.norms["contact_samples"].append(int(measured.contact.sum()))
        applied = measured.m - self.feedforward
        if self.joint_reference is not None and logged_m.shape == written.shape:
            applied = logged_m - written  # in the rig's terms, as it logged and ran them
        self.norms["applied_feedforward_error"].append(float(np.abs(applied).max()))
        review = step.review
        for key in ("peak_force", "surface", "rate", "safeguard", "limits"):
            self.norms[key].append(review[key])
        self.logs.append({"sha256": digest, "source": source})
        self.feedforward = step.feedforward
        self.memory = memory
        return step

    def _check_range(self, log: TrialLog) -> None:
        """Refuse a log whose q lies far outside a joint's range (more than the range's
        width beyond a limit): the wrong log, the wrong units or a broken encoder."""
        lower, upper = self.robot.lower_limits, self.robot.upper_limits
        span = upper - lower
        for j, name in enumerate(self.robot.joint_names):
            if not (np.isfinite(span[j]) and 0 < span[j] < 1e6) or j >= log.q.shape[1]:
                continue  # no meaningful range in the URDF (a continuous joint)
            outside = (log.q[:, j] < lower[j] - span[j]) | (log.q[:, j] > upper[j] + span[j])
            if outside.any():
                i = int(np.argmax(outside))
                raise LogError(
                    f"{log.source or 'the log'}, line {i + 2}: q_{name} = {log.q[i, j]:.6g} is "
                    f"far outside {name}'s range [{lower[j]:.6g}, {upper[j]:.6g}]"
                )

    # -- persistence ----------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write the state atomically (:func:`ilic.io.npz.save_npz_atomically`); its JSON is
        standard JSON."""
        learner, robot, task = self.learner, self.robot, self.learner.task
        info = {
            "format": STATE_FORMAT,
            "robot": robot.name,
            "urdf": str(robot.urdf_path) if robot.urdf_path else None,
            "locked_joints": robot.locked_joints,
            "joint_names": robot.joint_names,
            "task": task.label,
            "axes": list(task.axis_names),
            "impedance": {
                "Mm": learner.impedance.inertia.tolist(),
                "Cm": learner.impedance.damping.tolist(),
                "Km": learner.impedance.stiffness.tolist(),
            },
            "reference_rotation": _rotation_of(task),
            "law": self.law_spec,
            "measurement": learner.measurement.describe(),
            "identification": learner.identification.describe(),
            "safeguard": learner.safeguard.describe(),
            "limits": None if learner.limits is None else learner.limits.describe(),
            "nominal": None if learner.nominal is None else learner.nominal.describe(),
            "gravity_compensated": self.gravity_compensated,
            "memory": {
                "surface": None if self.memory.surface is None else self.memory.surface.to_dict(),
                "safeguard": self.memory.safeguard.to_dict(),
            },
            "error_form": learner.error_form,
            "norms": self.norms,
            "logs": self.logs,
        }
        reference = learner.reference
        arrays = {
            "time": learner.time,
            "feedforward": self.feedforward,
            "x_ref": reference.position,
            "xd_ref": reference.velocity,
            "xdd_ref": reference.acceleration,
            "state.json": np.frombuffer(strict_json.dumps(info).encode(), dtype=np.uint8),
        }
        if learner.desired_force is not None:
            arrays["desired_force"] = learner.desired_force
        if learner.nominal is not None:
            arrays.update(learner.nominal.arrays())
        if self.joint_reference is not None:
            arrays["joint_reference"] = self.joint_reference
        arrays.update(self.memory.safeguard.arrays())
        return save_npz_atomically(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> LearnerState:
        """Read a state written by :meth:`save` (the robot is reloaded from its URDF); a
        damaged one (a key missing or of the wrong type, arrays of the wrong shape or not
        finite) is a HistoryError that says what is wrong."""
        if not isinstance(path, str | os.PathLike) or not os.fspath(path):
            raise InputError(f"path: a learner state's path must be a path, got "
                             f"{type(path).__name__} {path!r}")  # fmt: skip
        arrays, info = load_npz_with_info(path, "state.json", "learner state", "learner state")
        if info.get("format") not in STATE_FORMATS:
            raise HistoryError(f"{path} is not an ilic learner state")
        _check_state(path, arrays, info)
        source = info["urdf"] if info["robot"] not in ("tt3000",) else info["robot"]
        robot = load_robot(source, locked_joints=info["locked_joints"])
        if robot.joint_names != info["joint_names"]:
            raise HistoryError(
                f"{path}: robot joints {robot.joint_names} differ from the "
                f"state's {info['joint_names']}"
            )
        axes = info["axes"]
        task = make_task_space(robot, info["task"] + ("@" + ",".join(axes)))
        if info.get("reference_rotation") is not None:
            task = FramePose(robot, task.frame, axes, np.array(info["reference_rotation"]))
        imp = info["impedance"]
        impedance = TargetImpedance(imp["Mm"], imp["Cm"], imp["Km"])
        spec = info["law"]
        if "measurement" in info:
            measurement = Measurement.from_description(info["measurement"])
        else:  # ilic-learner-1: the FFT cutoff, and the threshold in the law's spec
            measurement = Measurement(
                info["derivative_cutoff_hz"], "fft", spec.get("contact_threshold", 0.0)
            )
        reference = SampledReference(arrays["x_ref"], arrays["xd_ref"], arrays["xdd_ref"])
        try:
            law = law_from_spec(spec, robot, task, impedance)
            identification = SurfaceIdentification.from_description(info.get("identification"))
            safeguard = Safeguard.from_description(info.get("safeguard"))
            limits = Limits.from_description(info.get("limits"))
            nominal = None
            if info.get("nominal") is not None:
                nominal = NominalLoop.from_description(robot, task, impedance, arrays["time"],
                                                       info["nominal"], arrays)  # fmt: skip
            learner = Learner(
                task, impedance, reference, arrays["time"], law, measurement,
                info.get("error_form", "eq13"), arrays.get("desired_force"), identification,
                safeguard, limits, nominal,
            )  # fmt: skip
        except (InputError, KeyError, ValueError) as e:
            raise HistoryError(f"{path}: its law or learner settings do not build: {e}") from e
        kept = info.get("memory") or {}
        surface = kept.get("surface")
        memory = LearnerMemory(
            None if surface is None else SurfaceEstimate.from_dict(surface),
            SafeguardState.from_dict(kept.get("safeguard"), arrays),
        )
        if not kept:  # an older state: the safeguard learns the trials' figures from its norms
            memory.safeguard.rms = [list(r) for r in info["norms"]["rms_w"]]
        joint_reference = None
        if info.get("gravity_compensated"):
            joint_reference = arrays.get("joint_reference")
            if joint_reference is None or joint_reference.shape != arrays["feedforward"].shape:
                raise HistoryError(
                    f"{path} is a damaged learner state: a gravity-compensated rig's "
                    "joint_reference is missing or of the wrong shape"
                )
        return cls(robot, learner, spec, arrays["feedforward"], info["norms"], info.get("logs"),
                   memory, joint_reference)  # fmt: skip

    def check_matches(self, robot_name: str | None = None, task: str | None = None) -> None:
        """Raise if the state belongs to another robot or task."""
        if robot_name is not None and robot_name != self.robot.name:
            raise HistoryError(
                f"learner state is for robot {self.robot.name!r}, not {robot_name!r}"
            )
        if task is not None and task != self.task.label:
            raise HistoryError(f"learner state is for task {self.task.label!r}, not {task!r}")


def _rotation_of(task: TaskSpace) -> list | None:
    rotation = getattr(task, "reference_rotation", None)
    return None if rotation is None else np.asarray(rotation).tolist()


def _check_state(path: str | os.PathLike, arrays: dict[str, np.ndarray], info: dict) -> None:
    """A learner state's JSON and arrays have what :meth:`LearnerState.load` reads, finite."""
    kinds = {"robot": str, "urdf": str | None, "locked_joints": dict, "joint_names": list,
             "task": str, "axes": list, "impedance": dict, "law": dict,
             "norms": dict}  # fmt: skip
    if info.get("format") != "ilic-learner-1":
        kinds["measurement"] = dict
    else:  # ilic-learner-1
        kinds["derivative_cutoff_hz"] = float | int
    for key, kind in kinds.items():
        if key not in info or not isinstance(info[key], kind) or isinstance(info[key], bool):
            raise HistoryError(f"{path} is a damaged learner state: {key!r} is missing or wrong")
    if not isinstance(info["law"].get("kind"), str):
        raise HistoryError(f"{path} is a damaged learner state: the law has no kind")
    for key in ("Mm", "Cm", "Km"):
        if not isinstance(info["impedance"].get(key), list):
            raise HistoryError(f"{path} is a damaged learner state: impedance[{key!r}] is missing")
    for key in ("sup_w", "rms_w", "sup_reference_error"):
        if not isinstance(info["norms"].get(key), list):
            raise HistoryError(f"{path} is a damaged learner state: norms[{key!r}] is missing")
    for key in ("contact_samples", "applied_feedforward_error"):
        value = info["norms"].get(key)
        if value is not None and not isinstance(value, list):
            raise HistoryError(f"{path} is a damaged learner state: norms[{key!r}] is not a list")
    logs = info.get("logs")
    if logs is not None and (
        not isinstance(logs, list)
        or any(entry is not None and not isinstance(entry, dict) for entry in logs)
    ):
        raise HistoryError(f"{path} is a damaged learner state: 'logs' is not a list of entries")
    time = arrays.get("time")
    if (
        time is None
        or time.ndim != 1
        or time.shape[0] < 2
        or time.dtype.kind != "f"
        or not np.all(np.isfinite(time))
        or not np.all(np.diff(time) > 0)
    ):
        raise HistoryError(f"{path} is a damaged learner state: no increasing time")
    n, m = len(info["joint_names"]), len(info["axes"])
    shapes = {"feedforward": n, "x_ref": m, "xd_ref": m, "xdd_ref": m}
    if "desired_force" in arrays:
        shapes["desired_force"] = m
    for key, width in shapes.items():
        value = arrays.get(key)
        if value is None or value.shape != (time.shape[0], width):
            shape = None if value is None else value.shape
            raise HistoryError(f"{path} is a damaged learner state: {key} has shape {shape}, "
                               f"not ({time.shape[0]}, {width})")  # fmt: skip
        if value.dtype.kind != "f" or not np.all(np.isfinite(value)):
            raise HistoryError(f"{path} is a damaged learner state: {key} is not finite")

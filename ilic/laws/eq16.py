"""The learning law of eq. 16, m_{k+1} = m_k + L(q_k) w_k (eq. 46 with a noisy w), with a
constant L or a configuration-dependent L(q) such as the model-based
L(q) = γ R(q) J⁺(q) (M_m + M_E)⁻¹.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ilic import _validation as check
from ilic.environments.base import Environment
from ilic.environments.compliant_surface import CompliantSurface
from ilic.environments.coupling import coupled_inertia_along
from ilic.environments.free_space import FreeSpace
from ilic.errors import InputError
from ilic.impedance import TargetImpedance
from ilic.laws.base import apply_lead, check_delay, check_setup
from ilic.laws.measurement import MeasuredTrial
from ilic.laws.q_filter import QFilter
from ilic.sim.setup import Setup
from ilic.tasks.base import TaskSpace

GainFunction = Callable[[np.ndarray], ArrayLike]


@dataclass(frozen=True)
class LearningLaw:
    """Eq. 16, m_{k+1}(t) = m_k(t) + L(q_k(t)) w_k(t), with L ∈ R^{n×m}.

    ``gain`` is a constant (n, m) matrix (a vector is a diagonal when n = m) or a
    function q → L(q). ``q_filter`` optionally low-passes the update L w_k (zero phase)
    before it is added. ``delay_samples`` is the control delay d the law is told: it applies
    its update d samples earlier, m_{k+1}(t_i) = m_k(t_i) + Q[L w_k](t_{i+d})
    (:func:`ilic.laws.base.apply_lead`).
    """

    gain: np.ndarray | GainFunction
    q_filter: QFilter | None = None
    delay_samples: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "delay_samples", check_delay(self.delay_samples))
        if not callable(self.gain):  # a constant L: numeric and finite now, not at trial 0
            gain = check.finite_array(self.gain, "learning gain L")
            if gain.ndim > 2:
                raise InputError(f"learning gain L must be a diagonal (m,) or an (n, m) "
                                 f"matrix, got shape {gain.shape}")  # fmt: skip
        if self.q_filter is not None and not isinstance(self.q_filter, QFilter):
            raise InputError(f"q_filter must be an ilic.QFilter, got {self.q_filter!r}")

    def gain_at(self, q: np.ndarray, n: int, m: int) -> np.ndarray:
        """L(q), checked to be (n, m) and finite."""
        value = self.gain(q) if callable(self.gain) else self.gain
        array = check.finite_array(value, "learning gain L")
        if array.ndim == 1 and n == m and array.shape == (n,):
            array = np.diag(array)
        if array.shape != (n, m):
            raise InputError(f"learning gain L must be ({n}, {m}), got shape {array.shape}")
        return array

    def gains_along(self, q: np.ndarray, m: int) -> np.ndarray:
        """L(q_i) at every sample, shape (N, n, m). A gain function with an ``along(q)``
        method (e.g. :class:`ilic.laws.eq16.ModelBasedGain`) is evaluated at all samples at once."""
        count, n = q.shape
        if not callable(self.gain):
            return np.broadcast_to(self.gain_at(q[0], n, m), (count, n, m))
        along = getattr(self.gain, "along", None)
        if along is None:
            return np.stack([self.gain_at(q[i], n, m) for i in range(count)])
        gains = check.finite_array(along(q), "learning gain L")
        if gains.shape != (count, n, m):
            raise InputError(
                f"learning gain L along q must be ({count}, {n}, {m}), got {gains.shape}"
            )
        return gains

    def step(self, q: np.ndarray, w: np.ndarray, m: np.ndarray, sampling_rate: float) -> np.ndarray:
        """m_{k+1} = m_k + Q[L(q_k) w_k] (eq. 16), led by the delay, from sampled q (N, n),
        w (N, m) and m_k (N, n)."""
        gains = self.gains_along(q, w.shape[1])
        update = np.einsum("inm,im->in", gains, w)
        if self.q_filter is not None:
            update = self.q_filter.apply(update, sampling_rate)
        return m + apply_lead(update, self.delay_samples)

    def update(self, trial: MeasuredTrial) -> np.ndarray:
        """m_{k+1} from the measured trial: L at the measured q, ŵ (eq. 46), the applied m_k."""
        return self.step(trial.q, trial.w, trial.m, trial.sampling_rate)

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for a history's metadata."""
        if isinstance(self.gain, ModelBasedGain):
            gain: Any = self.gain.describe()
        elif callable(self.gain):
            gain = "function of q"
        else:
            gain = np.asarray(self.gain).tolist()
        q_filter = None if self.q_filter is None else vars(self.q_filter)
        return {"gain": gain, "q_filter": q_filter, "delay_samples": self.delay_samples}


@dataclass(frozen=True)
class ModelBasedGain:
    """L(q) = γ R(q) J⁺(q) (M_m + M_E)⁻¹ on the nominal model (design b, J⁺ Moore–Penrose):
    a function of q, with :meth:`along` for every sample of a trajectory at once.

    On the nominal model (M_m + M_E) J R⁻¹ L = γ I_m, so eq. 17's task-space contraction is
    |1 − γ| everywhere. On a redundant arm R J⁺ keeps the update out of the null space's way
    (the alternative γ pinv((M_m + M_E) J R⁻¹) also gives γ I_m but drove the Panda's null
    space 2.4 rad). ``environment`` supplies M_E (None: free space); the task's robot
    supplies M(q). A model of M_E is a model of the surface: without one, leave it None
    (:attr:`surface_known` and :attr:`assumption` say which it is).
    """

    task: TaskSpace
    impedance: TargetImpedance
    environment: Environment | None = None
    gamma: float = 0.5

    def __post_init__(self) -> None:
        check.instance(self.task, TaskSpace, "task", "an ilic.TaskSpace (e.g. ilic.JointSpace)")
        check.instance(self.impedance, TargetImpedance, "impedance", "an ilic.TargetImpedance")
        if self.environment is not None:
            check.instance(self.environment, Environment, "environment",
                           "an ilic.Environment or None")  # fmt: skip
        gamma = check.scalar(self.gamma, "gamma")
        if not 0 < gamma < 2:
            raise InputError(f"gamma must be in (0, 2) for |1 - gamma| < 1, got {gamma}")
        object.__setattr__(self, "gamma", gamma)
        if self.impedance.dim != self.task.dim:
            raise InputError(
                f"impedance has {self.impedance.dim} axes, the task space {self.task.dim}"
            )

    @classmethod
    def for_setup(cls, setup: Setup, gamma: float = 0.5) -> ModelBasedGain:
        """The gain on a setup's nominal robot, task, target and environment."""
        check_setup(setup)
        return cls(setup.task, setup.impedance, setup.environment, gamma)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        return self.along(np.asarray(q, dtype=float)[None])[0]

    @property
    def surface_known(self) -> bool:
        """Whether L(q) uses a model of the surface: an environment with an inertia M_E
        (a compliant surface without mass adds nothing to L(q), free space neither)."""
        environment = self.environment
        if environment is None or isinstance(environment, FreeSpace):
            return False
        return not (isinstance(environment, CompliantSurface) and environment.mass == 0)

    @property
    def assumption(self) -> str:
        """What L(q) assumes of the environment, in words."""
        if not self.surface_known:
            return "no surface model: M_E = 0 in L(q)"
        return (
            "assumes the surface is known: L(q) uses M_E of the environment model "
            f"{self.environment!r}, which a learner on a real arm is not given"
        )

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for a history's metadata."""
        return {
            "kind": "model_based",
            "gamma": self.gamma,
            "formula": "L(q) = γ R(q) J⁺(q) (M_m + M_E)⁻¹",
            "surface_known": self.surface_known,
            "assumption": self.assumption,
        }

    def along(self, q_all: np.ndarray) -> np.ndarray:
        """L(q_i) at every sample, (N, n, m)."""
        environment = self.environment or FreeSpace(self.task.dim)
        terms = coupled_inertia_along(
            self.task, self.impedance.inertia, environment, q_all, np.zeros(len(q_all))
        )
        pseudo_inverse = np.linalg.pinv(terms.jacobian)  # (N, n, m)
        return self.gamma * terms.mass @ pseudo_inverse @ np.linalg.inv(terms.target)

"""The learning-gain condition of Theorem 1 (eq. 17) along a trajectory.

p(t) = ‖I_n − L(q)(M_m + M_E(X)) J(q) R(q)⁻¹‖, R = M + JᵀM_E J, at every sample; eq. 17
asks for p(t) ≤ p < 1. For a redundant arm (task dimension m < n) the n×n matrix has a
rank-deficient L(·)J part and its norm cannot fall below 1; what governs w is the
task-space contraction p_w(t) = ‖I_m − (M_m + M_E) J R⁻¹ L‖. It makes the impedance
error contract; it says nothing about the null-space motion, which the joint PD loop
(eq. 7) must keep bounded.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ilic import _validation as check
from ilic.environments.coupling import coupled_inertia_along
from ilic.errors import InputError
from ilic.laws.base import UpdateLaw
from ilic.laws.eq16 import LearningLaw
from ilic.laws.plant_inversion import PlantInversionLaw
from ilic.robot import RobotModel
from ilic.sim.record import TrialRecord
from ilic.sim.setup import Setup


@dataclass(frozen=True)
class ContractionProfile:
    """p(t) of eq. 17 (and the task-space p_w(t)) along a trajectory."""

    time: np.ndarray  # (N,) [s]
    q: np.ndarray  # (N, n) configurations
    norm: np.ndarray  # (N,) p(t), n×n matrix of eq. 17
    task_norm: np.ndarray  # (N,) p_w(t), m×m task-space contraction
    contact: np.ndarray  # (N,) M_E active or environment touching
    task_dim: int  # m

    @property
    def redundant(self) -> bool:
        """Task dimension m < n joints."""
        return self.task_dim < self.q.shape[1]

    @property
    def governing(self) -> np.ndarray:
        """The profile that governs w: p for m = n, p_w for a redundant arm."""
        return self.task_norm if self.redundant else self.norm

    @property
    def worst(self) -> int:
        """Index of the sample with the largest governing norm."""
        return int(np.argmax(self.governing))

    @property
    def max(self) -> float:
        """The largest p(t) along the trajectory (eq. 17's governing norm)."""
        return float(self.governing[self.worst])

    @property
    def holds(self) -> bool:
        """Eq. 17 (task-space form for redundant arms): max p < 1."""
        return self.max < 1.0

    def write_csv(self, path: str | os.PathLike) -> Path:
        """p(t) as CSV: time [s], p (eq. 17, n×n), p_task (task-space), contact (0/1);
        written atomically (:func:`ilic.io.files.write_atomically`)."""
        from ilic.io.files import write_atomically

        table = np.column_stack([self.time, self.norm, self.task_norm, self.contact])
        return write_atomically(path, lambda stream: np.savetxt(
            stream, table, delimiter=",", header="time,p,p_task,contact", comments="",
            fmt=["%.6f", "%.9g", "%.9g", "%d"],
        ))  # fmt: skip


#: The induced norms eq. 17 can use (numpy's ``ord`` of a matrix).
NORM_ORDERS = (1, 2, -1, -2, np.inf, -np.inf, "fro", "nuc")


def check_analysis(setup: object, law: object = None, *, needs_law: bool = False) -> None:
    """Refuse a ``setup`` that is not an ilic.Setup and (with ``needs_law``) a ``law`` that is
    not a learning law with gains along a trajectory."""
    check.instance(setup, Setup, "setup", "an ilic.Setup")
    if needs_law and not callable(getattr(law, "gains_along", None)):
        raise InputError(f"law must be an ilic.LearningLaw (eq. 16's constant or model-based L), "
                         f"got {type(law).__name__} {law!r}")  # fmt: skip


def check_order(order: object) -> float | str:
    """Eq. 17's induced norm: one of :data:`NORM_ORDERS`."""
    if isinstance(order, bool) or order not in NORM_ORDERS:
        shown = ", ".join(repr(o) for o in NORM_ORDERS)
        raise InputError(f"order must be one of {shown} (numpy's matrix norms), got {order!r}")
    return order  # type: ignore[return-value]


def trajectory_samples(setup: Setup, trajectory: TrialRecord | np.ndarray | None) -> np.ndarray:
    if trajectory is None:
        return setup.joint_samples.position
    if isinstance(trajectory, TrialRecord):
        q = trajectory.q
    else:
        q = check.finite_array(trajectory, "trajectory")
    if q.ndim != 2 or q.shape[1] != setup.robot.nv:
        raise InputError(f"trajectory must have shape (N, {setup.robot.nv}), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise InputError(
            f"trajectory is not finite at sample {int(np.argwhere(~np.isfinite(q))[0, 0])}"
        )
    return q


def plant_matrices_along(
    setup: Setup, q_all: np.ndarray, times: np.ndarray, robot: RobotModel | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 17's plant at every sample: A = (M_m + M_E) J R⁻¹ (N, m, n), R = M + JᵀM_E J
    (N, n, n) and the contact flags (N,). ``robot`` supplies M(q) (e.g. a perturbed model);
    kinematics come from the setup."""
    terms = coupled_inertia_along(
        setup.task, setup.impedance.inertia, setup.environment, q_all, times, robot
    )
    right = np.swapaxes(terms.target @ terms.jacobian, 1, 2)  # ((M_m + M_E) J)ᵀ, (N, n, m)
    try:
        plants = np.swapaxes(np.linalg.solve(np.swapaxes(terms.mass, 1, 2), right), 1, 2)
    except np.linalg.LinAlgError:
        n = terms.mass.shape[1]
        i = next(i for i in range(len(q_all)) if np.linalg.matrix_rank(terms.mass[i]) < n)
        where = f"sample {i} (t = {times[i]:.4f} s): " if len(q_all) > 1 else ""
        raise InputError(
            f"{where}R = M + JᵀM_E J is singular at q = {np.round(q_all[i], 4).tolist()}"
        ) from None
    return plants, terms.mass, terms.contact


def eq17_profile(
    setup: Setup,
    law: LearningLaw,
    trajectory: TrialRecord | np.ndarray | None = None,
    order: float | str = 2,
    robot: RobotModel | None = None,
) -> ContractionProfile:
    """Eq. 17 at every sample of ``trajectory`` (a record, an (N, n) array of q, or the
    reference q_d). ``order`` is the induced norm (numpy ``ord``: 2, 1, inf, 'fro').
    ``robot`` evaluates M(q) on another model (e.g. with mass errors) than L was built on."""
    check_analysis(setup, law, needs_law=True)
    order = check_order(order)
    if robot is not None:
        check.instance(robot, RobotModel, "robot", "an ilic.RobotModel or None")
    q_all = trajectory_samples(setup, trajectory)
    n, m = setup.robot.nv, setup.task.dim
    time = np.arange(len(q_all)) / setup.settings.sampling_rate
    plants, _, contact = plant_matrices_along(setup, q_all, time, robot)
    gains = law.gains_along(q_all, m)  # (N, n, m)
    norms = np.linalg.norm(np.eye(n) - gains @ plants, ord=order, axis=(1, 2))
    task_norms = np.linalg.norm(np.eye(m) - plants @ gains, ord=order, axis=(1, 2))
    return ContractionProfile(time, q_all, norms, task_norms, contact, m)


def eq17_gain(law: UpdateLaw) -> LearningLaw:
    """The L of eq. 16 that eq. 17 checks for a law.

    A :class:`~ilic.laws.eq16.LearningLaw` is its own. The plant-inversion law's is its
    instantaneous part, the direct feedthrough of w_k into m_{k+1}:
    L_∞(q) = γ M̂(q) J⁺(q) M_m⁻¹ (:mod:`ilic.laws.plant_inversion`). Other laws have no
    L of eq. 16: InputError names them.
    """
    if isinstance(law, LearningLaw):
        return law
    if isinstance(law, PlantInversionLaw):
        inverse_inertia = np.linalg.inv(law.impedance.inertia)

        def gain(q: np.ndarray) -> np.ndarray:
            pinv = np.linalg.pinv(law.task.jacobian(q))
            return law.rate * law.inertia_at(q) @ pinv @ inverse_inertia

        return LearningLaw(gain)
    raise InputError(f"eq. 17 needs a LearningLaw or a PlantInversionLaw, got {type(law).__name__}")

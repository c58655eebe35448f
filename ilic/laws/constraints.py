"""Constrained learning: the next feedforward kept within what the arm tolerates
(docs/limits.md).

Around a trial of the nominal loop, linearised and lifted over its samples
(:mod:`ilic.laws.lifted_loop`), a change δ of the feedforward changes the commanded torque by
δu_i = δ_i − K_p δq_i − K_v δq̇_i, which acts on the arm d samples later (the rig's delay),
x_{i+1} = Φ_i x_i + Γ_i δu_{i−d} with x = (δq, δq̇) and Φ the open-loop arm; in contact it
changes the force on the plane by δF_i = −k n·(J_i δq_i). The limits on trial k + 1 are then
linear in the variables, around the prediction ū, F̄ of :mod:`ilic.laws.prediction` and the
model's change c from trial k that it trusts to within ε (``MODEL_ERROR``):

    |ū_i + δu_i| + ε |c_i + δu_i| ≤ u_max,   the same on u_{i+1} − u_i against R/f_s,
    F̄_i + δF_i + ε |c_F,i + δF_i| ≤ F_max,   |m_{k+1} − m_k| ≤ s  (per sample and joint),

each absolute value two rows, the allowances for the rig's noise taken off the bounds. The
quadratic program keeps the changes, the commands and the states as variables — N (4n)
variables with the dynamics as equality constraints, sparse, never the dense N·n × N·n lifted
matrix — scaled so that its numbers are of one size (the states by the PD gains, each row by
its bound), and is solved by Clarabel through qpsolvers (OSQP where Clarabel stops on a
numerical error). Two costs:

- every law's update is **projected**: m_{k+1} = the feedforward closest to the law's, in the
  least-squares sense over the trial, whose linearised prediction keeps the limits;
- norm-optimal ILC **solves the constrained problem** itself: its cost
  ‖ŵ + G δm‖²_Q + ‖δm‖²_R + ‖m + δm‖²_S (:mod:`ilic.laws.norm_optimal`) over δm = m_{k+1} −
  m_k, in its own linearisation along the measured trial.

A plan aims at :data:`MARGIN` of each limit and is accepted where the nonlinear prediction
stays within a third of the way from there to the limit; otherwise it is linearised again
along its own prediction and solved within a trust region (halved where a round does not
improve), up to :data:`ROUNDS` rounds, and then cut back to a share of its step
(:data:`BACKOFF`).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ilic.errors import LimitError
from ilic.laws.lifted_loop import LiftedLoop, jacobians_along, linearize_along
from ilic.laws.prediction import MODEL_ERROR, Crossing, NominalLoop, PredictedTrial
from ilic.laws.surface_identification import SurfaceEstimate
from ilic.limits import ResolvedLimits

#: How many rounds of the projection, each linearised along the last round's prediction.
ROUNDS = 4
#: The share of each limit the plan aims at, and before a first measured trial (the model's
#: prediction alone, which the plant's differences from the model may exceed). A plan is
#: accepted when its prediction stays within a third of the way from that share to the limit
#: (a linearised plan lands on its bound give or take the arm's nonlinearity; the rest is for
#: what the prediction cannot know of the next trial).
MARGIN = 0.85
FIRST_MARGIN = 0.5
#: The shares of its step m_{k+1} − m_k a plan is cut back to where its rounds still cross.
BACKOFF = (0.5, 0.25, 0.0)
#: The solvers, through qpsolvers, in the order tried: Clarabel's interior point (a sparse
#: LDL of the KKT system, its static regularisation raised: the projection's cost leaves the
#: states unweighted), then OSQP's ADMM where Clarabel stops on a numerical error.
SOLVERS = (("clarabel", {"static_regularization_constant": 1e-7}),
           ("osqp", {"eps_abs": 1e-5, "eps_rel": 1e-5, "max_iter": 10000, "polish": True}))


@dataclass(frozen=True)
class ConstrainedUpdate:
    """m_{k+1} as the limits allow: the feedforward, the prediction it leaves, the limits
    that were active in the plan, the limits still crossed (empty: none), and how."""

    feedforward: np.ndarray
    predicted: PredictedTrial
    active: tuple[str, ...]
    crossings: tuple[Crossing, ...]
    solved: bool  # whether a quadratic program ran (the law's update crossed a limit)
    rounds: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "active": list(self.active), "solved": self.solved, "rounds": self.rounds,
            "crossings": [c.to_dict() for c in self.crossings],
            "predicted": self.predicted.peaks(),
        }  # fmt: skip


def lifted_along_model(
    loop: NominalLoop, m: np.ndarray, surface: SurfaceEstimate | None
) -> tuple[LiftedLoop, np.ndarray, np.ndarray]:
    """The nominal loop linearised along the model's trial with feedforward m: the lifted loop,
    its contact flags and the plane's row k n·J per sample (N, n) (zero out of contact)."""
    from ilic.sim.trial import run_trial

    setup = loop.setup(surface)
    record = run_trial(setup, m)
    stiffness = np.zeros((loop.task.dim, loop.task.dim))
    if surface is not None:
        stiffness = surface.matrix()
    contact = np.asarray(record.contact, dtype=bool)
    dt = float(loop.time[1] - loop.time[0])
    lifted = linearize_along(loop.task, loop.impedance, loop.gains, record.q, record.v,
                             record.a, contact, stiffness, dt, loop.substeps)  # fmt: skip
    return lifted, contact, _plane_rows(loop, record.q, contact, surface)


def _plane_rows(
    loop: NominalLoop, q: np.ndarray, contact: np.ndarray, surface: SurfaceEstimate | None
) -> np.ndarray:
    """k n·J(q_i) per sample in contact (N, n): δF_i = −rows_i · δq_i."""
    rows = np.zeros((len(q), loop.robot.nv))
    if surface is None or surface.stiffness <= 0 or not contact.any():
        return rows
    jacobians, _ = jacobians_along(loop.task, q[contact])
    rows[contact] = surface.stiffness * np.einsum("m,imn->in", surface.normal, jacobians)
    return rows


def solve_constrained(
    lifted: LiftedLoop,
    plane_rows: np.ndarray,
    gains: Any,
    base: PredictedTrial,
    limits: ResolvedLimits,
    step_bounds: tuple[np.ndarray, np.ndarray],
    cost: dict[str, Any],
    dt: float,
    scales: dict[str, float],
    delay: int = 0,
) -> np.ndarray:
    """The quadratic program of the module docstring, solved: δ (N, n), the change of the
    feedforward from the point the plan is linearised at (``base``: the trial predicted there,
    its u, force and the allowances for the rig's noise kept free below each limit).

    ``step_bounds`` (lower, upper) (N, n) box δ; ``cost`` is ``{"kind": "projection",
    "target"}`` (‖δ − target‖²) or ``{"kind": "norm_optimal", "Q", "R", "S", "w", "m"}``;
    ``scales`` the share of each limit kept; ``delay`` the d samples the rig's command takes
    to act. The variables are δ, the commanded change δu_i = δ_i − K_p δq_i − K_v δq̇_i and the
    states, scaled by the PD gains, ξ = (K_p δq, K_v δq̇) per joint [N m]; the arm moves under
    the command d samples old, ξ_{i+1} = Φ̃_i ξ_i + Γ̃_i δu_{i−d} (Φ̃ the open-loop arm); every
    inequality row is divided by its bound, so that the solver sees numbers of one size."""
    import scipy.sparse as sparse
    from qpsolvers import Problem, solve_problem

    count, size, n = lifted.input.shape
    kp, kv = np.asarray(gains.stiffness, dtype=float), np.asarray(gains.damping, dtype=float)
    closure = np.hstack([kp, kv])  # u = m − closure x on the loop's linearisation
    scale = np.concatenate([_diagonal_scale(kp), _diagonal_scale(kv)])  # ξ = scale · x
    open_loop = lifted.transition + np.einsum("iaj,jb->iab", lifted.input, closure)
    transition = open_loop * scale[None, :, None] / scale[None, None, :]
    gain = lifted.input * scale[None, :, None]
    feedback = -closure / scale[None, :]  # δu_i = δ_i + feedback ξ_i
    commands = count * n  # δu follows δ, the states ξ_0..ξ_N follow δu
    offset = 2 * commands
    variables = offset + (count + 1) * size

    def delta(i: np.ndarray, j: int) -> np.ndarray:
        return i * n + j

    def command(i: np.ndarray, j: int) -> np.ndarray:
        return commands + i * n + j

    def state(i: np.ndarray, j: int) -> np.ndarray:
        return offset + i * size + j

    rows: list[np.ndarray] = []
    cols: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    equalities = 0

    def equal(terms: list[tuple[np.ndarray, np.ndarray]], length: int) -> None:
        nonlocal equalities
        index = equalities + np.arange(length)
        for column, coefficient in terms:
            rows.append(index), cols.append(column)
            vals.append(np.broadcast_to(coefficient, index.shape))
        equalities += length

    samples = np.arange(count)
    equal([(offset + np.arange(size), np.ones(size))], size)  # ξ_0 = 0
    source = np.maximum(samples - delay, 0)  # the command acting at t_i (u_0 before it)
    for a in range(size):  # ξ_{i+1} − Φ̃_i ξ_i − Γ̃_i δu_{i−d} = 0
        terms = [(state(samples + 1, a), np.ones(count))]
        terms += [(state(samples, b), -transition[:, a, b]) for b in range(size)]
        terms += [(command(source, j), -gain[:, a, j]) for j in range(n)]
        equal(terms, count)
    for j in range(n):  # δu_i − δ_i − feedback ξ_i = 0
        terms = [(command(samples, j), np.ones(count)), (delta(samples, j), -np.ones(count))]
        terms += [(state(samples, b), -np.full(count, feedback[j, b])) for b in range(size)]
        equal(terms, count)
    equality = sparse.csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(equalities, variables),
    )
    # -- inequalities, each row divided by its bound: G z <= h ------------------------------
    g_rows: list[np.ndarray] = []
    g_cols: list[np.ndarray] = []
    g_vals: list[np.ndarray] = []
    bounds: list[np.ndarray] = []
    row_count = 0

    def add(terms: list[tuple[np.ndarray, np.ndarray]], bound: np.ndarray, unit: Any) -> None:
        """Rows Σ coefficient · z[column] <= bound, over len(bound) samples, divided by unit."""
        nonlocal row_count
        index = row_count + np.arange(len(bound))
        for column, coefficient in terms:
            g_rows.append(index), g_cols.append(column)
            g_vals.append(np.broadcast_to(coefficient / unit, index.shape))
        bounds.append(bound / unit)
        row_count += len(bound)

    base_u, base_force = base.u, base.force
    effort = limits.effort * scales["effort"] - base.u_allowance
    rate = (limits.torque_rate * scales["torque_rate"] - base.rate_allowance) * dt
    force = limits.contact_force * scales["contact_force"] - base.force_allowance
    _check_room(effort, rate / dt, force, limits)
    # |y + δy| + ε |c + δy| <= L, c the model's change from trial k: four rows, signs (s, t)
    error = MODEL_ERROR if base.anchored else 0.0
    u_change = np.broadcast_to(np.asarray(base.u_change, dtype=float), base_u.shape)
    force_change = np.broadcast_to(np.asarray(base.force_change, dtype=float), base_force.shape)
    signs = [(s, t) for s in (1.0, -1.0) for t in ((1.0, -1.0) if error else (0.0,))]
    every, steps = np.arange(count), np.arange(count - 1)
    for j in range(n):
        for s, t in signs:
            k = s + error * t  # the coefficient of δy
            if np.isfinite(effort[j]):
                bound = effort[j] - s * base_u[:, j] - error * t * u_change[:, j]
                add([(command(every, j), np.full(count, k))], bound, effort[j])
            if np.isfinite(rate[j]):
                add([(command(steps + 1, j), np.full(count - 1, k)),
                     (command(steps, j), np.full(count - 1, -k))],
                    rate[j] - s * np.diff(base_u[:, j]) - error * t * np.diff(u_change[:, j]),
                    rate[j])  # fmt: skip
    touching = np.flatnonzero(np.any(plane_rows != 0, axis=1))
    if np.isfinite(force) and touching.size:  # δF_i = −plane_i · δq_i, δq_i = ξ_i[:n] / K_p
        for t in (1.0, -1.0) if error else (0.0,):
            k = 1.0 + error * t
            terms = [(state(touching, j), -k * plane_rows[touching, j] / scale[j])
                     for j in range(n)]  # fmt: skip
            add(terms, force - base_force[touching] - error * t * force_change[touching], force)
    lower, upper = (np.asarray(b, dtype=float).ravel() for b in step_bounds)
    for sign, bound in ((1.0, upper), (-1.0, -lower)):  # the box on δ, where it is finite
        boxed = np.flatnonzero(np.isfinite(bound))
        if boxed.size:
            add([(boxed, np.full(boxed.size, sign))], bound[boxed],
                np.maximum(np.abs(bound[boxed]), 1e-3))  # fmt: skip
    inequality, h_vector = None, None
    if row_count:
        inequality = sparse.csc_matrix(
            (np.concatenate(g_vals), (np.concatenate(g_rows), np.concatenate(g_cols))),
            shape=(row_count, variables),
        )
        h_vector = np.concatenate(bounds)
    hessian, linear = _cost(cost, lifted, closure, scale, delay, count, size, n, variables,
                            offset)  # fmt: skip
    problem = Problem(hessian, linear, inequality, h_vector, equality, np.zeros(equalities))
    statuses = []
    for solver, settings in SOLVERS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the solver's status is read below
            solution = solve_problem(problem, solver=solver, verbose=False, **settings)
        if solution.found:
            return np.asarray(solution.x[:commands]).reshape(count, n)
        statuses.append(f"{solver}: {solution.extras.get('status', 'not solved')}")
    raise LimitError(
        "the limits cannot be kept: no feedforward change satisfies them in the plan "
        f"({', '.join(map(str, statuses))}; the effort, rate or force limit is below what the "
        "reference itself needs)"
    )


def _check_room(
    effort: np.ndarray, rate: np.ndarray, force: float, limits: ResolvedLimits
) -> None:
    """A limit the rig's noise alone fills leaves the plan nothing: say which."""
    for name, room in (("effort", effort), ("torque_rate", rate)):
        full = np.flatnonzero(room <= 0)
        if full.size:
            joint = limits.joints[int(full[0])]
            raise LimitError(
                f"the {name} limit of {joint} leaves no room: the measured trial's noise alone "
                f"fills it (raise the limit, or quieten the rig's loop)"
            )
    if force <= 0:
        raise LimitError("the contact_force limit leaves no room: the measured force's noise "
                         "alone fills it")  # fmt: skip


def _diagonal_scale(gain: np.ndarray) -> np.ndarray:
    """The positive diagonal of a PD gain (1 where it is not), the states' scale."""
    diagonal = np.abs(np.diag(gain)).astype(float)
    return np.where(diagonal > 0, diagonal, 1.0)


def _cost(
    cost: dict[str, Any], lifted: LiftedLoop, closure: np.ndarray, scale: np.ndarray,
    delay: int, count: int, size: int, n: int, variables: int, offset: int,
) -> tuple[Any, np.ndarray]:  # fmt: skip
    """(P, q) of ½ zᵀ P z + qᵀ z for the projection or the norm-optimal cost (on the scaled
    states; the error δw_i = C̃_i ξ_i + D_i δu_{i−d}, C̃ the open loop's)."""
    import scipy.sparse as sparse

    linear = np.zeros(variables)
    if cost["kind"] == "projection":  # ‖δ − target‖²
        weight = np.zeros(variables)
        weight[: count * n] = 2.0
        target = np.broadcast_to(np.asarray(cost.get("target", 0.0), dtype=float), (count, n))
        linear[: count * n] = -2.0 * target.ravel()
        return sparse.diags(weight).tocsc(), linear
    q_w, r_w, s_w = cost["Q"], cost["R"], np.asarray(cost["S"], dtype=float)
    if s_w.ndim == 0:
        s_w = float(s_w) * np.eye(n)
    w, m = cost["w"], cost["m"]
    d = lifted.feedthrough
    c = (lifted.output[:count] + np.einsum("imj,jb->imb", d, closure)) / scale[None, None, :]
    # per sample i: ‖w_i + C̃_i ξ_i + D_i v_{i−d}‖²_Q (v = δu), ‖δ_i‖²_R + ‖m_i + δ_i‖²_S
    samples = np.arange(count)
    source = np.maximum(samples - delay, 0)  # the command acting at t_i
    entries: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def block(rows_of: Any, cols_of: Any, values: np.ndarray, a_size: int, b_size: int,
              where: np.ndarray) -> None:  # fmt: skip
        for a in range(a_size):
            for b in range(b_size):
                entries.append((rows_of(where, a), cols_of(where, b), 2 * values[:, a, b]))

    def delta(i: np.ndarray, j: int) -> np.ndarray:
        return i * n + j

    def command_of(i: np.ndarray, j: int) -> np.ndarray:  # v_{i−d}
        return count * n + source[i] * n + j

    def state(i: np.ndarray, j: int) -> np.ndarray:
        return offset + i * size + j

    block(delta, delta, np.broadcast_to(r_w + s_w, (count, n, n)), n, n, samples)
    block(state, state, np.einsum("ima,mk,ikb->iab", c, q_w, c), size, size, samples)
    block(command_of, command_of, np.einsum("imn,mk,ikl->inl", d, q_w, d), n, n, samples)
    cross = np.einsum("ima,mk,ikn->ian", c, q_w, d)
    block(state, command_of, cross, size, n, samples)
    block(command_of, state, np.transpose(cross, (0, 2, 1)), n, size, samples)
    hessian = sparse.csc_matrix(
        (np.concatenate([e[2] for e in entries]),
         (np.concatenate([e[0] for e in entries]), np.concatenate([e[1] for e in entries]))),
        shape=(variables, variables),
    )  # fmt: skip
    linear[: count * n] = 2 * (m @ s_w.T).ravel()
    commands = np.zeros((count, n))
    np.add.at(commands, source, np.einsum("imn,mk,ik->in", d, q_w, w))
    linear[count * n : 2 * count * n] = 2 * commands.ravel()
    linear[offset : offset + count * size] = 2 * np.einsum("ima,mk,ik->ia", c, q_w, w).ravel()
    return hessian, linear


def keep_limits(
    loop: NominalLoop,
    limits: ResolvedLimits,
    proposed: np.ndarray,
    applied: np.ndarray | None,
    surface: SurfaceEstimate | None,
    measured: Any | None = None,
    norm_optimal: Any | None = None,
    plan: bool = True,
) -> ConstrainedUpdate:
    """m_{k+1} from the law's ``proposed`` one (module docstring): unchanged where its
    prediction keeps every limit (or, ``plan`` False, in any case: the check alone); else
    planned (the projection, or for a norm-optimal law given as ``norm_optimal`` its own
    constrained problem first) and corrected by rounds of the projection, each linearised along
    the previous round's prediction within a trust region.
    ``applied`` is m_k (None before the first trial), ``measured`` trial k (None before it)."""
    joints = tuple(loop.robot.joint_names)
    dt = float(loop.time[1] - loop.time[0])
    aim = MARGIN if measured is not None else FIRST_MARGIN
    margin = (1.0 + 2.0 * aim) / 3  # the share a prediction must keep
    reference = np.zeros_like(proposed) if applied is None else applied
    if not plan:
        predicted = loop.predict(proposed, surface, measured)
        final = predicted.crossings(limits, joints, proposed - reference)
        return ConstrainedUpdate(proposed, predicted, (), tuple(final), False, 0)
    step = limits.feedforward_step
    clipped = np.clip(proposed, reference - step, reference + step)
    predicted = loop.predict(clipped, surface, measured)
    crossings = predicted.crossings(limits, joints, clipped - reference, margin)
    if not crossings:
        active = ("feedforward_step",) if np.any(clipped != proposed) else ()
        final = predicted.crossings(limits, joints, clipped - reference)
        return ConstrainedUpdate(clipped, predicted, active, tuple(final), False, 0)
    scales = {"effort": aim, "torque_rate": aim, "contact_force": aim}
    following, worst, trust = clipped, _worst(crossings), np.inf
    if norm_optimal is not None and measured is not None:
        planned = _norm_optimal_plan(loop, limits, reference, surface, measured, norm_optimal,
                                     scales, dt)  # fmt: skip
        target = planned  # the law's own constrained optimum, corrected where still crossing
        following, predicted, crossings, worst = _accept(
            loop, limits, joints, reference, surface, measured, margin, planned, following,
            predicted, crossings,
        )  # fmt: skip
    else:
        target = proposed
    rounds = 0
    while crossings and rounds < ROUNDS:
        rounds += 1
        try:
            change = _projection_round(loop, limits, following, target, reference, surface,
                                       measured, scales, dt, trust)  # fmt: skip
        except LimitError:
            if rounds == 1:
                raise
            break  # a later round the solver could not finish: the last plan stands
        candidate = following + change
        predicted_c = loop.predict(candidate, surface, measured)
        crossings_c = predicted_c.crossings(limits, joints, candidate - reference, margin)
        if not crossings_c or _worst(crossings_c) < worst:
            following, predicted, crossings = candidate, predicted_c, crossings_c
            worst = _worst(crossings_c) if crossings_c else 0.0
        else:  # the linearisation did not hold that far: a smaller step
            trust = 0.5 * float(np.abs(change).max())
    if crossings:  # the plan's rounds did not end within the share: a shorter step of it
        for share in BACKOFF:
            candidate = reference + share * (following - reference)
            predicted_c = loop.predict(candidate, surface, measured)
            if not predicted_c.crossings(limits, joints, candidate - reference, margin):
                following, predicted = candidate, predicted_c
                break
    final = predicted.crossings(limits, joints, following - reference)
    active = tuple(sorted({c.limit for c in
                          predicted.crossings(limits, joints, following - reference,
                                              aim * 0.999)} | {"planned"}))  # fmt: skip
    return ConstrainedUpdate(following, predicted, active, tuple(final), True, rounds)


def _worst(crossings: list[Crossing]) -> float:
    """How far the worst crossing is over its bound, as a share of it."""
    return max(c.value / c.bound - 1.0 for c in crossings) if crossings else 0.0


def _accept(loop, limits, joints, reference, surface, measured, margin, candidate, following,
            predicted, crossings):  # fmt: skip
    """The candidate and its prediction where it crosses less than the current plan."""
    predicted_c = loop.predict(candidate, surface, measured)
    crossings_c = predicted_c.crossings(limits, joints, candidate - reference, margin)
    if _worst(crossings_c) <= _worst(crossings):
        return candidate, predicted_c, crossings_c, _worst(crossings_c)
    return following, predicted, crossings, _worst(crossings)


def _projection_round(
    loop: NominalLoop,
    limits: ResolvedLimits,
    following: np.ndarray,
    target: np.ndarray,
    reference: np.ndarray,
    surface: SurfaceEstimate | None,
    measured: Any | None,
    scales: dict[str, float],
    dt: float,
    trust: float,
) -> np.ndarray:
    """One round of the projection: the change δ of ``following`` that brings it closest to
    ``target`` while its linearised prediction keeps the limits, |δ| <= ``trust``."""
    step = limits.feedforward_step
    lifted, _, rows = lifted_along_model(loop, following, surface)
    predicted = loop.predict(following, surface, measured)
    lower = np.maximum(reference - step - following, -trust)
    upper = np.minimum(reference + step - following, trust)
    return solve_constrained(lifted, rows, loop.gains, predicted, limits, (lower, upper),
                             {"kind": "projection", "target": target - following}, dt,
                             scales, loop.delay)  # fmt: skip


def _norm_optimal_plan(
    loop: NominalLoop,
    limits: ResolvedLimits,
    reference: np.ndarray,
    surface: SurfaceEstimate | None,
    measured: Any,
    norm_optimal: Any,
    scales: dict[str, float],
    dt: float,
) -> np.ndarray:
    """The norm-optimal law's constrained update, on its own linearisation along trial k."""
    step = limits.feedforward_step
    lifted = norm_optimal.linearize(measured)
    contact = np.asarray(measured.contact, dtype=bool)
    rows = _plane_rows(loop, measured.q, contact, surface)
    cost = {"kind": "norm_optimal", "Q": norm_optimal.error_weight,
            "R": norm_optimal.change_weight, "S": norm_optimal.size_weight,
            "w": measured.w, "m": measured.m}  # fmt: skip
    bounds = (np.broadcast_to(-step, reference.shape), np.broadcast_to(step, reference.shape))
    base = loop.as_measured(measured, surface)
    change = solve_constrained(lifted, rows, loop.gains, base, limits, bounds, cost, dt, scales,
                               loop.delay)  # fmt: skip
    return reference + change

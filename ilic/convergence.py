"""Beyond eq. 17: will the impedance error fall monotonically from trial to trial?

Eq. 17 guarantees convergence in the α-norm (eq. 35), which allows the sup-norm of
w to grow by orders of magnitude first (design note 2). Here the trial-to-trial map
is linearised along a trajectory, segment by segment:

1. At S sample instants t_s the sampled closed loop — PD of eq. 7 held over a sample,
   the arm, the environment, RK4 exactly as in :func:`ilic.run_trial` — is linearised by
   central finite differences: x_{i+1} ≈ Φ_s x_i + Γ_s m_i, w_i ≈ C_s x_i + D_s m_i with
   x = (q, q̇). This is the discrete-time m → w map H_s(z) = C_s(zI − Φ_s)⁻¹Γ_s + D_s.
2. The update m_{k+1} = m_k + Q[L w_k] (eq. 16, optional zero-phase Q-filter) gives
   δw_{k+1} = (I + H_s Q L_s) δw_k with H_s = ∂w/∂m (at high frequency H_s → −(M_m + M_E)
   J R⁻¹, the matrix of eq. 17), so at each frequency ω the error is multiplied per trial
   by ρ_s(ω) = ‖I + H_s(e^{jωΔt}) Q(ω) L_s‖₂ (spectral norm).

The error falls monotonically (to this frozen-time approximation) when ρ_s(ω) < 1 at
every segment and frequency up to Nyquist; max ρ is the predicted worst per-trial
factor, and the frequencies with ρ ≥ 1 are the band responsible. Why frozen-time
frequency responses rather than the lifted N×N map: the lifted matrix of a 3600-sample,
7-joint trial has 6·10⁸ entries, whereas the robot's dynamics change slowly compared
with the loop's bandwidth, so per-segment responses capture the same sign changes of
H that drive growth (design note 2), at the cost of ignoring the finite horizon.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import signal

from ilic import _validation as check
from ilic.errors import InputError
from ilic.learning import LearningLaw
from ilic.records import TrialRecord
from ilic.setup import Setup
from ilic.simulator import ArmInContact


@dataclass(frozen=True)
class Linearization:
    """The sampled closed loop linearised at S instants (see the module docstring)."""

    index: np.ndarray  # (S,) sample indices
    time: np.ndarray  # (S,) [s]
    q: np.ndarray  # (S, n) linearisation points
    contact: np.ndarray  # (S,) in contact there
    state: np.ndarray  # Φ (S, 2n, 2n)
    input: np.ndarray  # Γ (S, 2n, n)
    output: np.ndarray  # C (S, m, 2n)
    feedthrough: np.ndarray  # D (S, m, n)
    dt: float  # sample period [s]

    def frequency_response(self, frequencies_hz: np.ndarray) -> np.ndarray:
        """H_s(e^{jωΔt}) = ∂w/∂m for every segment and frequency, shape (S, F, m, n)."""
        z = np.exp(2j * np.pi * np.asarray(frequencies_hz) * self.dt)
        size = self.state.shape[1]
        eye = np.eye(size)
        # (S, F, 2n, 2n) resolvent solves against Γ
        systems = z[None, :, None, None] * eye - self.state[:, None]
        inputs = np.broadcast_to(self.input[:, None], systems.shape[:2] + self.input.shape[1:])
        transfer = np.linalg.solve(systems, inputs)
        return np.einsum("smk,sfkn->sfmn", self.output, transfer) + self.feedthrough[:, None]


class _SampledLoop:
    """One sample of the closed loop as a function of (q, q̇, m): next state and w."""

    def __init__(self, setup: Setup) -> None:
        self.setup = setup
        self.arm = ArmInContact(setup)
        self.joint = setup.joint_samples
        self.task = setup.task_samples
        self.h = setup.settings.dt / setup.settings.substeps

    def torque(self, i: int, q: np.ndarray, v: np.ndarray, m: np.ndarray) -> np.ndarray:
        gains = self.setup.gains
        return (
            gains.damping @ (self.joint.velocity[i] - v)
            + gains.stiffness @ (self.joint.position[i] - q)
            + m
        )

    def step(self, i: int, q: np.ndarray, v: np.ndarray, m: np.ndarray):
        """((q, q̇) at t_{i+1}, w_i, contact at t_i)."""
        t = float(self.setup.settings.time[i])
        torque = self.torque(i, q, v, m)
        qdd, x, xd, xdd, force, contact = self.arm.acceleration(q, v, torque, t)
        q_next, v_next = self.arm.hold(q, v, torque, t, qdd, self.h, self.setup.settings.substeps)
        ref = self.task
        w = self.setup.impedance.error(
            x[None], xd[None], xdd[None], force[None],
            ref.position[i : i + 1], ref.velocity[i : i + 1], ref.acceleration[i : i + 1],
            form=self.setup.error_form,
            desired_force=None if self.setup.desired_force is None
            else self.setup.desired_force[i : i + 1],
        )[0]  # fmt: skip
        return np.concatenate([q_next, v_next]), w, contact


def nominal_feedforward(setup: Setup) -> np.ndarray:
    """m that makes the reference an exact motion of the arm: M q̈_d + V − JᵀF(X_d)
    (the environment evaluated on the reference), used as the linearisation input."""
    robot, task, env = setup.robot, setup.task, setup.environment
    joint, ref = setup.joint_samples, setup.task_samples
    out = np.empty_like(joint.position)
    for i, t in enumerate(setup.settings.time):
        q, v, a = joint.position[i], joint.velocity[i], joint.acceleration[i]
        tau = robot.inverse_dynamics(q, v, a)
        force = env.force(ref.position[i], ref.velocity[i], float(t))
        inertia = env.inertia(ref.position[i], float(t))
        if inertia is not None:
            force = force - inertia @ ref.acceleration[i]
        out[i] = tau - task.jacobian(q).T @ force
    return out


def linearize(
    setup: Setup,
    record: TrialRecord | None = None,
    *,
    segments: int = 48,
    eps: float = 1e-6,
) -> Linearization:
    """Linearise the sampled loop at ``segments`` instants along the reference (with
    :func:`nominal_feedforward`) or along a recorded trial's states and feedforward."""
    settings = setup.settings
    check.positive(eps, "eps")
    if not isinstance(segments, int) or not 1 <= segments <= settings.samples - 1:
        raise InputError(
            f"segments must be an integer in 1..{settings.samples - 1}, got {segments!r}"
        )
    if record is None:
        q_all, v_all = setup.joint_samples.position, setup.joint_samples.velocity
        m_all = nominal_feedforward(setup)
    else:
        if record.samples != settings.samples or record.q.shape[1] != setup.robot.nv:
            raise InputError(
                f"record has {record.samples} samples of {record.q.shape[1]} joints, the setup "
                f"expects {settings.samples} of {setup.robot.nv}"
            )
        q_all, v_all, m_all = record.q, record.v, record.m
    n, m_dim = setup.robot.nv, setup.task.dim
    index = np.linspace(0, settings.samples - 2, segments).round().astype(int)
    loop = _SampledLoop(setup)
    phi = np.empty((segments, 2 * n, 2 * n))
    gamma = np.empty((segments, 2 * n, n))
    c_out = np.empty((segments, m_dim, 2 * n))
    d_out = np.empty((segments, m_dim, n))
    contact = np.zeros(segments, dtype=bool)
    for s, i in enumerate(index):
        x0 = np.concatenate([q_all[i], v_all[i]])
        m0 = m_all[i]
        contact[s] = loop.step(i, q_all[i], v_all[i], m0)[2]
        scale_x = eps * np.maximum(1.0, np.abs(x0))
        scale_m = eps * np.maximum(1.0, np.abs(m0))
        for j in range(2 * n):
            dx = np.zeros(2 * n)
            dx[j] = scale_x[j]
            plus = loop.step(i, *np.split(x0 + dx, 2), m0)
            minus = loop.step(i, *np.split(x0 - dx, 2), m0)
            phi[s, :, j] = (plus[0] - minus[0]) / (2 * dx[j])
            c_out[s, :, j] = (plus[1] - minus[1]) / (2 * dx[j])
        for j in range(n):
            dm = np.zeros(n)
            dm[j] = scale_m[j]
            plus = loop.step(i, q_all[i], v_all[i], m0 + dm)
            minus = loop.step(i, q_all[i], v_all[i], m0 - dm)
            gamma[s, :, j] = (plus[0] - minus[0]) / (2 * dm[j])
            d_out[s, :, j] = (plus[1] - minus[1]) / (2 * dm[j])
    return Linearization(
        index, settings.time[index], q_all[index].copy(), contact,
        phi, gamma, c_out, d_out, settings.dt,
    )  # fmt: skip


def q_filter_gain(law: LearningLaw, joints: int, frequencies_hz: np.ndarray, fs: float):
    """|Q(ω)|² per joint (zero-phase: forwards and backwards), shape (F, n); 1 without Q."""
    gain = np.ones((len(frequencies_hz), joints))
    if law.q_filter is None:
        return gain
    for j, cutoff in enumerate(law.q_filter.cutoffs(joints)):
        if cutoff is None:
            continue
        if cutoff >= fs / 2:
            raise InputError(
                f"cutoff_hz must be below the Nyquist frequency {fs / 2:g} Hz, got {cutoff}"
            )
        sos = signal.butter(law.q_filter.order, cutoff, fs=fs, output="sos")
        _, response = signal.sosfreqz(sos, worN=np.asarray(frequencies_hz), fs=fs)
        gain[:, j] = np.abs(response) ** 2
    return gain


@dataclass(frozen=True)
class MonotonicityReport:
    """ρ_s(ω) = ‖I + H_s Q L_s‖₂ per segment and frequency, and its verdict."""

    frequencies_hz: np.ndarray  # (F,)
    time: np.ndarray  # (S,) [s]
    contact: np.ndarray  # (S,)
    factor: np.ndarray  # (S, F) per-trial factor

    @property
    def worst(self) -> tuple[int, int]:
        """(segment, frequency) indices of the largest factor."""
        s, f = np.unravel_index(int(np.argmax(self.factor)), self.factor.shape)
        return int(s), int(f)

    @property
    def worst_factor(self) -> float:
        """The predicted worst per-trial growth (> 1) or slowest decay (< 1) factor."""
        return float(self.factor.max())

    @property
    def worst_time(self) -> float:
        return float(self.time[self.worst[0]])

    @property
    def worst_frequency_hz(self) -> float:
        return float(self.frequencies_hz[self.worst[1]])

    #: Factors up to 1 + tolerance count as "no growth" (frequencies a Q-filter stops
    #: have a factor of exactly 1 up to rounding).
    tolerance: float = 1e-6

    @property
    def holds(self) -> bool:
        """No growth predicted: every factor ≤ 1 (+ tolerance)."""
        return self.worst_factor <= 1.0 + self.tolerance

    def bad_band_hz(self) -> tuple[float, float] | None:
        """(lowest, highest) frequency [Hz] where some segment has a factor > 1 + tolerance."""
        bad = np.flatnonzero((self.factor > 1.0 + self.tolerance).any(axis=0))
        if bad.size == 0:
            return None
        return float(self.frequencies_hz[bad[0]]), float(self.frequencies_hz[bad[-1]])

    def factor_at(self, frequency_hz: float) -> np.ndarray:
        """Per-segment factor at the grid frequency nearest ``frequency_hz``."""
        return self.factor[:, int(np.argmin(np.abs(self.frequencies_hz - frequency_hz)))]


def default_frequencies(setup: Setup, count: int = 240) -> np.ndarray:
    """Log-spaced from one cycle per trial to just below Nyquist [Hz]."""
    settings = setup.settings
    return np.geomspace(1.0 / settings.duration, 0.499 * settings.sampling_rate, count)


def monotonic_convergence(
    setup: Setup,
    law: LearningLaw,
    record: TrialRecord | None = None,
    *,
    segments: int = 48,
    frequencies_hz: ArrayLike | None = None,
    linearization: Linearization | None = None,
) -> MonotonicityReport:
    """Predict whether eq. 16 (with its Q-filter) makes w fall monotonically."""
    lin = linearization or linearize(setup, record, segments=segments)
    freqs = default_frequencies(setup) if frequencies_hz is None else np.asarray(frequencies_hz)
    n, m_dim = setup.robot.nv, setup.task.dim
    response = lin.frequency_response(freqs)  # (S, F, m, n)
    q_gain = q_filter_gain(law, n, freqs, setup.settings.sampling_rate)  # (F, n)
    gains = np.stack([law.gain_at(q, n, m_dim) for q in lin.q])  # (S, n, m)
    loop = np.einsum("sfmn,fn,snk->sfmk", response, q_gain, gains)
    factor = np.linalg.norm(np.eye(m_dim) + loop, ord=2, axis=(-2, -1))
    return MonotonicityReport(freqs, lin.time, lin.contact, factor)

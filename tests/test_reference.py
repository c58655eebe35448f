"""Tests of ilic.reference against independent truths (eq. 61 written out, calculus)."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import Any

import numpy as np
import pytest

from ilic.errors import InputError, TrajectoryError
from ilic.reference import (
    PiecewiseQuintic,
    QuinticBlend,
    SampledTrajectory,
    Trajectory,
    check_covers,
    paper_reference,
)

# ------------------------------------------------------------------ independent truths


def eq61(t: np.ndarray, fs: float) -> np.ndarray:
    """Eq. 61 of Wang & Cheah typed in from the paper, columns [z_1d, theta_2d, theta_3d].

    The second z_1d segment is shifted by 1500/f_s: as printed (f_s t/1500) it would jump
    from -0.045 to 0 at 1500/f_s; see test_printed_second_z_segment_is_discontinuous.
    """
    t = np.asarray(t, dtype=float)

    def p1500(tt: np.ndarray) -> np.ndarray:
        return (
            6 * fs**5 / 1500**5 * tt**5
            - 15 * fs**4 / 1500**4 * tt**4
            + 10 * fs**3 / 1500**3 * tt**3
        )

    def p3000(tt: np.ndarray) -> np.ndarray:
        return (
            6 * fs**5 / 3000**5 * tt**5
            - 15 * fs**4 / 3000**4 * tt**4
            + 10 * fs**3 / 3000**3 * tt**3
        )

    z = np.where(
        t < 1500 / fs,
        -0.045 * p1500(t),
        np.where(t < 3000 / fs, -0.045 + 0.045 * p1500(t - 1500 / fs), 0.0),
    )
    th2 = np.where(t < 3000 / fs, 2.017 + 0.6 * p3000(t), 2.617)
    th3 = np.where(t < 3000 / fs, 1.885 - 0.5 * p3000(t), 1.385)
    return np.column_stack([z, th2, th3])


def raises_exactly(exc: type[Exception], message: str) -> AbstractContextManager[Any]:
    """pytest.raises that requires the whole message, not just a match inside it."""
    return pytest.raises(exc, match=f"^{re.escape(message)}$")


# An irregular multi-waypoint trajectory: short and long segments, a waypoint after 0,
# one before the end, and a constant (single-waypoint) coordinate.
CUSTOM_WAYPOINTS = [
    [(0.0, 0.0), (0.5, 2.0), (0.7, -1.0), (2.0, -1.0), (3.1, 0.25)],
    [(0.3, 1.0), (1.9, -0.5)],
    [(1.0, 4.0)],
]
CUSTOM_DURATION = 4.0


def custom() -> PiecewiseQuintic:
    return PiecewiseQuintic.from_waypoints(CUSTOM_WAYPOINTS, CUSTOM_DURATION)


def sampled_sin() -> SampledTrajectory:
    t = np.linspace(0.0, 2 * np.pi, 201)
    return SampledTrajectory(time=t, position=np.column_stack([np.sin(t), np.cos(2 * t)]))


def waypoint_times(traj: PiecewiseQuintic) -> np.ndarray:
    return np.unique(np.concatenate(traj.times))


# ------------------------------------------------------------------------ eq. 61


@pytest.mark.parametrize("fs", [244.0, 100.0, 1000.0])
def test_paper_reference_equals_eq61_at_every_sample_and_between(fs: float) -> None:
    ref = paper_reference(fs)
    rng = np.random.default_rng(61)
    t = np.concatenate([np.arange(3601) / fs, rng.uniform(0.0, 3600 / fs, 5000)])
    pos, _, _ = ref.evaluate(t)
    np.testing.assert_allclose(pos, eq61(t, fs), rtol=1e-12, atol=1e-14)


def test_paper_reference_shape_duration_and_landmarks() -> None:
    ref = paper_reference()
    assert ref.dim == 3
    assert ref.duration == 3600 / 244
    assert isinstance(ref, Trajectory)
    pos, vel, acc = ref.evaluate([0.0, 1500 / 244, 3000 / 244, 3600 / 244])
    np.testing.assert_array_equal(
        pos, [[0.0, 2.017, 1.885], [-0.045, 2.317, 1.635], [0.0, 2.617, 1.385], [0.0, 2.617, 1.385]]
    )
    # rest at both ends and where z_1d turns around; theta mid-blend at 1500/f_s
    np.testing.assert_array_equal(vel[[0, 2, 3]], 0.0)
    np.testing.assert_array_equal(acc[[0, 2, 3]], 0.0)
    assert vel[1, 0] == 0.0 and acc[1, 0] == 0.0
    # peak speed of a quintic blend is 15/8 * distance / time, at mid-blend
    np.testing.assert_allclose(
        vel[1, 1:], [15 / 8 * 0.6 / (3000 / 244), -15 / 8 * 0.5 / (3000 / 244)]
    )


def test_paper_reference_default_sampling_rate_is_244_hz() -> None:
    t = np.linspace(0.0, 3600 / 244, 777)
    np.testing.assert_array_equal(
        paper_reference().evaluate(t)[0], paper_reference(244).evaluate(t)[0]
    )


def test_printed_second_z_segment_is_discontinuous() -> None:
    """Why eq61() shifts the return blend: the printed formula jumps at t = 1500/f_s."""
    fs = 244.0
    t_half = 1500 / fs
    just_before = -0.045 * (6 * 1.0**5 - 15 * 1.0**4 + 10 * 1.0**3)  # first segment at tau -> 1
    printed_at_half = -0.045 + 0.045 * (
        6 * fs**5 / 1500**5 * t_half**5
        - 15 * fs**4 / 1500**4 * t_half**4
        + 10 * fs**3 / 1500**3 * t_half**3
    )
    assert just_before == pytest.approx(-0.045)
    assert printed_at_half == pytest.approx(0.0, abs=1e-15)  # a 45 mm jump in one sample
    z = paper_reference(fs).evaluate([t_half - 1e-9, t_half, t_half + 1e-9])[0][:, 0]
    np.testing.assert_allclose(z, -0.045, atol=1e-12)


# ------------------------------------------------------- derivatives: finite differences


def _fd_times(traj: Trajectory, h: float, kinks: np.ndarray) -> np.ndarray:
    """Times in [2h, duration - 2h], at least 3h away from the points in ``kinks``."""
    t = np.linspace(2 * h, traj.duration - 2 * h, 4001) + 1e-4 * np.sqrt(2)
    t = t[t < traj.duration - 2 * h]
    if kinks.size:
        t = t[np.min(np.abs(t[:, None] - kinks[None, :]), axis=1) > 3 * h]
    return t


@pytest.mark.parametrize(
    "make",
    [paper_reference, custom, sampled_sin],
    ids=["paper", "custom", "sampled"],
)
def test_velocity_and_acceleration_match_central_differences(
    make: Callable[[], Trajectory],
) -> None:
    traj = make()
    h = 1e-5
    # jerk jumps at waypoints (acceleration is only C0 there); keep the stencil off them
    kinks = waypoint_times(traj) if isinstance(traj, PiecewiseQuintic) else np.array([])
    t = _fd_times(traj, h, kinks)
    pos, vel, acc = traj.evaluate(t)
    pos_p, vel_p, _ = traj.evaluate(t + h)
    pos_m, vel_m, _ = traj.evaluate(t - h)
    fd_vel = (pos_p - pos_m) / (2 * h)
    fd_acc = (vel_p - vel_m) / (2 * h)
    vel_scale = max(1.0, float(np.abs(vel).max()))
    acc_scale = max(1.0, float(np.abs(acc).max()))
    np.testing.assert_allclose(vel, fd_vel, rtol=0, atol=1e-7 * vel_scale)
    np.testing.assert_allclose(acc, fd_acc, rtol=0, atol=1e-7 * acc_scale)
    assert np.abs(acc).max() > 0  # not trivially zero


def test_paper_reference_velocity_matches_differences_of_eq61() -> None:
    """Velocity and acceleration against central differences of the typed-in eq. 61."""
    # velocity, h = 1e-5 s: truncation h^2/6 * |jerk| ~ 3e-13, rounding eps |x| / h ~ 3e-11;
    # acceleration (2nd difference), h = 1e-3 s: truncation h^2/12 * |snap| ~ 1e-9, rounding
    # 4 eps |x| / h^2 ~ 1e-9. Stencils stay clear of the waypoints, where the jerk jumps.
    fs, h_v, h_a = 244.0, 1e-5, 1e-3
    ref = paper_reference(fs)
    t = _fd_times(ref, h_a, np.array([0.0, 1500 / fs, 3000 / fs]))
    _, vel, acc = ref.evaluate(t)
    fd_vel = (eq61(t + h_v, fs) - eq61(t - h_v, fs)) / (2 * h_v)
    fd_acc = (eq61(t + h_a, fs) - 2 * eq61(t, fs) + eq61(t - h_a, fs)) / h_a**2
    np.testing.assert_allclose(vel, fd_vel, rtol=0, atol=1e-9)  # peak |v| 0.09 rad/s
    np.testing.assert_allclose(acc, fd_acc, rtol=0, atol=1e-8)  # peak |a| 0.023 rad/s^2


# --------------------------------------------------------------- continuity, waypoints


@pytest.mark.parametrize("make", [paper_reference, custom], ids=["paper", "custom"])
def test_position_velocity_acceleration_continuous_at_waypoints(
    make: Callable[[], PiecewiseQuintic],
) -> None:
    """Across each waypoint w, x, v and a change by at most (max next derivative) * 2 d.

    The steepest blend here is 3 units in 0.2 s (custom, 0.5 -> 0.7 s): |v| <= 15/8 * 3/0.2,
    |a| <= 10/sqrt(3) * 3/0.2^2, |jerk| <= 60 * 3/0.2^3, so over 2 d = 2e-9 s the jumps are
    below 6e-8, 9e-7 and 5e-5; a discontinuity would be of the size of the blend itself.
    """
    traj = make()
    d = 1e-9
    w = waypoint_times(traj)
    w = w[(w > 0) & (w < traj.duration)]
    assert w.size >= 2
    left, mid, right = traj.evaluate(w - d), traj.evaluate(w), traj.evaluate(w + d)
    bounds = (1e-7, 1e-6, 1e-4)  # position, velocity, acceleration
    for lo, at, hi, bound in zip(left, mid, right, bounds, strict=True):
        np.testing.assert_allclose(lo, at, rtol=0, atol=bound)
        np.testing.assert_allclose(hi, at, rtol=0, atol=bound)


def test_custom_waypoints_are_hit_at_rest_and_constant_outside() -> None:
    traj = custom()
    for j, wps in enumerate(CUSTOM_WAYPOINTS):
        times = np.array([tw for tw, _ in wps])
        pos, vel, acc = traj.evaluate(times)
        np.testing.assert_array_equal(pos[:, j], [xw for _, xw in wps])
        np.testing.assert_array_equal(vel[:, j], 0.0)
        np.testing.assert_array_equal(acc[:, j], 0.0)
    # coordinate 1 is constant 1.0 before its first waypoint (0.3 s) and -0.5 after 1.9 s
    pos, vel, acc = traj.evaluate([0.0, 0.29, 1.95, 4.0])
    np.testing.assert_array_equal(pos[:, 1], [1.0, 1.0, -0.5, -0.5])
    np.testing.assert_array_equal(vel[:, 1], 0.0)
    np.testing.assert_array_equal(acc[:, 1], 0.0)
    # coordinate 2 (one waypoint) is constant everywhere; coordinate 0 holds 0.25 after 3.1 s
    pos, vel, _ = traj.evaluate(np.linspace(0.0, 4.0, 9))
    np.testing.assert_array_equal(pos[:, 2], 4.0)
    np.testing.assert_array_equal(vel[:, 2], 0.0)
    np.testing.assert_array_equal(pos[-2:, 0], 0.25)


def test_custom_segment_is_the_quintic_formula() -> None:
    """Between waypoints 0.7 s (-1.0) and 2.0 s (-1.0) it is flat; 2.0 -> 3.1 s is a blend."""
    traj = custom()
    t = np.linspace(2.0, 3.1, 57)
    tau = (t - 2.0) / 1.1
    expected = -1.0 + 1.25 * (6 * tau**5 - 15 * tau**4 + 10 * tau**3)
    np.testing.assert_allclose(traj.evaluate(t)[0][:, 0], expected, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(traj.evaluate(np.linspace(0.7, 2.0, 11))[0][:, 0], -1.0)


def test_evaluate_is_vectorised_and_consistent_with_scalar_calls() -> None:
    traj = custom()
    t = np.linspace(0.0, CUSTOM_DURATION, 50)
    pos, vel, acc = traj.evaluate(t)
    assert pos.shape == vel.shape == acc.shape == (50, 3)
    for k in (0, 7, 31, 49):
        p1, v1, a1 = traj.evaluate(t[k])
        assert p1.shape == (1, 3)
        np.testing.assert_array_equal(p1[0], pos[k])
        np.testing.assert_array_equal(v1[0], vel[k])
        np.testing.assert_array_equal(a1[0], acc[k])
    empty = traj.evaluate(np.array([]))
    assert all(a.shape == (0, 3) for a in empty)
    big = traj.evaluate(np.linspace(0.0, CUSTOM_DURATION, 200_001))
    assert big[0].shape == (200_001, 3)


def test_evaluate_accepts_rounded_end_time_and_rejects_times_outside() -> None:
    ref = paper_reference()
    t_end = 3600 * (1 / 244)  # k * dt, one ulp away from 3600 / 244
    pos, _, _ = ref.evaluate([t_end, 3600 / 244 * (1 + 1e-12)])
    np.testing.assert_array_equal(pos, [[0.0, 2.617, 1.385]] * 2)
    with raises_exactly(
        TrajectoryError, "t = 15 s is outside the trajectory's time range [0, 14.7541] s"
    ):
        ref.evaluate([0.0, 15.0, 16.0])
    with raises_exactly(
        TrajectoryError, "t = -0.1 s is outside the trajectory's time range [0, 14.7541] s"
    ):
        ref.evaluate(-0.1)


# ----------------------------------------------------------------------- QuinticBlend


def test_quintic_blend_formula_and_extremes() -> None:
    blend = QuinticBlend(t0=1.0, t1=3.0, x0=0.5, x1=-1.5)
    t = np.linspace(1.0, 3.0, 101)
    tau = (t - 1.0) / 2.0
    x, v, a = blend.evaluate(t)
    np.testing.assert_allclose(x, 0.5 - 2.0 * (6 * tau**5 - 15 * tau**4 + 10 * tau**3), atol=1e-15)
    assert x[0] == 0.5 and x[-1] == -1.5
    # peak speed 15/8 dx/dt at mid-blend; peak |acceleration| 10/sqrt(3) dx/dt^2
    assert v[50] == pytest.approx(15 / 8 * -2.0 / 2.0)
    tau_star = (3 - np.sqrt(3)) / 6
    a_star = blend.evaluate(1.0 + 2.0 * tau_star)[2][0]
    assert a_star == pytest.approx(10 / np.sqrt(3) * -2.0 / 4.0)
    assert np.abs(a).max() <= abs(a_star) + 1e-12
    xo, vo, ao = blend.evaluate([-5.0, 0.999, 3.001, 10.0])
    np.testing.assert_array_equal(xo, [0.5, 0.5, -1.5, -1.5])
    np.testing.assert_array_equal(vo, 0.0)
    np.testing.assert_array_equal(ao, 0.0)


def test_quintic_blend_is_frozen_and_converts() -> None:
    blend = QuinticBlend(t0=np.float32(0), t1=2, x0=np.array(1.0), x1=3)
    assert blend == QuinticBlend(0.0, 2.0, 1.0, 3.0)
    assert all(type(getattr(blend, f)) is float for f in ("t0", "t1", "x0", "x1"))
    with pytest.raises(dataclasses.FrozenInstanceError):
        blend.t0 = 1.0  # type: ignore[misc]


# ------------------------------------------------------------------- SampledTrajectory


def test_sampled_sin_recovers_velocity_and_acceleration() -> None:
    """201 samples of sin t and cos 2t on [0, 2 pi] (h = pi/100): the quintic spline gives
    position to 2e-9, velocity to 1e-6 and acceleration to 1e-4 everywhere (worst at the ends),
    and to 1e-9 / 1e-7 away from the ends."""
    traj = sampled_sin()
    tq = np.linspace(0.0, 2 * np.pi, 5001)
    pos, vel, acc = traj.evaluate(tq)
    true_pos = np.column_stack([np.sin(tq), np.cos(2 * tq)])
    true_vel = np.column_stack([np.cos(tq), -2 * np.sin(2 * tq)])
    true_acc = np.column_stack([-np.sin(tq), -4 * np.cos(2 * tq)])
    np.testing.assert_allclose(pos, true_pos, rtol=0, atol=2e-9)
    np.testing.assert_allclose(vel, true_vel, rtol=0, atol=1e-6)
    np.testing.assert_allclose(acc, true_acc, rtol=0, atol=1e-4)
    inner = (tq > 0.5) & (tq < 2 * np.pi - 0.5)
    np.testing.assert_allclose(vel[inner], true_vel[inner], rtol=0, atol=1e-9)
    np.testing.assert_allclose(acc[inner], true_acc[inner], rtol=0, atol=1e-7)


def test_sampled_derivative_errors_converge_at_spline_order() -> None:
    """Halving h divides the velocity error by ~2^5 and the acceleration error by ~2^4."""
    tq = np.linspace(0.0, 2 * np.pi, 3001)
    errors = []
    for n in (101, 201):
        t = np.linspace(0.0, 2 * np.pi, n)
        _, vel, acc = SampledTrajectory(t, np.sin(t)[:, None]).evaluate(tq)
        errors.append((np.abs(vel[:, 0] - np.cos(tq)).max(), np.abs(acc[:, 0] + np.sin(tq)).max()))
    (v1, a1), (v2, a2) = errors
    assert v1 / v2 > 16  # order 5: expected 32
    assert a1 / a2 > 8  # order 4: expected 16


def test_sampled_interpolates_samples_and_reports_range() -> None:
    traj = sampled_sin()
    pos, _, _ = traj.evaluate(traj.time)
    np.testing.assert_allclose(pos, traj.position, rtol=0, atol=1e-13)
    assert traj.dim == 2
    assert traj.duration == 2 * np.pi
    assert traj.velocity is None and traj.acceleration is None
    assert isinstance(traj, Trajectory)


def test_sampled_uses_given_velocity_and_acceleration() -> None:
    t = np.linspace(0.0, 1.0, 11)
    x = t[:, None] ** 2
    fake_v = np.full_like(x, 7.0)  # deliberately not dx/dt: it must be used as given
    traj = SampledTrajectory(t, x, velocity=fake_v)
    tq = np.linspace(0.0, 1.0, 23)
    _, vel, acc = traj.evaluate(tq)
    np.testing.assert_allclose(vel, 7.0, atol=1e-12)
    np.testing.assert_allclose(acc, 0.0, atol=1e-9)  # derivative of the velocity spline
    given_a = np.column_stack([np.sin(t)])
    traj = SampledTrajectory(t, x, acceleration=given_a)
    _, vel, acc = traj.evaluate(t)
    np.testing.assert_allclose(vel[:, 0], 2 * t, atol=1e-12)  # exact for a polynomial of degree 2
    np.testing.assert_allclose(acc, given_a, atol=1e-13)


def test_sampled_rejects_times_outside_samples() -> None:
    traj = SampledTrajectory(np.linspace(1.0, 2.0, 6), np.zeros((6, 1)))
    with raises_exactly(TrajectoryError, "t = 0.5 s is outside the sampled time range [1, 2] s"):
        traj.evaluate([1.5, 0.5])
    with raises_exactly(TrajectoryError, "t = 2.01 s is outside the sampled time range [1, 2] s"):
        traj.evaluate(2.01)
    assert traj.evaluate(2.0 * (1 + 1e-12))[0].shape == (1, 1)  # rounding is clamped


def test_sampled_copies_and_freezes_inputs() -> None:
    t = np.linspace(0.0, 1.0, 8)
    x = np.column_stack([t, -t])
    traj = SampledTrajectory(t, x)
    x[0, 0] = 99.0  # the caller's array stays writable and does not leak in
    assert traj.position[0, 0] == 0.0
    assert not traj.position.flags.writeable and not traj.time.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        traj.time = t  # type: ignore[misc]
    ref = paper_reference()
    assert not ref.times[0].flags.writeable and not ref.values[2].flags.writeable


def test_sampled_paper_reference_at_fs_matches_exact_reference() -> None:
    """The paper's reference sampled at 244 Hz and re-splined stays within 1e-11 m or rad in
    position, 1e-8 /s in velocity (peak 0.09) and 1e-5 /s^2 in acceleration (peaks 0.007 to
    0.023; worst next to the waypoints, where the jerk jumps)."""
    ref = paper_reference()
    t = np.arange(3601) / 244
    pos, vel, acc = ref.evaluate(t)
    traj = SampledTrajectory(t, pos)
    tq = np.linspace(0.0, ref.duration, 10007)
    p_exact, v_exact, a_exact = ref.evaluate(tq)
    p, v, a = traj.evaluate(tq)
    np.testing.assert_allclose(p, p_exact, rtol=0, atol=1e-11)
    np.testing.assert_allclose(v, v_exact, rtol=0, atol=1e-8)
    np.testing.assert_allclose(a, a_exact, rtol=0, atol=1e-5)


# ----------------------------------------------------------------------- check_covers


def test_check_covers() -> None:
    ref = paper_reference()
    check_covers(ref, ref.duration)
    check_covers(ref, 3600 * (1 / 244))  # rounding of k * dt is not "shorter"
    check_covers(ref, 1.0)
    with raises_exactly(TrajectoryError, "reference lasts 14.75 s but the trial lasts 20 s"):
        check_covers(ref, 20.0)
    with raises_exactly(TrajectoryError, "X_d lasts 6.283 s but the trial lasts 7 s"):
        check_covers(sampled_sin(), 7, name="X_d")
    with raises_exactly(InputError, "duration must be > 0 s, got -1.0"):
        check_covers(ref, -1.0)


# ------------------------------------------------------------------------ bad inputs


@pytest.mark.parametrize(
    ("rate", "message"),
    [
        (-1.0, "sampling_rate must be > 0 Hz, got -1.0"),
        (0, "sampling_rate must be > 0 Hz, got 0.0"),
        (float("nan"), "sampling_rate must be finite, got nan at sampling_rate"),
        (float("inf"), "sampling_rate must be finite, got inf at sampling_rate"),
        ("fast", "sampling_rate must be numeric, got 'fast'"),
        ([244.0, 100.0], "sampling_rate must be a scalar [Hz], got shape (2,)"),
    ],
)
def test_paper_reference_rejects_bad_sampling_rate(rate: object, message: str) -> None:
    with raises_exactly(InputError, message):
        paper_reference(rate)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("waypoints", "duration", "message"),
    [
        (
            [[(0, 0), (1, 1), (1, 2)]],
            2,
            "times[0] must be strictly increasing, but times[0][2] = 1 <= times[0][1] = 1",
        ),
        (
            [[(0, 0)], [(1, 1), (0.5, 2)]],
            2,
            "times[1] must be strictly increasing, but times[1][1] = 0.5 <= times[1][0] = 1",
        ),
        ([[(0, 0), (3, 1)]], 2, "times[0] must lie in [0, duration = 2] s, got 3"),
        ([[(-1, 0), (1, 1)]], 2, "times[0] must lie in [0, duration = 2] s, got -1"),
        ([[(0, 0), (1, 1)]], 0, "duration must be > 0 s, got 0.0"),
        ([[(0, 0), (1, 1)]], -2.5, "duration must be > 0 s, got -2.5"),
        ([[(0, 0), (1, float("nan"))]], 2, "values[0] must be finite, got nan at values[0][1]"),
        ([[(0, 0), (float("inf"), 1)]], 2, "times[0] must be finite, got inf at times[0][1]"),
        (
            [[(0, 1, 2)]],
            2,
            "waypoints[0] must be a non-empty sequence of (time, value) pairs, got shape (1, 3)",
        ),
        (
            [[]],
            2,
            "waypoints[0] must be a non-empty sequence of (time, value) pairs, got shape (0,)",
        ),
        ([], 2, "times must hold at least one coordinate, got 0"),
    ],
)
def test_piecewise_quintic_rejects_bad_waypoints(
    waypoints: list[list[tuple[float, ...]]], duration: float, message: str
) -> None:
    with raises_exactly(InputError, message):
        PiecewiseQuintic.from_waypoints(waypoints, duration)


def test_piecewise_quintic_rejects_mismatched_arrays() -> None:
    with raises_exactly(InputError, "values[0] must have shape (2,) like times[0], got (3,)"):
        PiecewiseQuintic(
            times=(np.array([0.0, 1.0]),), values=(np.array([0.0, 1.0, 2.0]),), duration=2.0
        )
    with raises_exactly(
        InputError, "values must hold one array per coordinate (2, like times), got 1"
    ):
        PiecewiseQuintic(
            times=(np.array([0.0]), np.array([1.0])), values=(np.array([0.0]),), duration=2.0
        )
    with raises_exactly(InputError, "times[0] must be a 1-D array, got shape (2, 1)"):
        PiecewiseQuintic(
            times=(np.array([[0.0], [1.0]]),), values=(np.array([0.0, 1.0]),), duration=2.0
        )


def test_sampled_trajectory_rejects_bad_arrays() -> None:
    t = np.linspace(0.0, 1.0, 10)
    x = np.zeros((10, 2))
    cases = [
        (
            dict(time=t[::-1], position=x),
            "time must be strictly increasing, but time[1] = 0.888889 <= time[0] = 1",
        ),
        (
            dict(time=np.r_[t[:5], t[4:9]], position=x),
            "time must be strictly increasing, but time[5] = 0.444444 <= time[4] = 0.444444",
        ),
        (
            dict(time=t[:5], position=x[:5]),
            "time must have at least 6 samples for the quintic spline, got 5",
        ),
        (
            dict(time=t, position=x[:9]),
            "position must have shape (10, dim) with dim >= 1, got (9, 2)",
        ),
        (dict(time=t, position=x[:, 0]), "position must be a 2-D array, got shape (10,)"),
        (
            dict(time=t, position=x, velocity=x[:, :1]),
            "velocity must have shape (10, 2) like position, got (10, 1)",
        ),
        (
            dict(time=t, position=x, acceleration=x.T),
            "acceleration must have shape (10, 2) like position, got (2, 10)",
        ),
        (
            dict(time=t, position=np.where(np.arange(20).reshape(10, 2) == 7, np.nan, x)),
            "position must be finite, got nan at position[3, 1]",
        ),
        (dict(time=np.r_[t[:-1], np.inf], position=x), "time must be finite, got inf at time[9]"),
        (dict(time=t[:, None], position=x), "time must be a 1-D array, got shape (10, 1)"),
    ]
    for kwargs, message in cases:
        with raises_exactly(InputError, message):
            SampledTrajectory(**kwargs)


def test_quintic_blend_rejects_bad_fields() -> None:
    with raises_exactly(InputError, "t1 must be > t0 = 1.0 s, got 1.0"):
        QuinticBlend(t0=1.0, t1=1.0, x0=0.0, x1=1.0)
    with raises_exactly(InputError, "x1 must be finite, got nan at x1"):
        QuinticBlend(t0=0.0, t1=1.0, x0=0.0, x1=float("nan"))


def test_evaluate_rejects_bad_times() -> None:
    ref = paper_reference()
    with raises_exactly(InputError, "t must be finite, got t[1] = nan"):
        ref.evaluate([0.0, float("nan")])
    with raises_exactly(
        InputError, "t must be a scalar or a 1-D array of times [s], got shape (2, 2)"
    ):
        ref.evaluate(np.zeros((2, 2)))
    with raises_exactly(InputError, "t must be a real scalar or 1-D array of times [s], got str"):
        sampled_sin().evaluate("now")
    with raises_exactly(InputError, "t must be finite, got t[0] = inf"):
        QuinticBlend(0.0, 1.0, 0.0, 1.0).evaluate(float("inf"))

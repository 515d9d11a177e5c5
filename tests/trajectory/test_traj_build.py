"""build_trajectory over random missions: waypoints hit, C2, limits at exact extrema and sampled,
energy, fixed velocities, holds, convergence of stretching, refusals."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.integrate import quad

from mavplan.errors import InfeasibleError
from mavplan.mission.model import Limits
from mavplan.trajectory import bisector_velocities, build_trajectory
from mavplan.trajectory.extrema import QUANTITIES, limit_vector

from test_traj_extrema import sampled_quantities

SETTINGS = settings(max_examples=80, derandomize=True, deadline=None)


@st.composite
def missions(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, Limits]:
    seed = draw(st.integers(0, 2**31 - 1))
    n = draw(st.integers(2, 25))
    rng = np.random.default_rng(seed)
    legs = rng.normal(0, 1, (n - 1, 3)) * [draw(st.floats(2, 200))]
    legs[:, 2] = rng.normal(0, draw(st.floats(0.1, 30)), n - 1)
    points = np.r_[[[0.0, 0.0, -10.0]], np.cumsum(legs, axis=0) + [0.0, 0.0, -10.0]]
    hold = np.where(rng.random(n) < 0.15, rng.uniform(0.5, 5.0, n), 0.0)
    limits = Limits(horizontal_speed_m_s=draw(st.floats(2, 20)),
                    vertical_speed_m_s=draw(st.floats(0.5, 5)),
                    horizontal_acceleration_m_s2=draw(st.floats(0.5, 8)),
                    vertical_acceleration_m_s2=draw(st.floats(0.5, 5)),
                    tilt_max_deg=draw(st.floats(10, 45)))
    speed = np.where(rng.random(n) < 0.2, rng.uniform(0.0, 0.9, n), np.nan)
    speed[[0, -1]] = np.nan
    speed[hold > 0] = np.where(rng.random(n) < 0.5, 2.0, np.nan)[hold > 0]  # holds override
    # Fixed speeds as a fraction of what the limits allow along the bisector.
    try:
        unit = bisector_velocities(points, np.where(np.isnan(speed), np.nan, 1.0))
    except InfeasibleError:
        unit = np.full((n, 3), np.nan)
    h = np.hypot(unit[:, 0], unit[:, 1])
    cap = np.minimum(limits.horizontal_speed_m_s / np.maximum(h, 1e-9),
                     limits.vertical_speed_m_s / np.maximum(np.abs(unit[:, 2]), 1e-9))
    fixed = unit * (speed * cap)[:, None]
    return points, fixed, hold, limits


def _check(points, fixed, hold, limits) -> None:
    traj, report = build_trajectory(points, fixed, hold, limits)
    n = points.shape[0]
    # Waypoints are hit exactly at their reported times.
    np.testing.assert_allclose(traj.evaluate(report.waypoint_times_s), points, rtol=0, atol=1e-9)
    assert report.waypoint_breakpoint_index.shape == (n,)
    np.testing.assert_allclose(traj.breakpoints_s[report.waypoint_breakpoint_index],
                               report.waypoint_times_s)
    # C2 at every junction: each segment's own end state equals the next segment's start.
    c, t = traj.coefficients, traj.durations_s
    for d in range(3):
        end = sum(c[j] * _dfac(5 - j, d) * t[:, None] ** (5 - j - d) for j in range(6 - d))
        start = c[5 - d] * _dfac(d, d)
        scale = 1.0 + np.abs(end).max()
        np.testing.assert_allclose(end[:-1], start[1:], rtol=0, atol=1e-9 * scale)
    # Rest at both ends; fixed velocities kept; holds stationary.
    for i in (0, -1):
        np.testing.assert_allclose(traj.evaluate(report.waypoint_times_s[i], 1), 0.0, atol=1e-9)
    v_at = traj.evaluate(report.waypoint_times_s, 1)
    given = ~np.isnan(fixed) & (hold == 0)[:, None]
    np.testing.assert_allclose(v_at[given], fixed[given], rtol=0, atol=1e-9)
    assert set(report.rest_overrides) == set(np.flatnonzero((hold > 0) & np.any(
        np.nan_to_num(fixed) != 0, axis=1)))
    for i in np.flatnonzero(hold > 0):
        seg = report.waypoint_breakpoint_index[i]
        assert report.durations_s[seg] == hold[i]
        np.testing.assert_allclose(c[:5, seg], 0.0)
    # Limits hold at the exact extrema and on a dense sample, with exact ≥ sampled.
    thr = limit_vector(limits)
    sampled = sampled_quantities(c, t).max(axis=(1, 2))
    for q, name in enumerate(QUANTITIES):
        peak = report.peaks[name]
        assert peak.value <= thr[q], (name, peak)
        assert peak.margin >= 0
        assert peak.value >= sampled[q] - 1e-10 * (1 + sampled[q]), name
    # Energy from the coefficients equals quadrature of ‖a‖².
    k = int(np.argmax(report.segment_energy_m2_s3))
    integral = quad(lambda s: float(np.sum(traj.evaluate(traj.breakpoints_s[k] + s, 2) ** 2)),
                    0.0, t[k], epsabs=0, epsrel=1e-11, limit=200)[0]
    assert np.isclose(report.segment_energy_m2_s3[k], integral, rtol=1e-8)
    assert np.isclose(report.energy_m2_s3, report.segment_energy_m2_s3.sum())


def _dfac(power: int, d: int) -> float:
    """d-th derivative factor of s^power: power!/(power-d)!."""
    return float(np.prod(np.arange(power - d + 1, power + 1))) if power >= d else 0.0


@SETTINGS
@given(mission=missions())
def test_random_missions_meet_every_property(mission) -> None:
    _check(*mission)


def test_zig_zag_stretching_converges_with_bounded_growth() -> None:
    n = 100
    points = np.zeros((n, 3))
    points[:, 0] = np.arange(n) * 5.0
    points[:, 1] = np.where(np.arange(n) % 2, 25.0, -25.0)
    points[:, 2] = -10.0
    limits = Limits()
    traj, report = build_trajectory(points, limits=limits)
    legs = np.linalg.norm(np.diff(points, axis=0), axis=1)
    lower_bound = float(np.sum(legs) / limits.horizontal_speed_m_s)
    assert report.rounds <= 8
    assert lower_bound < traj.duration_s < 2.0 * lower_bound
    for name, peak in report.peaks.items():
        assert peak.margin >= 0, name


def test_fixed_speed_above_the_limit_is_refused_naming_the_segment() -> None:
    points = np.array([[0.0, 0, -10], [50, 0, -10], [100, 10, -10], [150, 0, -10]])
    fixed = bisector_velocities(points, [np.nan, 5.0, 12.0, np.nan])
    with pytest.raises(InfeasibleError) as info:
        build_trajectory(points, fixed, limits=Limits(horizontal_speed_m_s=8.0))
    assert info.value.segment == 1
    assert info.value.limit == "horizontal_speed_m_s"
    assert "waypoint 2" in str(info.value) and "segment 1" in str(info.value)


def test_fixed_speed_at_the_limit_on_a_curve_is_refused() -> None:
    """Passing a waypoint at exactly the speed limit on a curve overshoots on one side at any
    duration: refused naming the segment and the limit, while slightly below it flies."""
    points = np.array([[0, 0, -10], [60, 0, -10], [120, 30, -10], [200, 0, -12], [260, 40, -10.0]])
    at_limit = bisector_velocities(points, [np.nan, 8.0, 8.0, 8.0, np.nan])
    with pytest.raises(InfeasibleError) as info:
        build_trajectory(points, at_limit, limits=Limits(horizontal_speed_m_s=8.0))
    assert info.value.limit == "horizontal_speed_m_s" and info.value.segment is not None
    assert "fixed velocity at waypoint" in str(info.value)
    below = bisector_velocities(points, [np.nan, 7.9, 7.9, 7.9, np.nan])
    traj, report = build_trajectory(points, below, limits=Limits(horizontal_speed_m_s=8.0))
    assert report.peaks["horizontal_speed_m_s"].value <= 8.0
    np.testing.assert_allclose(traj.evaluate(report.waypoint_times_s[1:4], 1), below[1:4],
                               atol=1e-9)


def test_degenerate_geometry_is_refused() -> None:
    points = np.array([[0.0, 0, -10], [10, 0, -10], [10, 0, -10], [20, 0, -10]])
    with pytest.raises(InfeasibleError) as info:
        build_trajectory(points)
    assert info.value.segment == 1 and info.value.limit == "geometry"
    # With a hold at both coincident waypoints it is a rest, not an error.
    traj, report = build_trajectory(points, hold_s=[0, 2.0, 1.0, 0])
    np.testing.assert_allclose(traj.evaluate(report.waypoint_times_s), points, atol=1e-9)
    # A fixed speed at an end gives way to the rest there, and the report says so.
    fixed = np.array([[np.nan] * 3, [np.nan] * 3, [np.nan] * 3, [1.0, 0, 0]])
    traj, report = build_trajectory(points, fixed, hold_s=[0, 2.0, 1.0, 0])
    assert report.rest_overrides == (3,)
    np.testing.assert_allclose(traj.evaluate(traj.duration_s, 1), 0.0, atol=1e-9)
    with pytest.raises(ValueError):
        build_trajectory(np.array([[0.0, 0, 0], [np.nan, 0, 0]]))
    with pytest.raises(ValueError):
        build_trajectory(points[:2], c3=0.0, jerk_weight_s2=0.0)
    with pytest.raises(ValueError):
        build_trajectory(points[:2], limits=Limits(vertical_speed_m_s=0.0))


def test_holds_add_stationary_segments_and_shift_waypoint_breakpoints() -> None:
    points = np.array([[0.0, 0, -10], [40, 0, -10], [40, 40, -15]])
    traj, report = build_trajectory(points, hold_s=[3.0, 5.0, 0.0])
    assert traj.segment_count == 4
    np.testing.assert_array_equal(report.waypoint_breakpoint_index, [0, 2, 4])
    np.testing.assert_array_equal(report.motion_segment_index, [1, 3])
    assert report.durations_s[0] == 3.0 and report.durations_s[2] == 5.0
    np.testing.assert_allclose(traj.evaluate([0.0, 1.5, 3.0]), points[[0, 0, 0]], atol=1e-12)


def _junction_jumps(coefficients: np.ndarray, durations_s: np.ndarray) -> list[float]:
    """Largest jump of position, velocity and acceleration across the interior waypoints of a
    PPoly-layout `(6, K, 3)` trajectory."""
    from scipy.interpolate import PPoly
    pp = PPoly(coefficients, np.r_[0.0, np.cumsum(durations_s)])
    jumps = []
    for order in range(3):
        q = pp.derivative(order) if order else pp
        powers = durations_s[:-1, None] ** np.arange(q.c.shape[0] - 1, -1, -1)[None, :]
        left = np.einsum("kd,dkj->kj", powers, q.c[:, :-1])       # each segment at its end
        right = q.c[-1, 1:]                                        # the next at its start
        jumps.append(float(np.abs(left - right).max()))
    return jumps


@pytest.mark.parametrize("max_rounds", [0, 1])
def test_stretching_cut_short_still_ends_c2_within_every_limit(max_rounds: int) -> None:
    """With the stretching rounds cut to none or one, the plan is solved again for the last
    durations and, if still over, slowed uniformly (exact): every limit holds and the
    waypoints join C2 (coefficients of earlier durations once left 2.2 m/s velocity jumps)."""
    from mavplan.trajectory.timing import enforce_limits, initial_durations

    rng = np.random.default_rng(4)
    points = np.cumsum(rng.normal(0, 30, (40, 3)) * [1, 1, 0.2], axis=0)
    stop = np.zeros(40, bool)
    stop[[0, -1]] = True
    limits = Limits(tilt_max_deg=20.0)
    first = initial_durations(points, stop, limits) * 0.5  # far too fast: every segment violates
    timed = enforce_limits(points, first, np.full((40, 3), np.nan), stop, limits, 1.0, 0.1,
                           max_rounds=max_rounds)
    assert timed.uniformly_scaled == (max_rounds == 0)
    thr = limit_vector(limits)
    assert np.all(timed.maxima.value <= thr[:, None])
    sampled = sampled_quantities(timed.coefficients, timed.durations_s).max(axis=2)
    assert np.all(sampled <= thr[:, None])
    assert max(_junction_jumps(timed.coefficients, timed.durations_s)) < 1e-9


def test_small_sampled_excess_is_cleared_by_uniform_scaling_in_one_round():
    """Durations 0.5 % short of a feasible allocation exceed the limits by less than
    UNIFORM_TOLERANCE: one round, a uniform slow-down, every limit met exactly."""
    from mavplan.trajectory.extrema import segment_maxima
    from mavplan.trajectory.timing import UNIFORM_TOLERANCE, enforce_limits

    rng = np.random.default_rng(3)
    points = np.c_[np.cumsum(rng.uniform(-50, 50, (40, 2)), axis=0), -rng.uniform(5, 30, 40)]
    limits = Limits()
    _, report = build_trajectory(points, limits=limits)
    stop = np.zeros(len(points), bool)
    stop[[0, -1]] = True
    free = np.full(points.shape, np.nan)
    short = report.durations_s * 0.995
    timed = enforce_limits(points, short, free, stop, limits, 1.0, 0.1)
    assert timed.rounds == 1 and not timed.uniformly_scaled
    factor = timed.durations_s / short
    np.testing.assert_allclose(factor, factor[0], rtol=1e-12)  # one uniform factor
    assert 1.003 < factor[0] <= UNIFORM_TOLERANCE * 1.003  # sampled need > 1: the tolerance
    exact = segment_maxima(timed.coefficients, timed.durations_s, prefilter=False).value
    assert np.all(exact.max(axis=1) <= limit_vector(limits) * (1 + 1e-9))

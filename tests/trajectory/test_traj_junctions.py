"""Junction solve: min-jerk oracle (make_interp_spline k=5), optimality, fixed velocities, O(N)."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.interpolate import make_interp_spline

from mavplan.errors import InfeasibleError
from mavplan.trajectory.junctions import bisector_velocities, junction_states, solve_quintics
from mavplan.trajectory.piecewise import PiecewiseQuintic
from mavplan.trajectory.quintic import acceleration_energy, jerk_energy, quintic_coefficients

SETTINGS = settings(max_examples=20, derandomize=True, deadline=None)


def _mission(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    points = np.cumsum(rng.normal(0, 20, (n, 3)), axis=0)
    return points, rng.uniform(0.5, 12.0, n - 1)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 40))
def test_jerk_only_equals_clamped_quintic_spline(seed: int, n: int) -> None:
    points, durations = _mission(seed, n)
    knots = np.r_[0.0, np.cumsum(durations)]
    c = solve_quintics(points, durations, c3=0.0, jerk_weight_s2=1.0)
    rest = [(1, np.zeros(3)), (2, np.zeros(3))]
    oracle = make_interp_spline(knots, points, k=5, bc_type=(rest, rest))
    mine = PiecewiseQuintic(knots, c)
    t = np.linspace(0.0, knots[-1], 3000)
    scale = 1.0 + np.abs(points).max()
    np.testing.assert_allclose(mine.evaluate(t), oracle(t), atol=1e-9 * scale)
    np.testing.assert_allclose(mine.evaluate(t, 1), oracle(t, 1), atol=1e-8 * scale)


def _cost(points, durations, v, a, c3, w) -> float:
    c = quintic_coefficients(points[:-1], v[:-1], a[:-1], points[1:], v[1:], a[1:], durations)
    return float((c3 * acceleration_energy(c, durations) + w * jerk_energy(c, durations)).sum())


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(3, 25), w=st.sampled_from([0.0, 0.1, 2.0]))
def test_solution_is_the_minimum_of_the_cost(seed: int, n: int, w: float) -> None:
    points, durations = _mission(seed, n)
    v, a = junction_states(points, durations, c3=1.0, jerk_weight_s2=w)
    best = _cost(points, durations, v, a, 1.0, w)
    rng = np.random.default_rng(seed)
    for _ in range(5):
        dv = rng.normal(0, 1e-3, v.shape)
        da = rng.normal(0, 1e-3, a.shape)
        dv[[0, -1]] = 0.0
        da[[0, -1]] = 0.0
        assert _cost(points, durations, v + dv, a + da, 1.0, w) > best
    # Gradient zero: the cost is quadratic, so the symmetric difference vanishes to rounding.
    dv = np.zeros_like(v)
    dv[n // 2, 0] = 1e-3
    up = _cost(points, durations, v + dv, a, 1.0, w)
    down = _cost(points, durations, v - dv, a, 1.0, w)
    assert abs(up - down) <= 1e-7 * max(best, 1e-9)


def _end_values(traj: PiecewiseQuintic, derivative: int) -> np.ndarray:
    """`(K, 3)` value of each segment's own polynomial at its end (left limit at the junction)."""
    c = traj.coefficients
    k = c.shape[1]
    return np.array([[np.polyval(np.polyder(c[:, seg, ax], derivative), traj.durations_s[seg])
                      for ax in range(3)] for seg in range(k)])


def test_pure_energy_is_c2_through_the_waypoints() -> None:
    points, durations = _mission(11, 30)
    knots = np.r_[0.0, np.cumsum(durations)]
    traj = PiecewiseQuintic(knots, solve_quintics(points, durations, jerk_weight_s2=0.0))
    np.testing.assert_allclose(traj.evaluate(knots), points, atol=1e-9)
    np.testing.assert_allclose(_end_values(traj, 0), points[1:], atol=1e-9)
    for d in (1, 2):
        start = traj.evaluate(knots[1:-1], d)  # right value: next segment's start
        np.testing.assert_allclose(_end_values(traj, d)[:-1], start, atol=1e-9)


def test_fixed_velocities_and_stops_are_kept() -> None:
    points, durations = _mission(5, 12)
    fixed = np.full((12, 3), np.nan)
    fixed[3] = [2.0, -1.0, 0.5]
    fixed[7, 2] = 0.0  # only the vertical component fixed
    stop = np.zeros(12, bool)
    stop[9] = True
    v, a = junction_states(points, durations, fixed, stop, jerk_weight_s2=0.1)
    np.testing.assert_array_equal(v[3], [2.0, -1.0, 0.5])
    assert v[7, 2] == 0.0 and v[7, 0] != 0.0
    np.testing.assert_array_equal(v[9], 0.0)
    np.testing.assert_array_equal(a[9], 0.0)
    for end in (0, -1):
        np.testing.assert_array_equal(v[end], 0.0)
        np.testing.assert_array_equal(a[end], 0.0)


def test_bisector_velocity_direction_and_refusals() -> None:
    points = np.array([[0.0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]])
    v = bisector_velocities(points, [np.nan, 4.0, 0.0, np.nan])
    np.testing.assert_allclose(v[1], 4.0 * np.array([1, 1, 0]) / np.sqrt(2))
    np.testing.assert_array_equal(v[2], 0.0)
    assert np.isnan(v[0]).all() and np.isnan(v[3]).all()
    back = np.array([[0.0, 0, 0], [10, 0, 0], [0, 0, 0]])
    with pytest.raises(InfeasibleError) as info:
        bisector_velocities(back, [np.nan, 3.0, np.nan])
    assert info.value.segment == 1


def test_solve_is_linear_in_memory() -> None:
    """No dense N×N matrix: peak memory grows linearly (a dense 2N×2N at N = 40 000 is 51 GB)."""
    peaks = []
    for n in (10_000, 40_000):
        points, durations = _mission(1, n)
        tracemalloc.start()
        solve_quintics(points, durations, jerk_weight_s2=0.1)
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    assert peaks[1] < 200e6
    assert peaks[1] / peaks[0] < 6.0

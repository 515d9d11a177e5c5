"""Exact pairwise separation (`trajectory.separation`) against closed forms and dense sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from mavplan.trajectory.build import build_trajectory
from mavplan.trajectory.clearance import CERTIFICATE_ROUNDING_M
from mavplan.trajectory.quintic import local_to_tau
from mavplan.trajectory.separation import (closest_approaches, reparametrised,
                                           sampled_separations, stack_tracks,
                                           track_positions, vertical_separations)


def straight(start, end, duration_s):
    """One constant-velocity segment: τ-coefficients (6, 1, 3) and breakpoints (2,)."""
    c = np.zeros((6, 1, 3))
    c[0, 0], c[1, 0] = start, np.subtract(end, start)
    return c, np.array([0.0, duration_s])


def crossing(delay_s=0.0, b_start_down=-20.0, b_end_down=-20.0):
    """A flies east along north = 0 from east −50 to 50 at 5 m/s; B flies north along east = 3
    from north −50 to 50 at 5 m/s, starting `delay_s` later."""
    a = straight((0.0, -50.0, -20.0), (0.0, 50.0, -20.0), 20.0)
    b = straight((-50.0, 3.0, b_start_down), (50.0, 3.0, b_end_down), 20.0)
    return stack_tracks([a[0], b[0]], [a[1], b[1]], [0.0, delay_s])


def random_tracks(count=6, waypoints=12, seed=3, box_m=250.0):
    rng = np.random.default_rng(seed)
    taus, breaks = [], []
    for _ in range(count):
        ne = rng.uniform(-box_m / 2, box_m / 2, (waypoints, 2))
        down = -rng.uniform(10.0, 30.0, (waypoints, 1))
        trajectory, _ = build_trajectory(np.hstack([ne, down]))
        taus.append(local_to_tau(trajectory.coefficients, trajectory.durations_s))
        breaks.append(trajectory.breakpoints_s)
    return stack_tracks(taus, breaks, rng.uniform(0.0, 30.0, count))


def all_pairs(n):
    return np.c_[np.triu_indices(n, 1)]


def refined_minimum(tracks, pair, time_s, half_width_s=0.5):
    """The local minimum of the sampled horizontal distance near `time_s` (bounded Brent)."""
    a, b = pair

    def h(t):
        p = track_positions(tracks, [t])[:, 0]
        return float(np.hypot(*(p[b, :2] - p[a, :2])))

    lo = max(tracks.start_s, time_s - half_width_s)
    hi = min(tracks.end_s, time_s + half_width_s)
    found = minimize_scalar(h, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
    return min(found.fun, h(time_s))


def test_crossing_straight_tracks_match_the_closed_form():
    # h² = (5t − 5d − 50)² + (53 − 5t)²: minimum |5d − 3|/√2 at t = (5d + 103)/10.
    for delay in (0.0, 0.4, 2.0):
        sep = closest_approaches(crossing(delay), [[0, 1]])
        assert sep.horizontal_m[0] == pytest.approx(abs(5 * delay - 3) / math.sqrt(2)
                                                    - CERTIFICATE_ROUNDING_M, abs=1e-10)
        assert sep.time_s[0] == pytest.approx((5 * delay + 103) / 10, abs=1e-7)
        assert sep.vertical_m[0] == pytest.approx(0.0, abs=1e-12)


def test_the_vertical_rule_restricts_the_minimum_to_vertically_close_times():
    # B climbs from down −14 to −34: Δd = 6 − t, within 2 m for t in [4, 8] s, where h
    # decreases: the minimum is at the boundary t = 8, h = √((40 − 50)² + (53 − 40)²) = √269.
    tracks = crossing(0.0, b_start_down=-14.0, b_end_down=-34.0)
    sep = closest_approaches(tracks, [[0, 1]], vertical_m=2.0)
    assert sep.horizontal_m[0] == pytest.approx(math.sqrt(269.0), abs=1e-8)
    assert sep.time_s[0] == pytest.approx(8.0, abs=1e-8)
    assert sep.vertical_m[0] == pytest.approx(2.0, abs=1e-8)
    # Without the vertical rule the closest approach is the unconstrained one.
    free = closest_approaches(tracks, [[0, 1]])
    assert free.horizontal_m[0] == pytest.approx(3 / math.sqrt(2), abs=1e-8)
    # Never vertically within 0.5 m of a level vehicle 6 m below: no separation at all.
    apart = crossing(0.0, b_start_down=-26.0, b_end_down=-26.0)
    never = closest_approaches(apart, [[0, 1]], vertical_m=0.5)
    assert np.isinf(never.horizontal_m[0]) and np.isnan(never.time_s[0])


def test_vertical_separation_while_horizontally_close_matches_the_closed_form():
    # h ≤ 5 m for 2u² − 206u + 5284 ≤ 0 (u = 5t): t in [(206 ∓ √164)/20]; there Δd = 6 − t
    # grows in size, so the smallest |Δd| is at the entry, t = (206 − √164)/20.
    tracks = crossing(0.0, b_start_down=-14.0, b_end_down=-34.0)
    entry = (206 - math.sqrt(164)) / 20
    sep = vertical_separations(tracks, [[0, 1]], 5.0)
    assert sep.vertical_m[0] == pytest.approx(entry - 6.0 - CERTIFICATE_ROUNDING_M, abs=1e-9)
    assert sep.time_s[0] == pytest.approx(entry, abs=1e-9)
    assert sep.horizontal_m[0] == pytest.approx(5.0, abs=1e-9)
    # Level, 1 m apart: 1 m; never within 2 m horizontally: +inf.
    level = crossing(0.0, b_start_down=-21.0, b_end_down=-21.0)
    assert vertical_separations(level, [[0, 1]], 5.0).vertical_m[0] == pytest.approx(1.0)
    assert np.isinf(vertical_separations(level, [[0, 1]], 2.0).vertical_m[0])


def test_vehicles_rest_at_their_first_point_before_the_start_and_last_point_after():
    # B starts 100 s late: it waits at (−50, 3) while A passes 50 m north of it, then flies
    # north past A, which rests at (0, 50): 47 m apart at t = 110 s, the closest approach.
    tracks = crossing(100.0)
    first = track_positions(tracks, [0.0, 50.0, 99.0])[1]
    np.testing.assert_allclose(first, [[-50.0, 3.0, -20.0]] * 3)
    last = track_positions(tracks, [20.0, 60.0, 120.0])[0]
    np.testing.assert_allclose(last, [[0.0, 50.0, -20.0]] * 3)
    sep = closest_approaches(tracks, [[0, 1]])
    assert sep.horizontal_m[0] == pytest.approx(47.0 - CERTIFICATE_ROUNDING_M, abs=1e-10)
    assert sep.time_s[0] == pytest.approx(110.0, abs=1e-7)


def test_reparametrisation_is_the_same_polynomial_on_the_sub_interval():
    rng = np.random.default_rng(0)
    c = rng.normal(size=(6, 40, 3))
    alpha, beta = rng.uniform(0, 0.7, 40), rng.uniform(0.01, 0.3, 40)
    q = reparametrised(c, alpha, beta)
    sigma = rng.uniform(0, 1, 40)
    tau = alpha + beta * sigma
    direct = sum(c[j] * (tau ** j)[:, None] for j in range(6))
    shifted = sum(q[j] * (sigma ** j)[:, None] for j in range(6))
    np.testing.assert_allclose(shifted, direct, rtol=0, atol=1e-12)


def test_exact_minima_are_never_above_a_dense_sample_and_are_reached():
    tracks = random_tracks()
    pairs = all_pairs(tracks.count)
    rate_hz, vertical_m, within_m = 50.0, 3.0, 20.0
    dense = sampled_separations(tracks, pairs, rate_hz, within_m)
    times = np.r_[tracks.start_s + np.arange(int((tracks.end_s - tracks.start_s) * rate_hz) + 1)
                  / rate_hz, tracks.end_s]
    p = track_positions(tracks, times)
    diff = p[pairs[:, 1]] - p[pairs[:, 0]]
    h, z = np.hypot(diff[..., 0], diff[..., 1]), np.abs(diff[..., 2])
    assert np.array_equal(dense.horizontal_m, h.min(axis=1))

    closest = closest_approaches(tracks, pairs)
    assert np.all(closest.horizontal_m <= dense.horizontal_m)
    assert np.all(dense.horizontal_m - closest.horizontal_m < 0.5)  # 50 Hz finds it nearly
    for k in range(pairs.shape[0]):
        refined = refined_minimum(tracks, pairs[k], closest.time_s[k])
        assert closest.horizontal_m[k] <= refined <= closest.horizontal_m[k] + 1e-6, k

    constrained = closest_approaches(tracks, pairs, vertical_m)
    sampled = np.where(z < vertical_m, h, np.inf).min(axis=1)
    assert np.all(np.isfinite(constrained.horizontal_m[np.isfinite(sampled)]))
    assert np.all(constrained.horizontal_m <= sampled)
    assert np.all(constrained.horizontal_m >= closest.horizontal_m)
    free = np.isfinite(constrained.horizontal_m) & (constrained.vertical_m < vertical_m - 0.05)
    for k in np.flatnonzero(free):  # an interior minimum is a free local minimum of h
        refined = refined_minimum(tracks, pairs[k], constrained.time_s[k])
        assert constrained.horizontal_m[k] <= refined <= constrained.horizontal_m[k] + 1e-6

    vertical = vertical_separations(tracks, pairs, within_m)
    close = np.isfinite(dense.vertical_within_m)
    assert close.sum() >= 5
    assert np.all(np.isfinite(vertical.vertical_m[close]))
    assert np.all(vertical.vertical_m[close] <= dense.vertical_within_m[close])
    assert np.all(dense.vertical_within_m[close] - vertical.vertical_m[close] < 0.5)
    assert np.all(vertical.horizontal_m[close] <= within_m + 1e-9)


def test_window_count_changes_the_work_never_the_result():
    tracks = random_tracks(seed=5)
    pairs = all_pairs(tracks.count)
    for minimum in (lambda w: closest_approaches(tracks, pairs, 3.0, window_count=w).horizontal_m,
                    lambda w: vertical_separations(tracks, pairs, 20.0, window_count=w).vertical_m):
        reference = minimum(1)
        assert np.isfinite(reference).sum() >= 3
        for windows in (3, 40, 256):
            np.testing.assert_allclose(minimum(windows), reference, rtol=0, atol=1e-9)


def test_track_positions_match_the_trajectory_evaluation():
    rng = np.random.default_rng(8)
    points = np.c_[rng.uniform(-100, 100, (8, 2)), -rng.uniform(5, 20, 8)]
    trajectory, _ = build_trajectory(points)
    tracks = stack_tracks([local_to_tau(trajectory.coefficients, trajectory.durations_s)],
                          [trajectory.breakpoints_s], [7.5])
    t = np.linspace(0.0, trajectory.duration_s, 333)
    np.testing.assert_allclose(track_positions(tracks, t + 7.5)[0], trajectory.evaluate(t),
                               rtol=0, atol=1e-9)

"""Certified fence clearances and corridor deviations against dense sampling of real trajectories.

The oracle is independent of the code under test: positions come from
`PiecewiseQuintic.evaluate` (local-time PPoly form, not the τ-coefficients), distances to
edges from a plain projection, inside/outside from the winding number (not crossing counts).
A certified minimum must be at most every sampled value and within 1e-6 m of a sampled
minimum refined around the closest point; a certified maximum the reverse.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from mavplan.trajectory.build import build_trajectory
from mavplan.trajectory.clearance import (CERTIFICATE_ROUNDING_M, ClosestApproach,
                                          ceiling_clearance, circle_clearances,
                                          corridor_deviations, polygon_clearances)
from mavplan.trajectory.distance_extrema import point_distance_extrema
from mavplan.trajectory.fence_pruning import track_boxes
from mavplan.trajectory.piecewise import PiecewiseQuintic
from mavplan.trajectory.polygon_fences import PolygonFences
from mavplan.trajectory.quintic import local_to_tau

GRID_PER_SEGMENT = 2000
ZOOM_POINTS = 801
EXACT_M = 1e-6
Field = Callable[[np.ndarray], np.ndarray]  # (S, 3) positions → (S,) value


# ---- oracle -------------------------------------------------------------------------------

def edge_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0) if ab @ ab > 0 else np.zeros(len(p))
    return np.hypot(*(p - a - t[:, None] * ab).T)


def winding_inside(p: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    total = np.zeros(len(p))
    for a, b in zip(vertices, np.roll(vertices, -1, axis=0)):
        turn = np.arctan2(b[1] - p[:, 1], b[0] - p[:, 0]) - np.arctan2(a[1] - p[:, 1], a[0] - p[:, 0])
        total += (turn + np.pi) % (2 * np.pi) - np.pi
    return np.abs(total) > np.pi


def polygon_field(vertices: np.ndarray, inclusion: bool) -> Field:
    v = np.asarray(vertices, float)

    def s(p: np.ndarray) -> np.ndarray:
        h = p[:, :2]
        d = np.min([edge_distance(h, a, b) for a, b in zip(v, np.roll(v, -1, axis=0))], axis=0)
        return np.where(winding_inside(h, v) == inclusion, d, -d)
    return s


def circle_field(centre: np.ndarray, radius: float, inclusion: bool) -> Field:
    def s(p: np.ndarray) -> np.ndarray:
        d = np.hypot(p[:, 0] - centre[0], p[:, 1] - centre[1])
        return radius - d if inclusion else d - radius
    return s


def sampled_min(traj: PiecewiseQuintic, field: Field, segments: np.ndarray | None = None,
                around_s: tuple[float, ...] = (), grid: int = GRID_PER_SEGMENT
                ) -> tuple[float, float]:
    """(smallest sample anywhere, smallest sample after zooming in at the grid's minimum and at
    `around_s`): a grid of `grid` samples per segment, then three zooms of ZOOM_POINTS."""
    b = traj.breakpoints_s
    segs = np.arange(traj.segment_count) if segments is None else segments
    frac = np.linspace(0.0, 1.0, grid)
    t = (b[segs, None] + frac * (b[segs + 1] - b[segs])[:, None]).ravel()
    lo_s, hi_s = b[segs].min(), b[segs + 1].max()
    v = field(traj.evaluate(t))
    overall = float(v.min())
    fine = np.inf
    for centre in (float(t[np.argmin(v)]),) + tuple(around_s):
        half = 2.0 * float(np.diff(b).max()) / grid
        for _ in range(3):
            tt = np.clip(np.linspace(centre - half, centre + half, ZOOM_POINTS), lo_s, hi_s)
            vv = field(traj.evaluate(tt))
            centre, half = float(tt[np.argmin(vv)]), half * 4.0 / ZOOM_POINTS
            fine = min(fine, float(vv.min()))
            overall = min(overall, float(vv.min()))
    return overall, fine


def assert_certified_min(certified: float, traj: PiecewiseQuintic, field: Field,
                         time_s: float, segments: np.ndarray | None = None,
                         exact: bool = True) -> None:
    overall, fine = sampled_min(traj, field, segments, (time_s,))
    assert certified <= overall, (certified, overall)
    if exact:
        assert fine - certified <= EXACT_M, (certified, fine)
        # The reported time holds the minimum.
        at = float(field(traj.evaluate(np.array([time_s])))[0])
        assert at - certified <= EXACT_M, (certified, at)


def assert_certified_max(certified: float, traj: PiecewiseQuintic, field: Field,
                         time_s: float, segments: np.ndarray) -> None:
    def negated(p: np.ndarray) -> np.ndarray:
        return -field(p)
    overall, fine = sampled_min(traj, negated, segments, (time_s,))
    assert certified >= -overall, (certified, -overall)
    assert certified - (-fine) <= EXACT_M, (certified, -fine)


# ---- trajectories -------------------------------------------------------------------------

def trajectory(waypoints: np.ndarray, hold_s: np.ndarray | None = None, stops: bool = False):
    """Built trajectory, report, τ-coefficients, breakpoints; `stops`: rest at every waypoint
    (straight legs)."""
    p = np.asarray(waypoints, float)
    fixed = np.zeros_like(p) if stops else None
    traj, report = build_trajectory(p, fixed, hold_s=hold_s)
    return traj, report, local_to_tau(traj.coefficients, traj.durations_s), traj.breakpoints_s


def random_waypoints(rng: np.random.Generator, n: int, step_m: float = 40.0) -> np.ndarray:
    p = np.cumsum(rng.normal(0.0, step_m, (n, 3)) * [1.0, 1.0, 0.2], axis=0)
    p[:, 2] -= 20.0
    return p


def random_polygon(rng: np.random.Generator, centre: np.ndarray, concave: bool) -> np.ndarray:
    v = int(rng.integers(4, 13))
    angle = np.sort(rng.uniform(0, 2 * np.pi, v))
    radius = rng.uniform(5, 50, v) if concave else np.full(v, rng.uniform(10, 50))
    return centre + np.c_[radius * np.cos(angle), radius * np.sin(angle)]


def legs_of(report, segment_count: int) -> np.ndarray:
    leg = np.full(segment_count, -1)
    leg[report.motion_segment_index] = np.arange(report.motion_segment_index.size)
    return leg


# ---- circles ------------------------------------------------------------------------------

def test_circle_clearances_exclusion_and_inclusion_match_dense_sampling() -> None:
    rng = np.random.default_rng(11)
    for _ in range(4):
        wp = random_waypoints(rng, 8)
        traj, _, tc, b = trajectory(wp)
        lo, hi = wp[:, :2].min(0) - 30, wp[:, :2].max(0) + 30
        centre = rng.uniform(lo, hi, (6, 2))
        radius = rng.uniform(3, 40, 6)
        inclusion = np.array([False, False, False, False, True, True])
        radius[4:] = np.hypot(*(hi - lo)) + 10  # inclusion circles around the whole flight
        got = circle_clearances(tc, b, centre, radius, inclusion)
        assert got.clearance_m.shape == got.segment.shape == got.time_s.shape == (6,)
        for f in range(6):
            assert b[got.segment[f]] <= got.time_s[f] <= b[got.segment[f] + 1]
            assert_certified_min(got.clearance_m[f], traj,
                                 circle_field(centre[f], radius[f], inclusion[f]), got.time_s[f])


def test_circle_crossing_gives_minus_the_exact_depth() -> None:
    # A straight leg through a circle: the depth is the radius minus the offset.
    traj, _, tc, b = trajectory(np.array([[0.0, 0.0, -10.0], [100.0, 0.0, -10.0]]))
    got = circle_clearances(tc, b, [[50.0, 3.0], [50.0, 3.0]], [10.0, 60.0], [False, True])
    np.testing.assert_allclose(got.clearance_m, [3.0 - 10.0, 60.0 - np.hypot(50.0, 3.0)],
                               atol=2 * CERTIFICATE_ROUNDING_M)
    assert np.all(got.clearance_m < [3.0 - 10.0, 60.0 - np.hypot(50.0, 3.0)])
    np.testing.assert_allclose(traj.evaluate(got.time_s[0])[0], 50.0, atol=1e-6)


def test_tangential_pass_and_a_leg_ending_on_a_circle() -> None:
    traj, _, tc, b = trajectory(np.array([[0.0, 0.0, -10.0], [100.0, 0.0, -10.0],
                                          [100.0, 60.0, -10.0]]), stops=True)
    # Tangent to the first (straight) leg at (50, 0); centre of a circle the route reaches
    # exactly at the waypoint (100, 0) and leaves again.
    got = circle_clearances(tc, b, [[50.0, -10.0], [120.0, 0.0]], [10.0, 20.0], [False, False])
    for f, field in enumerate([circle_field(np.array([50.0, -10.0]), 10.0, False),
                               circle_field(np.array([120.0, 0.0]), 20.0, False)]):
        assert -EXACT_M <= got.clearance_m[f] <= 0.0
        assert_certified_min(got.clearance_m[f], traj, field, got.time_s[f])


# ---- polygons -----------------------------------------------------------------------------

CONCAVE_U = np.array([[0.0, 0.0], [60.0, 0.0], [60.0, 60.0], [0.0, 60.0], [0.0, 40.0],
                      [40.0, 40.0], [40.0, 20.0], [0.0, 20.0]])  # a U open to the west


def test_polygon_clearances_convex_and_concave_on_the_allowed_side() -> None:
    # Fly into the U's notch and out again without touching it; stay inside a big polygon.
    wp = np.array([[-30.0, 30.0, -10.0], [20.0, 28.0, -12.0], [25.0, 33.0, -12.0],
                   [-40.0, 31.0, -10.0], [-40.0, -20.0, -15.0]])
    traj, _, tc, b = trajectory(wp, stops=True)
    square = np.array([[-100.0, -100.0], [-100.0, 150.0], [150.0, 150.0], [150.0, -100.0]])
    triangle = np.array([[-60.0, -60.0], [-50.0, -40.0], [-70.0, -45.0]])
    polygons = [CONCAVE_U, square, triangle, CONCAVE_U[::-1] + [0.0, 200.0]]
    inclusion = np.array([False, True, False, False])
    got = polygon_clearances(tc, b, polygons, inclusion)
    assert np.all(got.clearance_m > 0)
    for f in range(4):
        assert_certified_min(got.clearance_m[f], traj, polygon_field(polygons[f], inclusion[f]),
                             got.time_s[f])


def test_polygon_crossing_is_never_positive_and_bounds_the_depth() -> None:
    rng = np.random.default_rng(5)
    wp = np.array([[-30.0, 10.0, -10.0], [90.0, 10.0, -10.0], [90.0, 50.0, -10.0],
                   [30.0, 30.0, -10.0]])
    traj, _, tc, b = trajectory(wp)
    polygons = [CONCAVE_U, CONCAVE_U, random_polygon(rng, np.array([40.0, 20.0]), True)]
    inclusion = np.array([False, True, False])
    got = polygon_clearances(tc, b, polygons, inclusion)
    for f in range(3):
        overall, _ = sampled_min(traj, polygon_field(polygons[f], inclusion[f]))
        assert overall < 0  # the route really crosses each of them
        assert got.clearance_m[f] <= min(overall, 0.0)


def test_polygon_touches_a_vertex_runs_along_an_edge_and_ends_on_an_edge() -> None:
    traj, _, tc, b = trajectory(np.array([[0.0, 0.0, -10.0], [100.0, 0.0, -10.0]]))
    touch_vertex = np.array([[50.0, 0.0], [60.0, 20.0], [40.0, 20.0]])
    along_edge = np.array([[20.0, 0.0], [80.0, 0.0], [80.0, -30.0], [20.0, -30.0]])
    end_on_edge = np.array([[100.0, -10.0], [130.0, -10.0], [130.0, 10.0], [100.0, 10.0]])
    polygons = [touch_vertex, along_edge, end_on_edge, touch_vertex]
    inclusion = np.array([False, False, False, True])
    got = polygon_clearances(tc, b, polygons, inclusion)
    assert np.all(got.clearance_m[:3] <= 0) and np.all(got.clearance_m[:3] >= -EXACT_M)
    for f in range(3):
        assert_certified_min(got.clearance_m[f], traj, polygon_field(polygons[f], False),
                             got.time_s[f])
    # Inside the inclusion triangle only at one point: the rest of the route is outside.
    overall, _ = sampled_min(traj, polygon_field(touch_vertex, True))
    assert got.clearance_m[3] <= overall < -40.0


# ---- ceiling ------------------------------------------------------------------------------

def test_ceiling_clearance_is_exact_above_and_below() -> None:
    rng = np.random.default_rng(3)
    wp = random_waypoints(rng, 9)
    traj, _, tc, b = trajectory(wp)

    def altitude_margin(limit: float) -> Field:
        return lambda p: limit + p[:, 2]  # limit − altitude, altitude = −down

    top = float(-wp[:, 2].min())
    for limit in (top + 15.0, top - 3.0):
        got = ceiling_clearance(tc, b, limit)
        assert got.clearance_m.shape == (1,)
        assert_certified_min(got.clearance_m[0], traj, altitude_margin(limit), got.time_s[0])


# ---- corridors ----------------------------------------------------------------------------

def corridor_fields(start: np.ndarray, end: np.ndarray) -> tuple[Field, Field]:
    span = end - start

    def horizontal(p: np.ndarray) -> np.ndarray:
        return edge_distance(p[:, :2], start[:2], end[:2])

    def vertical(p: np.ndarray) -> np.ndarray:
        length2 = span @ span
        lam = np.clip((p - start) @ span / length2, 0, 1) if length2 > 0 else np.zeros(len(p))
        return np.abs(p[:, 2] - start[2] - lam * span[2])
    return horizontal, vertical


def check_corridors(traj: PiecewiseQuintic, report, tc: np.ndarray, b: np.ndarray,
                    start: np.ndarray, end: np.ndarray) -> None:
    leg = legs_of(report, traj.segment_count)
    got = corridor_deviations(tc, b, leg, start, end)
    assert got.horizontal_m.shape == got.vertical_m.shape == (start.shape[0],)
    for i in range(start.shape[0]):
        segments = np.flatnonzero(leg == i)
        horizontal, vertical = corridor_fields(start[i], end[i])
        assert_certified_max(got.horizontal_m[i], traj, horizontal, got.horizontal_time_s[i], segments)
        assert_certified_max(got.vertical_m[i], traj, vertical, got.vertical_time_s[i], segments)


def test_corridor_deviations_match_dense_sampling() -> None:
    rng = np.random.default_rng(21)
    for _ in range(3):
        wp = random_waypoints(rng, 7)
        traj, report, tc, b = trajectory(wp)
        check_corridors(traj, report, tc, b, wp[:-1], wp[1:])


def test_vertical_climbs_zero_length_legs_and_holds() -> None:
    # A climb on the spot, a sharp turn, a zero-length leg between two holds, a descent.
    wp = np.array([[0.0, 0.0, -2.0], [0.0, 0.0, -30.0], [40.0, 10.0, -30.0], [40.0, 10.0, -30.0],
                   [10.0, 25.0, -30.0], [10.0, 25.0, -5.0]])
    hold = np.array([0.0, 0.0, 3.0, 2.0, 0.0, 0.0])
    traj, report, tc, b = trajectory(wp, hold)
    leg = legs_of(report, traj.segment_count)
    assert np.count_nonzero(leg == -1) == 2  # the holds belong to no leg
    check_corridors(traj, report, tc, b, wp[:-1], wp[1:])
    got = corridor_deviations(tc, b, leg, wp[:-1], wp[1:])
    assert got.horizontal_m[2] <= 2 * CERTIFICATE_ROUNDING_M  # the zero-length leg stands still
    assert got.vertical_m[2] <= 2 * CERTIFICATE_ROUNDING_M
    # Fences see the holds too: a circle centred on the held waypoint is touched exactly there.
    circles = circle_clearances(tc, b, [[40.0, 10.0]], [5.0], [False])
    np.testing.assert_allclose(circles.clearance_m, -5.0, atol=2 * CERTIFICATE_ROUNDING_M)


# ---- pruning and a randomised batch -------------------------------------------------------

def test_pruning_keeps_the_exact_minimum_on_a_long_trajectory() -> None:
    rng = np.random.default_rng(8)
    wp = random_waypoints(rng, 600, step_m=25.0)
    traj, _, tc, b = trajectory(wp)
    k = traj.segment_count
    lo, hi = wp[:, :2].min(0), wp[:, :2].max(0)
    centre = rng.uniform(lo, hi, (20, 2))
    radius = rng.uniform(2, 30, 20)
    inclusion = rng.random(20) < 0.2
    got = circle_clearances(tc, b, centre, radius, inclusion)
    fence, seg = np.repeat(np.arange(20), k), np.tile(np.arange(k), 20)
    d_min, _, d_max, _ = point_distance_extrema(tc[:, seg, 0], tc[:, seg, 1], centre[fence, 0],
                                                centre[fence, 1])
    every = np.where(inclusion[fence], radius[fence] - d_max, d_min - radius[fence])
    np.testing.assert_array_equal(got.clearance_m, every.reshape(20, k).min(1) - CERTIFICATE_ROUNDING_M)

    polygons = [random_polygon(rng, rng.uniform(lo, hi), bool(i % 2)) for i in range(12)]
    flags = np.arange(12) == 0
    polygons[0] = np.array([[lo[0] - 50, lo[1] - 50], [hi[0] + 50, lo[1] - 50],
                            [hi[0] + 50, hi[1] + 50], [lo[0] - 50, hi[1] + 50]])
    got = polygon_clearances(tc, b, polygons, flags)
    fences = PolygonFences.build(polygons, flags)
    fence, seg = np.repeat(np.arange(12), k), np.tile(np.arange(k), 12)
    every, _ = fences.segment_minima(tc, track_boxes(tc), fence, seg)
    np.testing.assert_array_equal(got.clearance_m, every.reshape(12, k).min(1) - CERTIFICATE_ROUNDING_M)


def test_randomised_batch_of_fences() -> None:
    """200 seeded cases: random short flights, one random circle and one random polygon each
    (a coarser grid; the zooms keep the comparison exact)."""
    rng = np.random.default_rng(2024)
    for case in range(200):
        wp = random_waypoints(rng, int(rng.integers(2, 5)))
        hold = np.where(rng.random(len(wp)) < 0.2, 1.5, 0.0)
        traj, _, tc, b = trajectory(wp, hold)
        lo, hi = wp[:, :2].min(0) - 20, wp[:, :2].max(0) + 20
        centre, inside = rng.uniform(lo, hi), bool(rng.random() < 0.3)
        radius = float(rng.uniform(3, 40) + (np.hypot(*(hi - lo)) if inside else 0.0))
        c = circle_clearances(tc, b, centre[None], [radius], [inside])
        overall, fine = sampled_min(traj, circle_field(centre, radius, inside), None,
                                    (c.time_s[0],), grid=300)
        assert c.clearance_m[0] <= overall and fine - c.clearance_m[0] <= EXACT_M, case
        polygon = random_polygon(rng, rng.uniform(lo, hi), bool(case % 2))
        flag = bool(rng.random() < 0.3)
        p = polygon_clearances(tc, b, [polygon], [flag])
        overall, fine = sampled_min(traj, polygon_field(polygon, flag), None, (p.time_s[0],),
                                    grid=300)
        assert p.clearance_m[0] <= overall, case
        if overall > 1e-3:  # on the allowed side: exact
            assert fine - p.clearance_m[0] <= EXACT_M, case
        if overall < -1e-3:  # a crossing is never certified positive
            assert p.clearance_m[0] <= 0, case


def test_bad_input_is_refused() -> None:
    traj, report, tc, b = trajectory(np.array([[0.0, 0.0, -10.0], [50.0, 0.0, -10.0]]))
    with pytest.raises(ValueError, match="tau_c"):
        circle_clearances(tc[:, :, :2], b, [[0.0, 0.0]], [1.0], [False])
    with pytest.raises(ValueError, match="breakpoints_s"):
        ceiling_clearance(tc, b[:-1], 10.0)
    with pytest.raises(ValueError, match="radii"):
        circle_clearances(tc, b, [[0.0, 0.0]], [1.0, 2.0], [False])
    with pytest.raises(ValueError, match="V >= 3"):
        polygon_clearances(tc, b, [np.zeros((2, 2))], [False])
    with pytest.raises(ValueError, match="no trajectory segment"):
        corridor_deviations(tc, b, np.zeros(1, int), np.zeros((2, 3)), np.ones((2, 3)))
    empty = circle_clearances(tc, b, np.zeros((0, 2)), [], [])
    assert isinstance(empty, ClosestApproach) and empty.clearance_m.shape == (0,)

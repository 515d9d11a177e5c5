"""Certified clearance to fences and deviation from leg corridors, exact from the polynomials.

Inputs are plain arrays: ascending τ-coefficients `tau_c` `(6, K, 3)` (τ ∈ [0, 1] per segment,
as `quintic.local_to_tau` returns; axes north, east, down in m) and `breakpoints_s` `(K+1,)`.
Circles and polygons are vertical prisms (horizontal geometry only); the ceiling is an altitude
above home (altitude = −down).

Every extremum comes from root isolation of the derivative polynomials (`roots.real_roots`),
evaluated at every candidate (critical points, boundaries where the nearest feature changes,
segment ends), never from sampling; `fence_pruning` leaves to that exact solve only the
(fence, segment) pairs that can hold a fence's closest approach. A certified minimum is
rounded DOWN and a maximum UP by CERTIFICATE_ROUNDING_M, which covers the floating-point error
of the evaluation (≤ 1e-11 m for coordinates up to 100 km) and the skip slack and flat floor
of `distance_extrema` (1e-12 m each): no sample of the trajectory is ever closer to a fence,
or farther from a corridor, than the certificate says.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavplan.trajectory.distance_extrema import (edge_distance_max, extreme_by_column,
                                                 point_distance_extrema, vertical_deviation_max)
from mavplan.trajectory.fence_pruning import PRUNE_SLACK_M, candidate_pairs, track_boxes
from mavplan.trajectory.planar import point_box_distance, point_box_far_distance
from mavplan.trajectory.polygon_fences import PolygonFences
from mavplan.trajectory.roots import deriv, horner, real_roots

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
CERTIFICATE_ROUNDING_M = 1e-9
DEGENERATE_LEG_M = 1e-9  # a leg (or its horizontal part) shorter than this is a point


@dataclass(frozen=True)
class ClosestApproach:
    """One entry per fence `(F,)`.

    clearance_m: certified; positive = at least that far on the allowed side everywhere; ≤ 0
    when the trajectory touches or enters the forbidden side (then −depth: exact for circles
    and the ceiling, a lower bound of −depth for polygons). segment: trajectory segment of the
    closest approach; time_s: its plan time.
    """

    clearance_m: FloatArray
    segment: IntArray
    time_s: FloatArray


@dataclass(frozen=True)
class CorridorDeviation:
    """One entry per leg `(L,)`: the exact largest horizontal distance from the leg's straight
    segment (a 2-D capsule) and the largest |altitude − the leg's altitude at the same
    along-track fraction|, rounded up; and the plan times where they occur."""

    horizontal_m: FloatArray
    vertical_m: FloatArray
    horizontal_time_s: FloatArray
    vertical_time_s: FloatArray


def _track(tau_c: ArrayLike, breakpoints_s: ArrayLike) -> tuple[FloatArray, FloatArray]:
    c = np.ascontiguousarray(tau_c, dtype=float)
    b = np.asarray(breakpoints_s, dtype=float)
    if c.ndim != 3 or c.shape[0] != 6 or c.shape[2] != 3 or c.shape[1] < 1:
        raise ValueError(f"tau_c must be (6, K, 3) with K >= 1, got {c.shape}")
    if b.shape != (c.shape[1] + 1,):
        raise ValueError(f"breakpoints_s must be ({c.shape[1] + 1},), got {b.shape}")
    return c, b


def _plan_time(breakpoints: FloatArray, seg: IntArray, tau: FloatArray) -> FloatArray:
    return breakpoints[seg] + tau * (breakpoints[seg + 1] - breakpoints[seg])


def _closest(value: FloatArray, fence: IntArray, seg: IntArray, tau: FloatArray,
             breakpoints: FloatArray, count: int) -> ClosestApproach:
    """Per fence, the smallest pair value (rounded down) and where it is reached (every
    fence has a pair: `candidate_pairs` keeps the pair of its best known point)."""
    best, at = extreme_by_column(fence, np.arange(fence.size, dtype=float), value, count,
                                 largest=False)
    pick = at.astype(np.intp)
    return ClosestApproach(best - CERTIFICATE_ROUNDING_M, seg[pick],
                           _plan_time(breakpoints, seg[pick], tau[pick]))


def circle_clearances(tau_c: ArrayLike, breakpoints_s: ArrayLike, center_ne_m: ArrayLike,
                      radius_m: ArrayLike, inclusion: ArrayLike) -> ClosestApproach:
    """Clearance to F circular fences: centres `(F, 2)` north, east; radii `(F,)`; inclusion
    `(F,)` (True: stay inside, clearance r − max distance; False: stay outside, min distance −
    r). Exact, negative values included."""
    c, b = _track(tau_c, breakpoints_s)
    centre = np.asarray(center_ne_m, dtype=float).reshape(-1, 2)
    radius = np.asarray(radius_m, dtype=float).reshape(-1)
    inside = np.asarray(inclusion, dtype=bool).reshape(-1)
    count = centre.shape[0]
    if radius.shape != (count,) or inside.shape != (count,):
        raise ValueError(f"{count} centres need {count} radii and inclusion flags")

    def box_bound(f: IntArray, lo: FloatArray, hi: FloatArray, _point: FloatArray) -> FloatArray:
        near = point_box_distance(centre[f, 0], centre[f, 1], lo[:, :2], hi[:, :2])
        far = point_box_far_distance(centre[f, 0], centre[f, 1], lo[:, :2], hi[:, :2])
        return np.where(inside[f], radius[f] - far, near - radius[f])

    def point_value(f: IntArray, points: FloatArray) -> FloatArray:
        d = np.hypot(points[:, 0] - centre[f, 0], points[:, 1] - centre[f, 1])
        return np.where(inside[f], radius[f] - d, d - radius[f])

    fence, seg = candidate_pairs(track_boxes(c), count, box_bound, point_value)
    d_min, t_min, d_max, t_max = point_distance_extrema(c[:, seg, 0], c[:, seg, 1],
                                                        centre[fence, 0], centre[fence, 1])
    value = np.where(inside[fence], radius[fence] - d_max, d_min - radius[fence])
    return _closest(value, fence, seg, np.where(inside[fence], t_max, t_min), b, count)


def polygon_clearances(tau_c: ArrayLike, breakpoints_s: ArrayLike,
                       polygons: Sequence[ArrayLike], inclusion: ArrayLike) -> ClosestApproach:
    """Clearance to P polygon fences: vertices `(V, 2)` north, east per polygon (open ring,
    V ≥ 3, convex or not), inclusion `(P,)`. Exact while the trajectory stays on the allowed
    side; ≤ 0 (a lower bound of −depth) where it touches or crosses (`polygon_fences`)."""
    c, b = _track(tau_c, breakpoints_s)
    fences = PolygonFences.build(polygons, inclusion)
    boxes = track_boxes(c)
    fence, seg = candidate_pairs(boxes, fences.edges.count, fences.box_bound, fences.point_value)
    value, tau = fences.segment_minima(c, boxes, fence, seg)
    return _closest(value, fence, seg, tau, b, fences.edges.count)


def ceiling_clearance(tau_c: ArrayLike, breakpoints_s: ArrayLike, max_alt_m: float
                      ) -> ClosestApproach:
    """Clearance below a ceiling (altitude above home, m): max_alt_m − the exact highest
    altitude, F = 1."""
    c, b = _track(tau_c, breakpoints_s)
    boxes = track_boxes(c)
    # Altitude = −down: the highest point is the smallest down.
    lowest_known = boxes.start[:, 2].min()
    seg = np.flatnonzero(boxes.lo[:, 2] <= lowest_known + PRUNE_SLACK_M)
    down = c[:, seg, 2]
    cols, tau = real_roots(deriv(down))
    m = seg.size
    cols = np.concatenate([np.arange(m), np.arange(m), cols])
    tau = np.concatenate([np.zeros(m), np.ones(m), tau])
    value = float(max_alt_m) + horner(down[:, cols], tau)
    best, at = extreme_by_column(cols, tau, value, m, largest=False)
    return _closest(best, np.zeros(m, np.intp), seg, at, b, 1)


def corridor_deviations(tau_c: ArrayLike, breakpoints_s: ArrayLike, segment_leg: ArrayLike,
                        leg_start_ned_m: ArrayLike, leg_end_ned_m: ArrayLike
                        ) -> CorridorDeviation:
    """Largest deviation of each leg's segments from the leg's straight segment.

    segment_leg `(K,)`: the leg of each segment, −1 for none (a hold); every leg needs a
    segment. leg_start_ned_m, leg_end_ned_m `(L, 3)`. Horizontal: distance from the 2-D
    segment (a capsule; a leg without horizontal extent, e.g. a vertical climb, is its start
    point). Vertical: |down − the leg's down at the along-track fraction λ|, λ the projection
    on the 3-D leg clamped to [0, 1] (for a level leg the horizontal fraction; a vertical leg
    gives the distance outside its altitude range; a zero-length leg is its start point).
    """
    c, b = _track(tau_c, breakpoints_s)
    leg_of = np.asarray(segment_leg).astype(np.intp).reshape(-1)
    start = np.asarray(leg_start_ned_m, dtype=float).reshape(-1, 3)
    end = np.asarray(leg_end_ned_m, dtype=float).reshape(-1, 3)
    legs = start.shape[0]
    if leg_of.shape != (c.shape[1],) or end.shape != start.shape:
        raise ValueError(f"segment_leg must be ({c.shape[1]},) and leg ends ({legs}, 3) both")
    if np.any(leg_of >= legs) or np.any(leg_of < -1):
        raise ValueError(f"segment_leg must be -1 or a leg index below {legs}")
    seg = np.flatnonzero(leg_of >= 0)
    leg = leg_of[seg]
    empty = np.flatnonzero(np.bincount(leg, minlength=legs) == 0)
    if empty.size:
        raise ValueError(f"leg {int(empty[0])} has no trajectory segment")
    s, e = start[leg], end[leg]
    north, east, down = c[:, seg, 0], c[:, seg, 1], c[:, seg, 2]

    span_h = np.hypot(e[:, 0] - s[:, 0], e[:, 1] - s[:, 1])
    flat_h = span_h < DEGENERATE_LEG_M
    tip = np.where(flat_h[:, None], s[:, :2], e[:, :2])
    h_max, h_tau = edge_distance_max(north, east, s[:, 0], s[:, 1], tip[:, 0], tip[:, 1])

    span = e - s
    length2 = (span * span).sum(axis=1)
    point = np.sqrt(length2) < DEGENERATE_LEG_M
    scale = np.where(point, 0.0, 1.0 / np.where(point, 1.0, length2))
    lam = (north * span[:, 0] + east * span[:, 1] + down * span[:, 2]) * scale
    lam[0] -= (s * span).sum(axis=1) * scale
    v_max, v_tau = vertical_deviation_max(down, lam, s[:, 2], np.where(point, s[:, 2], e[:, 2]))
    # A degenerate leg stands for its start point: its own extent bounds the difference.
    h_max = h_max + np.where(flat_h, span_h, 0.0)
    v_max = v_max + np.where(point, np.sqrt(length2), 0.0)

    h_best, h_at = extreme_by_column(leg, np.arange(seg.size, dtype=float), h_max, legs, True)
    v_best, v_at = extreme_by_column(leg, np.arange(seg.size, dtype=float), v_max, legs, True)
    h_at, v_at = h_at.astype(np.intp), v_at.astype(np.intp)
    return CorridorDeviation(h_best + CERTIFICATE_ROUNDING_M, v_best + CERTIFICATE_ROUNDING_M,
                             _plan_time(b, seg[h_at], h_tau[h_at]),
                             _plan_time(b, seg[v_at], v_tau[v_at]))

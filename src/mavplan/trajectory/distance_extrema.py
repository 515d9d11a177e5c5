"""Exact extrema over τ of distances from trajectory segments to points, edges and legs.

Every function takes M polynomial columns: ascending τ-coefficients `(6, M)` of the north and
east (or down) position of the segment each entry belongs to (gathered from the trajectory's
`(6, K, 3)` τ-coefficients), and M geometric features. The distance to a closed segment AB is
piecewise: the perpendicular distance |f| while the along-track fraction λ ∈ [0, 1], the vertex
distance outside. Its extrema lie at the range ends, at critical points of each piece (roots of
f′, degree 4, or of d/dτ |p − A|², degree 9), at piece boundaries (roots of λ and λ − 1) and,
for minima, where f = 0 (a crossing). The candidates come from `roots.real_roots`; the true
(clamped) distance is evaluated at every one, so an extra candidate never spoils the result.

Candidates that cannot matter are skipped: a vertex region whose bound (from the Bernstein
ranges of λ and f on eighths of the segment, and the exact max of |f|) is at most the best
value already found plus
`SKIP_SLACK_M` (the reported value can then be low by at most that; callers round maxima up by
more). Degenerate features (zero-length edges, legs) are points.
"""

from __future__ import annotations

from math import comb

import numpy as np
from numpy.typing import NDArray

from mavplan.trajectory.quintic import small_matmul
from mavplan.trajectory.roots import (bernstein_transform, deriv, horner, pad, poly_mul,
                                     real_roots)
from mavplan.trajectory.planar import point_edge_distance

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
SKIP_SLACK_M = 1e-12  # a skipped region's bound exceeds the value found by at most this
# Derivatives of distances in metres per unit τ below this are flat: the distance changes by
# at most this much over such a sub-interval, whose midpoint then stands for its extremum.
FLAT_FLOOR_M = 1e-12

_PARTS = 8  # sub-intervals of the region bounds


def _part_transform(parts: int) -> FloatArray:
    """`(parts·6, 6)`: ascending quintic coefficients → Bernstein coefficients on each of
    `parts` equal sub-intervals of [0, 1]."""
    blocks = []
    for i in range(parts):
        a, w = i / parts, 1.0 / parts
        shift = np.zeros((6, 6))  # p(a + w·u) in powers of u
        for j in range(6):
            for k in range(j + 1):
                shift[k, j] = comb(j, k) * a ** (j - k) * w**k
        blocks.append(bernstein_transform(5) @ shift)
    return np.ascontiguousarray(np.vstack(blocks))


_PART_BERN = _part_transform(_PARTS)


def _part_ranges(p: FloatArray) -> tuple[FloatArray, FloatArray]:
    """`(parts, M)` lower and upper bounds of quintics `(6, M)` on each sub-interval."""
    b = small_matmul(_PART_BERN, p).reshape(_PARTS, 6, -1)
    return b.min(axis=1), b.max(axis=1)


def _roots(p: FloatArray, flat_floor: float = 0.0) -> tuple[IntArray, FloatArray]:
    """Roots in (0, 1) to full precision: piece boundaries and crossings sit where the
    distance is not flat, so their position matters."""
    return real_roots(p, precise=True, flat_floor=flat_floor)


def extreme_by_column(cols: IntArray, tau: FloatArray, value: FloatArray, m: int,
                      largest: bool) -> tuple[FloatArray, FloatArray]:
    """Per column `(m,)`: the smallest (or largest) candidate value and its τ.

    cols, tau, value: flat candidates; a column without candidates gets ±inf and NaN.
    """
    best = np.full(m, -np.inf if largest else np.inf)
    (np.maximum if largest else np.minimum).at(best, cols, value)
    hit = value == best[cols]
    where = np.full(m, np.nan)
    where[cols[hit]] = tau[hit]
    return best, where


def _with_ends(m: int, cols: IntArray, tau: FloatArray, lo: FloatArray | None = None,
               hi: FloatArray | None = None) -> tuple[IntArray, FloatArray]:
    """Candidates (cols, τ) plus both range ends of every column, roots outside dropped."""
    everyone = np.arange(m)
    start = np.zeros(m) if lo is None else lo
    end = np.ones(m) if hi is None else hi
    keep = (tau >= start[cols]) & (tau <= end[cols])
    return (np.concatenate([everyone, everyone, cols[keep]]),
            np.concatenate([start, end, tau[keep]]))


def _shifted(c: FloatArray, offset: FloatArray) -> FloatArray:
    out = c.copy()
    out[0] -= offset
    return out


def point_distance_extrema(north: FloatArray, east: FloatArray, c_n: FloatArray,
                           c_e: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """(min, τ of min, max, τ of max) over τ ∈ [0, 1] of the horizontal distance to points
    (c_n, c_e) `(M,)`: τ = 0, 1 and the roots of d/dτ ‖p − c‖² (degree 9)."""
    m = north.shape[1]
    d_n, d_e = _shifted(north, c_n), _shifted(east, c_e)
    vertex = poly_mul(d_n, deriv(d_n)) + poly_mul(d_e, deriv(d_e))  # ½ d/dτ ‖p − c‖², (10, M)
    cols, tau = _with_ends(m, *_roots(vertex))
    value = np.hypot(horner(d_n[:, cols], tau), horner(d_e[:, cols], tau))
    low, low_tau = extreme_by_column(cols, tau, value, m, largest=False)
    high, high_tau = extreme_by_column(cols, tau, value, m, largest=True)
    return low, low_tau, high, high_tau


def _edge_polys(north: FloatArray, east: FloatArray, a_n: FloatArray, a_e: FloatArray,
                b_n: FloatArray, b_e: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Perpendicular signed distance f, along-track fraction λ `(6, M)` and edge lengths `(M,)`
    (zero-length edges give f = λ = 0)."""
    l_n, l_e = b_n - a_n, b_e - a_e
    length2 = l_n * l_n + l_e * l_e
    length = np.sqrt(length2)
    d_n, d_e = _shifted(north, a_n), _shifted(east, a_e)
    inv = np.where(length > 0, 1.0 / np.where(length > 0, length, 1.0), 0.0)
    f = (l_n * d_e - l_e * d_n) * inv
    lam = (l_n * d_n + l_e * d_e) * (inv * inv)
    return f, lam, length


def edge_foot_min(north: FloatArray, east: FloatArray, a_n: FloatArray, a_e: FloatArray,
                  b_n: FloatArray, b_e: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Min over τ ∈ [0, 1] of the distance to edges AB `(M,)` at τ = 0, 1 and where f′ = 0.

    With the vertex minima (`point_distance_extrema`) this is the exact minimum of the distance
    to the edge wherever the trajectory does not cross it (a crossing is a zero of f).
    """
    m = north.shape[1]
    f, _, _ = _edge_polys(north, east, a_n, a_e, b_n, b_e)
    cols, tau = _with_ends(m, *_roots(deriv(f), FLAT_FLOOR_M))
    value = point_edge_distance(horner(north[:, cols], tau), horner(east[:, cols], tau),
                                a_n[cols], a_e[cols], b_n[cols], b_e[cols])
    return extreme_by_column(cols, tau, value, m, largest=False)


def edge_crossings(north: FloatArray, east: FloatArray, a_n: FloatArray, a_e: FloatArray,
                   b_n: FloatArray, b_e: FloatArray, tolerance_m: float
                   ) -> tuple[IntArray, FloatArray]:
    """(column, τ) of the zeros of f in (0, 1) that lie on the edge (distance ≤ tolerance_m)."""
    f, _, _ = _edge_polys(north, east, a_n, a_e, b_n, b_e)
    cols, tau = _roots(f, FLAT_FLOOR_M)  # flat: along the edge's line, its midpoint stands
    value = point_edge_distance(horner(north[:, cols], tau), horner(east[:, cols], tau),
                                a_n[cols], a_e[cols], b_n[cols], b_e[cols])
    on = value <= tolerance_m
    return cols[on], tau[on]


def edge_distance_max(north: FloatArray, east: FloatArray, a_n: FloatArray, a_e: FloatArray,
                      b_n: FloatArray, b_e: FloatArray, lo: FloatArray | None = None,
                      hi: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
    """Exact max over τ ∈ [lo, hi] (default [0, 1]) of the distance to closed edges AB `(M,)`.

    Pass 1: range ends and roots of f′ (the perpendicular piece). Pass 2, only where a vertex
    region could hold more (bound √((λ excess·|AB|)² + max f²) above the pass-1 value): roots
    of λ (or λ − 1) and of d/dτ ‖p − A‖² (or B). A zero-length edge is its point A.
    """
    m = north.shape[1]
    f, lam, length = _edge_polys(north, east, a_n, a_e, b_n, b_e)
    cols, tau = _with_ends(m, *_roots(deriv(f), FLAT_FLOOR_M), lo, hi)
    p_n, p_e = horner(north[:, cols], tau), horner(east[:, cols], tau)
    value = point_edge_distance(p_n, p_e, a_n[cols], a_e[cols], b_n[cols], b_e[cols])
    best, best_tau = extreme_by_column(cols, tau, value, m, largest=True)
    f_max = np.zeros(m)
    np.maximum.at(f_max, cols, np.abs(horner(f[:, cols], tau)))
    # Per eighth: how far behind A (or past B) and how far off the line the trajectory can be.
    lam_lo, lam_hi = _part_ranges(lam)
    f_lo, f_hi = _part_ranges(f)
    off = np.minimum(np.maximum(-f_lo, f_hi), f_max)
    reach_a = np.where(lam_lo <= 0, np.hypot(lam_lo * length, off), -np.inf).max(axis=0)
    reach_b = np.where(lam_hi >= 1, np.hypot((lam_hi - 1.0) * length, off), -np.inf).max(axis=0)
    point = length == 0
    need_a = point | (reach_a > best + SKIP_SLACK_M)
    need_b = ~point & (reach_b > best + SKIP_SLACK_M)
    rows_a, rows_b = np.flatnonzero(need_a), np.flatnonzero(need_b)
    if rows_a.size + rows_b.size == 0:
        return best, best_tau
    rows = np.concatenate([rows_a, rows_b])
    v_n = np.concatenate([a_n[rows_a], b_n[rows_b]])
    v_e = np.concatenate([a_e[rows_a], b_e[rows_b]])
    d_n, d_e = _shifted(north[:, rows], v_n), _shifted(east[:, rows], v_e)
    boundary = lam[:, rows].copy()
    boundary[0, rows_a.size:] -= 1.0
    vertex = poly_mul(d_n, deriv(d_n)) + poly_mul(d_e, deriv(d_e))  # (10, R)
    r_cols, r_tau = _roots(np.concatenate([pad(boundary[:, ~point[rows]], 10),
                                               vertex], axis=1))
    # Columns of the stacked call → entries: the λ polynomials of non-point rows, then vertices.
    line_rows = rows[~point[rows]]
    owner = np.concatenate([line_rows, rows])[r_cols]
    start = np.zeros(m) if lo is None else lo
    end = np.ones(m) if hi is None else hi
    keep = (r_tau >= start[owner]) & (r_tau <= end[owner])
    owner, r_tau = owner[keep], r_tau[keep]
    value = point_edge_distance(horner(north[:, owner], r_tau), horner(east[:, owner], r_tau),
                                a_n[owner], a_e[owner], b_n[owner], b_e[owner])
    extra, extra_tau = extreme_by_column(owner, r_tau, value, m, largest=True)
    better = extra > best
    return np.where(better, extra, best), np.where(better, extra_tau, best_tau)


def vertical_deviation_max(down: FloatArray, lam: FloatArray, start_d: FloatArray,
                           end_d: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Exact max over τ ∈ [0, 1] of |down − leg down at the clamped along-track fraction|.

    down, lam: `(6, M)` the segment's down position and the leg's along-track fraction λ(τ)
    (λ ≡ 0 for a zero-length leg); start_d, end_d `(M,)` the leg's end downs. Inside the slab
    g = down − start − λ·(end − start) (critical points: roots of g′); behind the start or past
    the end the value is |down − start| or |down − end| (roots of down′), pieces joined at the
    roots of λ and λ − 1, which pass 2 solves only where such a region could hold more.
    """
    m = down.shape[1]
    rise = end_d - start_d
    g = _shifted(down, start_d) - lam * rise

    def deviation(cols: IntArray, tau: FloatArray) -> FloatArray:
        frac = np.clip(horner(lam[:, cols], tau), 0.0, 1.0)
        return np.abs(horner(down[:, cols], tau) - start_d[cols] - frac * rise[cols])

    cols, tau = _with_ends(m, *_roots(deriv(g), FLAT_FLOOR_M))
    best, best_tau = extreme_by_column(cols, tau, deviation(cols, tau), m, largest=True)
    g_max = np.zeros(m)
    np.maximum.at(g_max, cols, np.abs(horner(g[:, cols], tau)))
    lam_lo, lam_hi = _part_ranges(lam)
    g_lo, g_hi = _part_ranges(g)
    off = np.minimum(np.maximum(-g_lo, g_hi), g_max)
    reach_a = np.where(lam_lo <= 0, off - lam_lo * np.abs(rise), -np.inf).max(axis=0)
    reach_b = np.where(lam_hi >= 1, off + (lam_hi - 1.0) * np.abs(rise), -np.inf).max(axis=0)
    need_a = reach_a > best + SKIP_SLACK_M
    need_b = reach_b > best + SKIP_SLACK_M
    rows = np.flatnonzero(need_a | need_b)
    if rows.size == 0:
        return best, best_tau
    rows_a, rows_b = np.flatnonzero(need_a), np.flatnonzero(need_b)
    boundary = np.concatenate([lam[:, rows_a], _shifted(lam[:, rows_b], np.ones(rows_b.size)),
                               pad(deriv(down[:, rows]), 6)], axis=1)
    owner = np.concatenate([rows_a, rows_b, rows])
    r_cols, r_tau = _roots(boundary)
    owner = owner[r_cols]
    extra, extra_tau = extreme_by_column(owner, r_tau, deviation(owner, r_tau), m, largest=True)
    better = extra > best
    return np.where(better, extra, best), np.where(better, extra_tau, best_tau)

"""Planar (north, east) geometry on plain arrays: points, axis-aligned boxes, line segments
(fence edges, corridor legs) and polygons. Everything broadcasts; metres throughout.

A box is (lo, hi) with lo ≤ hi per axis; an edge is its two end points A, B (a closed segment,
possibly of zero length). Polygons are packed into padded edge arrays (`PackedPolygons`) so that
point and box queries run for every polygon at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PackedPolygons:
    """P polygons as padded edge arrays `(P, V)`, V the largest vertex count.

    Edge j of polygon p runs from (a_n, a_e)[p, j] to (b_n, b_e)[p, j]; a polygon with fewer
    vertices is padded with zero-length edges on its last vertex (they change no distance and
    no crossing count). `valid` marks real edges of non-zero length.
    """

    a_n: FloatArray
    a_e: FloatArray
    b_n: FloatArray
    b_e: FloatArray
    valid: NDArray[np.bool_]
    vertex_count: NDArray[np.intp]

    @property
    def count(self) -> int:
        return self.a_n.shape[0]

    def bounding_boxes(self) -> tuple[FloatArray, FloatArray]:
        """`(P, 2)` lo and hi of each polygon (north, east)."""
        lo = np.stack([np.minimum(self.a_n, self.b_n).min(1),
                       np.minimum(self.a_e, self.b_e).min(1)], 1)
        hi = np.stack([np.maximum(self.a_n, self.b_n).max(1),
                       np.maximum(self.a_e, self.b_e).max(1)], 1)
        return lo, hi


def pack_polygons(polygons: Sequence[ArrayLike]) -> PackedPolygons:
    """Pack `(V_p, 2)` vertex arrays (north, east; open rings, V_p ≥ 3) into `PackedPolygons`."""
    rings = [np.asarray(p, dtype=float) for p in polygons]
    for i, ring in enumerate(rings):
        if ring.ndim != 2 or ring.shape[1] != 2 or ring.shape[0] < 3:
            raise ValueError(f"polygon {i} must be (V, 2) with V >= 3, got {ring.shape}")
        if not np.all(np.isfinite(ring)):
            raise ValueError(f"polygon {i} has a vertex that is not finite")
    width = max((r.shape[0] for r in rings), default=3)
    a = np.zeros((len(rings), width, 2))
    b = np.zeros((len(rings), width, 2))
    for i, ring in enumerate(rings):  # one short loop per polygon to pack; queries are batched
        v = ring.shape[0]
        a[i, :v], b[i, :v] = ring, np.roll(ring, -1, axis=0)
        a[i, v:] = b[i, v:] = ring[-1]
    valid = np.any(a != b, axis=2)
    counts = np.array([r.shape[0] for r in rings], dtype=np.intp)
    return PackedPolygons(a[..., 0], a[..., 1], b[..., 0], b[..., 1], valid, counts)


def point_edge_distance(p_n: ArrayLike, p_e: ArrayLike, a_n: ArrayLike, a_e: ArrayLike,
                        b_n: ArrayLike, b_e: ArrayLike) -> FloatArray:
    """Distance from points to closed segments AB (broadcast); a zero-length AB is a point."""
    l_n, l_e = np.subtract(b_n, a_n), np.subtract(b_e, a_e)
    d_n, d_e = np.subtract(p_n, a_n), np.subtract(p_e, a_e)
    l2 = l_n * l_n + l_e * l_e
    lam = np.clip((d_n * l_n + d_e * l_e) / np.where(l2 > 0, l2, 1.0), 0.0, 1.0)
    return np.hypot(d_n - lam * l_n, d_e - lam * l_e)


def points_inside(p_n: ArrayLike, p_e: ArrayLike, a_n: FloatArray, a_e: FloatArray,
                  b_n: FloatArray, b_e: FloatArray) -> NDArray[np.bool_]:
    """Crossing-number point-in-polygon: points `(..., 1)` against edges `(..., V)` → `(...)`.

    A point on the boundary may fall either way; callers only ask away from the boundary.
    """
    straddles = (a_n > p_n) != (b_n > p_n)  # zero-length and horizontal edges never straddle
    rise = np.where(straddles, b_n - a_n, 1.0)
    crossing_e = a_e + (p_n - a_n) * (b_e - a_e) / rise
    return (np.count_nonzero(straddles & (p_e < crossing_e), axis=-1) % 2) == 1


def point_box_distance(p_n: ArrayLike, p_e: ArrayLike, lo: FloatArray, hi: FloatArray
                       ) -> FloatArray:
    """Distance from points to boxes (lo, hi `(..., 2)`); 0 inside."""
    d_n = np.maximum(np.maximum(lo[..., 0] - p_n, np.subtract(p_n, hi[..., 0])), 0.0)
    d_e = np.maximum(np.maximum(lo[..., 1] - p_e, np.subtract(p_e, hi[..., 1])), 0.0)
    return np.hypot(d_n, d_e)


def point_box_far_distance(p_n: ArrayLike, p_e: ArrayLike, lo: FloatArray, hi: FloatArray
                           ) -> FloatArray:
    """Largest distance from points to any point of boxes (the farthest corner)."""
    d_n = np.maximum(np.abs(np.subtract(p_n, lo[..., 0])), np.abs(np.subtract(p_n, hi[..., 0])))
    d_e = np.maximum(np.abs(np.subtract(p_e, lo[..., 1])), np.abs(np.subtract(p_e, hi[..., 1])))
    return np.hypot(d_n, d_e)


def box_edge_lower_bound(lo: FloatArray, hi: FloatArray, a_n: FloatArray, a_e: FloatArray,
                         b_n: FloatArray, b_e: FloatArray) -> FloatArray:
    """Lower bound of the distance between boxes (lo, hi `(..., 1, 2)`) and edges `(..., V)`.

    The larger of the distance to the edge's own bounding box and the distance to its line
    (when the whole box is on one side of it). 0 where the box may touch the edge.
    """
    lo_n, lo_e, hi_n, hi_e = lo[..., 0], lo[..., 1], hi[..., 0], hi[..., 1]
    gap_n = np.maximum(np.maximum(np.minimum(a_n, b_n) - hi_n, lo_n - np.maximum(a_n, b_n)), 0.0)
    gap_e = np.maximum(np.maximum(np.minimum(a_e, b_e) - hi_e, lo_e - np.maximum(a_e, b_e)), 0.0)
    l_n, l_e = b_n - a_n, b_e - a_e
    length = np.hypot(l_n, l_e)
    # Signed distance to the line, linear in the point: over the box it spans centre ± reach.
    centre = (l_n * (0.5 * (lo_e + hi_e) - a_e) - l_e * (0.5 * (lo_n + hi_n) - a_n))
    reach = 0.5 * (np.abs(l_n) * (hi_e - lo_e) + np.abs(l_e) * (hi_n - lo_n))
    line = np.maximum(np.abs(centre) - reach, 0.0) / np.where(length > 0, length, 1.0)
    return np.maximum(np.hypot(gap_n, gap_e), np.where(length > 0, line, 0.0))


def box_edge_upper_bound(lo: FloatArray, hi: FloatArray, a_n: FloatArray, a_e: FloatArray,
                         b_n: FloatArray, b_e: FloatArray) -> FloatArray:
    """Largest distance from any point of boxes (lo, hi `(..., 1, 2)`) to edges `(..., V)`.

    The distance to a segment is convex, so its maximum over a box is at a corner.
    """
    corners = [(lo[..., 0], lo[..., 1]), (lo[..., 0], hi[..., 1]), (hi[..., 0], lo[..., 1]),
               (hi[..., 0], hi[..., 1])]
    return np.maximum.reduce([point_edge_distance(n, e, a_n, a_e, b_n, b_e) for n, e in corners])

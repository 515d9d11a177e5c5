"""Polygon fences (vertical prisms): the signed horizontal clearance s and its minimum.

s = D on the allowed side (outside an exclusion polygon, inside an inclusion one) and −D on
the forbidden side, D the distance to the boundary (the closest closed edge). Along a piece of
trajectory that never touches the boundary the side is constant, so one point-in-polygon test
gives it ("no crossing" is proved by the roots of each edge's perpendicular distance f, the
only places where the trajectory can meet an edge).

Per segment (`PolygonFences.segment_minima`):
- no contact, allowed side: the exact min of D, over the vertices' distance minima and the
  edges' perpendicular minima (`distance_extrema`);
- no contact, forbidden side: −(min over edges of the exact max distance to that edge), a
  certified lower bound of s (−D ≥ −D_edge for every edge);
- contact: the segment is cut at its contacts; s ≥ 0 on allowed pieces touching the boundary,
  forbidden pieces give the same bound as above over their own τ range. So a crossing always
  reports s ≤ 0, and the value is exact whenever the trajectory stays on the allowed side.
Features whose box bound is above a value already reached on the segment are skipped.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavplan.trajectory.distance_extrema import (edge_crossings, edge_distance_max,
                                                 edge_foot_min, extreme_by_column,
                                                 point_distance_extrema)
from mavplan.trajectory.fence_pruning import PRUNE_SLACK_M, TrackBoxes
from mavplan.trajectory.planar import (PackedPolygons, box_edge_lower_bound,
                                       box_edge_upper_bound, pack_polygons, point_box_distance,
                                       point_edge_distance, points_inside)
from mavplan.trajectory.quintic import small_matmul

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
TOUCH_M = 1e-6  # a box nearer an edge than this may touch it (solved exactly)
CONTACT_M = 1e-9  # the trajectory is on the boundary where D is at most this
_SAMPLE_TAU = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
_SAMPLE_BASIS = _SAMPLE_TAU[:, None] ** np.arange(6)  # (5, 6) monomials at the samples
_PIECE_FRACTIONS = np.array([0.25, 0.5, 0.75])


@dataclass(frozen=True)
class PolygonFences:
    """P polygon fences: packed edges, inclusion flags `(P,)`, bounding boxes `(P, 2)`."""

    edges: PackedPolygons
    inclusion: NDArray[np.bool_]
    box_lo: FloatArray
    box_hi: FloatArray

    @classmethod
    def build(cls, polygons: Sequence[ArrayLike], inclusion: ArrayLike) -> PolygonFences:
        edges = pack_polygons(polygons)
        flags = np.asarray(inclusion, dtype=bool).reshape(-1)
        if flags.size != edges.count:
            raise ValueError(f"{edges.count} polygons but {flags.size} inclusion flags")
        return cls(edges, flags, *edges.bounding_boxes())

    def _edges_of(self, fence: IntArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        e = self.edges
        return e.a_n[fence], e.a_e[fence], e.b_n[fence], e.b_e[fence]

    def distance_and_side(self, fence: IntArray, p_n: FloatArray, p_e: FloatArray
                          ) -> tuple[FloatArray, NDArray[np.bool_]]:
        """D and "inside" at points `(P, S)` of polygons fence `(P,)`."""
        a_n, a_e, b_n, b_e = (x[:, None, :] for x in self._edges_of(fence))
        q_n, q_e = p_n[..., None], p_e[..., None]
        return (point_edge_distance(q_n, q_e, a_n, a_e, b_n, b_e).min(axis=-1),
                points_inside(q_n, q_e, a_n, a_e, b_n, b_e))

    def point_value(self, fence: IntArray, points: FloatArray) -> FloatArray:
        """s at points `(P, 3)` (north, east, down)."""
        d, inside = self.distance_and_side(fence, points[:, :1], points[:, 1:2])
        return np.where(inside[:, 0] == self.inclusion[fence], d[:, 0], -d[:, 0])

    def box_bound(self, fence: IntArray, lo: FloatArray, hi: FloatArray, point: FloatArray
                  ) -> FloatArray:
        """Lower bound of s over boxes `(P, 3)` holding a connected piece of trajectory that
        passes through `point` `(P, 3)`."""
        below = np.maximum(self.box_lo[fence] - hi[:, :2], lo[:, :2] - self.box_hi[fence])
        gap = np.hypot(*np.maximum(below, 0.0).T)
        out = np.empty(fence.size)
        # Clear of an exclusion polygon's bounding box: outside it, at least that far away.
        clear = (gap > TOUCH_M) & ~self.inclusion[fence]
        out[clear] = gap[clear]
        rows = np.flatnonzero(~clear)
        f = fence[rows]
        edges = self._edges_of(f)
        box = (lo[rows, None, :2], hi[rows, None, :2])
        lower = box_edge_lower_bound(*box, *edges).min(axis=1)
        upper = box_edge_upper_bound(*box, *edges).min(axis=1)
        inside = points_inside(point[rows, :1], point[rows, 1:2], *edges)
        allowed = (lower > TOUCH_M) & (inside == self.inclusion[f])
        out[rows] = np.where(allowed, lower, -upper)
        return out

    def segment_minima(self, tau_c: FloatArray, boxes: TrackBoxes, fence: IntArray,
                       seg: IntArray) -> tuple[FloatArray, FloatArray]:
        """Certified lower bound of s `(M,)` over each (fence, segment) pair (exact on the
        allowed side, module docstring) and the τ where it is reached."""
        m = fence.size
        north, east = tau_c[:, seg, 0], tau_c[:, seg, 1]
        a_n, a_e, b_n, b_e = self._edges_of(fence)
        valid = self.edges.valid[fence]
        lo, hi = boxes.lo[seg, None, :2], boxes.hi[seg, None, :2]
        edge_lower = box_edge_lower_bound(lo, hi, a_n, a_e, b_n, b_e)  # (M, V)
        s_n, s_e = small_matmul(_SAMPLE_BASIS, north).T, small_matmul(_SAMPLE_BASIS, east).T
        dist, inside = self.distance_and_side(fence, s_n, s_e)  # (M, 5)

        # Contacts: zeros of f on the edge, and segment ends on the boundary.
        pair, edge = np.nonzero(valid & (edge_lower <= TOUCH_M))
        c_cols, c_tau = edge_crossings(north[:, pair], east[:, pair], a_n[pair, edge],
                                       a_e[pair, edge], b_n[pair, edge], b_e[pair, edge], CONTACT_M)
        start_on = np.flatnonzero(dist[:, 0] <= CONTACT_M)
        end_on = np.flatnonzero(dist[:, -1] <= CONTACT_M)
        contact_pair = np.concatenate([pair[c_cols], start_on, end_on])
        contact_tau = np.concatenate([c_tau, np.zeros(start_on.size), np.ones(end_on.size)])
        touched = np.zeros(m, bool)
        touched[contact_pair] = True

        value, where = np.empty(m), np.empty(m)
        free = np.flatnonzero(~touched)
        side_sample = np.argmax(dist[free], axis=1)  # the sample farthest from the boundary
        allowed = inside[free, side_sample] == self.inclusion[fence[free]]
        ok, bad = free[allowed], free[~allowed]
        value[ok], where[ok] = self._allowed_minima(north, east, fence, ok, dist, edge_lower,
                                                    boxes.lo[seg], boxes.hi[seg])
        depth, where[bad] = self._depths(north, east, fence, bad, np.zeros(bad.size),
                                         np.ones(bad.size))
        value[bad] = -depth
        hit = np.flatnonzero(touched)
        value[hit], where[hit] = self._contact_minima(north, east, fence, hit, contact_pair,
                                                      contact_tau)
        return value, where

    def _allowed_minima(self, north: FloatArray, east: FloatArray, fence: IntArray,
                        rows: IntArray, dist: FloatArray, edge_lower: FloatArray,
                        lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Exact min of D on pairs `rows` that stay on the allowed side without contact."""
        n = rows.size
        sample = np.argmin(dist[rows], axis=1)
        upper = dist[rows, sample]
        f = fence[rows]
        a_n, a_e, b_n, b_e = self._edges_of(f)
        width = a_n.shape[1]
        level = upper[:, None] + PRUNE_SLACK_M
        is_vertex = np.arange(width) < self.edges.vertex_count[f][:, None]
        near_vertex = is_vertex & (point_box_distance(a_n, a_e, lo[rows, None, :2],
                                                      hi[rows, None, :2]) <= level)
        vr, vj = np.nonzero(near_vertex)
        v_min, v_tau, _, _ = point_distance_extrema(north[:, rows[vr]], east[:, rows[vr]],
                                                    a_n[vr, vj], a_e[vr, vj])
        er, ej = np.nonzero(self.edges.valid[f] & (edge_lower[rows] <= level))
        e_min, e_tau = edge_foot_min(north[:, rows[er]], east[:, rows[er]], a_n[er, ej],
                                     a_e[er, ej], b_n[er, ej], b_e[er, ej])
        return extreme_by_column(np.concatenate([np.arange(n), vr, er]),
                                 np.concatenate([_SAMPLE_TAU[sample], v_tau, e_tau]),
                                 np.concatenate([upper, v_min, e_min]), n, largest=False)

    def _depths(self, north: FloatArray, east: FloatArray, fence: IntArray, rows: IntArray,
                lo: FloatArray, hi: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Upper bound of D over τ ∈ [lo, hi] of pairs `rows` (pieces on the forbidden side):
        the smallest, over the edges, exact max distance to one edge; and where that is."""
        f = fence[rows]
        pr, pj = np.nonzero(self.edges.valid[f])
        a_n, a_e, b_n, b_e = (x[pr, pj] for x in self._edges_of(f))
        d_max, d_tau = edge_distance_max(north[:, rows[pr]], east[:, rows[pr]], a_n, a_e, b_n,
                                         b_e, lo[pr], hi[pr])
        return extreme_by_column(pr, d_tau, d_max, rows.size, largest=False)

    def _contact_minima(self, north: FloatArray, east: FloatArray, fence: IntArray,
                        rows: IntArray, contact_pair: IntArray, contact_tau: FloatArray
                        ) -> tuple[FloatArray, FloatArray]:
        """Pairs `rows` touching the boundary: 0, or −(deepest forbidden piece's bound)."""
        n = rows.size
        local = np.full(fence.size, -1)
        local[rows] = np.arange(n)
        # Pieces between consecutive cuts (contacts, 0 and 1) of each pair.
        owner = np.concatenate([local[contact_pair], np.arange(n), np.arange(n)])
        cut = np.concatenate([contact_tau, np.zeros(n), np.ones(n)])
        order = np.lexsort((cut, owner))
        owner, cut = owner[order], cut[order]
        first_contact = np.full(n, np.nan)
        np.fmin.at(first_contact, local[contact_pair], contact_tau)
        same = (owner[1:] == owner[:-1]) & (cut[1:] > cut[:-1])
        piece_owner, lo, hi = owner[:-1][same], cut[:-1][same], cut[1:][same]
        # Side of each piece at its sample farthest from the boundary.
        t = lo[:, None] + (hi - lo)[:, None] * _PIECE_FRACTIONS  # (Q, 3)
        pairs = rows[piece_owner]
        basis = t[..., None] ** np.arange(6)  # (Q, 3, 6)
        p_n = np.einsum("qsj,jq->qs", basis, north[:, pairs])
        p_e = np.einsum("qsj,jq->qs", basis, east[:, pairs])
        dist, inside = self.distance_and_side(fence[pairs], p_n, p_e)
        best = np.argmax(dist, axis=1)
        q = np.arange(best.size)
        forbidden = (dist[q, best] > CONTACT_M) & (inside[q, best] != self.inclusion[fence[pairs]])
        bad = np.flatnonzero(forbidden)
        depth, depth_tau = self._depths(north, east, fence, pairs[bad], lo[bad], hi[bad])
        deepest, deepest_tau = extreme_by_column(piece_owner[bad], depth_tau, depth, n,
                                                 largest=True)
        inside_depth = deepest > 0
        return (np.where(inside_depth, -deepest, 0.0),
                np.where(inside_depth, deepest_tau, first_contact))

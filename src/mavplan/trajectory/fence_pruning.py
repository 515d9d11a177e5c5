"""Which (fence, segment) pairs can hold a fence's closest approach: Bernstein boxes, two levels.

A fence's clearance is the minimum over the trajectory of a signed value s (how far on the
allowed side). Each segment lies in the box of its Bernstein coefficients (convex hull
property; one de Casteljau split makes the box tighter), and each block of BLOCK consecutive
segments in the union of their boxes. A caller gives a lower bound of s over a box and s at
real points. Level 1 bounds every (fence, block) pair and takes an upper bound of the minimum
from the points of the most promising block; level 2 bounds the segments of the blocks that
survive and tightens the upper bound with their start points. Only pairs whose lower bound
reaches the upper bound (plus PRUNE_SLACK_M, against rounding) are left for the exact solve;
any other pair's minimum is larger than a value the trajectory really takes, so it cannot be
the closest approach and the exact answer does not depend on the pruning.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mavplan.trajectory.quintic import small_matmul
from mavplan.trajectory.roots import halving_transforms, bernstein_transform

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
BLOCK = 32  # segments per block of the first pruning level
PRUNE_SLACK_M = 1e-6
_LEFT5, _RIGHT5 = (half @ bernstein_transform(5) for half in halving_transforms(5))
_SPLIT5 = np.ascontiguousarray(np.vstack([_LEFT5, _RIGHT5]))  # (12, 6) τ-coefficients → both halves

# (fence (P,), box lo (P, 3), box hi (P, 3), a trajectory point in the box (P, 3)) → (P,) lower
# bound of s over the box; and (fence (P,), points (P, 3)) → (P,) s at the points.
BoxBound = Callable[[IntArray, FloatArray, FloatArray, FloatArray], FloatArray]
PointValue = Callable[[IntArray, FloatArray], FloatArray]


@dataclass(frozen=True)
class TrackBoxes:
    """Boxes of a trajectory: per segment `(K, 3)`, per block `(B, 3)` (north, east, down, m).

    start: `(K+1, 3)` position at the start of every segment and at the end of the last.
    block_first: `(B,)` first segment of each block.
    """

    lo: FloatArray
    hi: FloatArray
    start: FloatArray
    block_lo: FloatArray
    block_hi: FloatArray
    block_first: IntArray

    @property
    def segment_count(self) -> int:
        return self.lo.shape[0]


def track_boxes(tau_c: FloatArray) -> TrackBoxes:
    """Boxes of the ascending τ-coefficients `(6, K, 3)`."""
    k = tau_c.shape[1]
    halves = small_matmul(_SPLIT5, np.ascontiguousarray(tau_c).reshape(6, -1))  # (12, 3K)
    lo = halves.min(axis=0).reshape(k, 3)
    hi = halves.max(axis=0).reshape(k, 3)
    start = np.concatenate([tau_c[0], tau_c.sum(axis=0)[-1:]])
    first = np.arange(0, k, BLOCK)
    return TrackBoxes(lo, hi, start, np.minimum.reduceat(lo, first, axis=0),
                      np.maximum.reduceat(hi, first, axis=0), first)


def candidate_pairs(boxes: TrackBoxes, fence_count: int, box_bound: BoxBound,
                    point_value: PointValue) -> tuple[IntArray, IntArray]:
    """(fence, segment) pairs `(M,)` that may hold each fence's minimum of s (module docstring);
    every fence keeps at least the pair of its best known point."""
    k, nb = boxes.segment_count, boxes.block_first.size
    if fence_count == 0 or k == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    fence = np.repeat(np.arange(fence_count), nb)
    block = np.tile(np.arange(nb), fence_count)
    first = boxes.block_first[block]
    bound = box_bound(fence, boxes.block_lo[block], boxes.block_hi[block],
                      boxes.start[first]).reshape(fence_count, nb)
    # Upper bound from the start points of the most promising block of each fence.
    best = boxes.block_first[np.argmin(bound, axis=1)]
    probe = np.minimum(best[:, None] + np.arange(BLOCK + 1), k)  # (F, BLOCK+1) start indices
    probe_fence = np.repeat(np.arange(fence_count), BLOCK + 1)
    upper = point_value(probe_fence, boxes.start[probe.ravel()]).reshape(fence_count, -1).min(1)
    keep_f, keep_b = np.nonzero(bound <= upper[:, None] + PRUNE_SLACK_M)
    # Expand surviving blocks to their segments.
    first = boxes.block_first[keep_b]
    size = np.minimum(first + BLOCK, k) - first
    fence = np.repeat(keep_f, size)
    seg = np.repeat(first - np.cumsum(size) + size, size) + np.arange(size.sum())
    bound = box_bound(fence, boxes.lo[seg], boxes.hi[seg], boxes.start[seg])
    np.minimum.at(upper, fence, point_value(fence, boxes.start[seg]))
    keep = bound <= upper[fence] + PRUNE_SLACK_M
    return fence[keep], seg[keep]

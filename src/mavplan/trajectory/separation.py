"""Certified separation between vehicles' trajectories, exact from the polynomials.

`Tracks` holds N vehicles' piecewise-quintic trajectories on one time axis (fleet time, s) in
one local NED frame (m). Before its start a vehicle rests at its first point and after its end
at its last point: `stack_tracks` adds those rests as constant segments, so every track covers
the whole horizon [T0, T1] (outside it everybody rests and no distance changes).

For a pair (A, B), h(t) = ‖ne_B(t) − ne_A(t)‖ is the horizontal and |Δd(t)| = |d_B − d_A| the
vertical distance. Two exact minima:
- `closest_approaches`: the smallest h over the times when |Δd| ≤ V (all times without V);
- `vertical_separations`: the smallest |Δd| over the times when h ≤ H.
A conflict of a rule (H, V) is a time when h < H and |Δd| < V. There is none exactly when the
closest approach is at least H, or the vertical separation within H is at least V (the closed
sets ≤ only add instants of exact tangency: a certificate can be lower for them, never
higher). That is how `fleet.schedule` certifies a pair: the first minimum for every pair,
the second only for the pairs horizontally closer than H.

Method. The two tracks' breakpoints cut the horizon into intervals on which each track is one
quintic; over an interval their difference, reparametrised to σ ∈ [0, 1], is a quintic per axis.
On the closed set where the constraint holds, the minimum is at an end of the interval, at a
boundary of the set (a root of Δd ∓ V, or of h² − H², degree 10) or at a critical point (a
root of d/dσ h², degree 9; or of d/dσ Δd, or a zero of Δd): every candidate comes from
`roots.real_roots` and is evaluated, never sampled.

Pruning, as in `fence_pruning` (only pieces whose lower bound exceeds a value the pair really
takes are dropped, so every pair's minimum stays exact, not only the conflicting ones):
1. windows: the horizon is cut into equal windows and each track gets a box per window (the
   Bernstein boxes of its pieces in the window). A (pair, window) is kept while its lower bound
   (from the gap of the two boxes; +inf where the constraint cannot hold) is within the pair's
   upper bound, the smallest value at common sample times where the constraint surely holds
   (by TOLERANCE_M).
2. intervals of the kept windows: the two segments' boxes, then the box of the difference
   quintic itself (one de Casteljau split), whose end values tighten the upper bound.
3. the exact solve above on what is left.

Certified minima are rounded down by `clearance.CERTIFICATE_ROUNDING_M`, which covers the
rounding of the reparametrisation and evaluation (≤ 1e-10 m for coordinates up to 100 km) and
the flat floors of the critical points (≤ 1e-10 m); a candidate within TOLERANCE_M outside its
constraint still counts (conservative). No sample of the two trajectories is ever closer than
the certificate says.

`track_positions` and `sampled_separations` evaluate the same tracks on a time grid, a separate
code path: the dense-sampling reference the tests and the benchmark compare against.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavplan.trajectory.clearance import CERTIFICATE_ROUNDING_M
from mavplan.trajectory.fence_pruning import PRUNE_SLACK_M
from mavplan.trajectory.quintic import small_matmul
from mavplan.trajectory.roots import (bernstein_transform, deriv, halving_transforms, horner,
                                      poly_mul, real_roots)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
# A candidate within this of |Δd| = V counts as vertically close (a root of Δd ∓ V is found to
# rounding level); an upper-bound sample must be this far inside, so it is surely close.
TOLERANCE_M = 1e-9
# |d/dσ h²| below this (m²) over a sub-interval is flat: h changes there by at most
# √FLAT_FLOOR_M2 = 1e-10 m, and the sub-interval's midpoint stands for its minimum; likewise
# |d/dσ Δd| below FLAT_FLOOR_M (m).
FLAT_FLOOR_M2 = 1e-20
FLAT_FLOOR_M = 1e-12
MAX_WINDOWS = 256          # windows of the first pruning level
WINDOW_SEGMENTS = 4        # a window spans about this many of an average track's segments
SAMPLES_PER_WINDOW = 4     # common sample times per window for the first upper bounds
_CHUNK_CELLS = 1 << 21     # (pair × window or sample) cells per vectorised block
_LEFT5, _RIGHT5 = (half @ bernstein_transform(5) for half in halving_transforms(5))
_SPLIT5 = np.ascontiguousarray(np.vstack([_LEFT5, _RIGHT5]))  # (12, 6): coefficients → halves


@dataclass(frozen=True)
class Tracks:
    """N tracks on one time axis, each covering the horizon [start_s, end_s] without gaps.

    segment_start_s, segment_end_s: `(S,)` fleet time of every segment, S = Σ K_i, track by
    track in time order; tau_c: `(6, S, 3)` ascending τ-coefficients (τ ∈ [0, 1] over each
    segment; north, east, down in m); first_segment: `(N+1,)` track i owns segments
    first_segment[i] : first_segment[i+1].
    """

    segment_start_s: FloatArray
    segment_end_s: FloatArray
    tau_c: FloatArray
    first_segment: IntArray

    @property
    def count(self) -> int:
        return self.first_segment.size - 1

    @property
    def start_s(self) -> float:
        return float(self.segment_start_s[0])

    @property
    def end_s(self) -> float:
        return float(self.segment_end_s[self.first_segment[1] - 1])

    def track_of_segment(self) -> IntArray:
        """`(S,)` the track owning each segment."""
        return np.repeat(np.arange(self.count), np.diff(self.first_segment))


def stack_tracks(tau_coefficients: Sequence[ArrayLike], breakpoints_s: Sequence[ArrayLike],
                 start_s: ArrayLike) -> Tracks:
    """Tracks of N plans: ascending τ-coefficients `(6, K_i, 3)` (one frame for all), plan
    breakpoints `(K_i+1,)` from 0, and the fleet time `(N,)` at which each plan starts.

    Each track rests at its first point from the earliest start and at its last point until
    the latest end (constant segments, added where they have a positive length)."""
    starts = np.asarray(start_s, dtype=float).reshape(-1)
    if not (len(tau_coefficients) == len(breakpoints_s) == starts.size >= 1):
        raise ValueError("need as many coefficient arrays, breakpoints and start times, >= 1")
    coefficients = [np.asarray(c, dtype=float) for c in tau_coefficients]
    times = [np.asarray(b, dtype=float) + s for b, s in zip(breakpoints_s, starts)]
    for i, (c, b) in enumerate(zip(coefficients, times)):
        if c.ndim != 3 or c.shape[0] != 6 or c.shape[2] != 3 or b.shape != (c.shape[1] + 1,):
            raise ValueError(f"track {i}: tau_c must be (6, K, 3) and breakpoints (K+1,), "
                             f"got {c.shape} and {b.shape}")
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(b)) and np.all(np.diff(b) > 0)):
            raise ValueError(f"track {i}: coefficients must be finite and breakpoints finite "
                             "and strictly increasing")
    horizon_start = min(float(b[0]) for b in times)
    horizon_end = max(float(b[-1]) for b in times)
    pieces_c, pieces_t0, pieces_t1, counts = [], [], [], []
    for c, b in zip(coefficients, times):  # one short step per track, not per segment
        first, last = c[:, :1].copy(), c[:, -1:].copy()
        first[1:] = 0.0
        last[0], last[1:] = last.sum(axis=0), 0.0
        c_parts, t0_parts, t1_parts = [c], [b[:-1]], [b[1:]]
        if b[0] > horizon_start:
            c_parts.insert(0, first)
            t0_parts.insert(0, np.array([horizon_start]))
            t1_parts.insert(0, b[:1])
        if b[-1] < horizon_end:
            c_parts.append(last)
            t0_parts.append(b[-1:])
            t1_parts.append(np.array([horizon_end]))
        pieces_c.append(np.concatenate(c_parts, axis=1))
        pieces_t0.append(np.concatenate(t0_parts))
        pieces_t1.append(np.concatenate(t1_parts))
        counts.append(pieces_t0[-1].size)
    return Tracks(np.concatenate(pieces_t0), np.concatenate(pieces_t1),
                  np.ascontiguousarray(np.concatenate(pieces_c, axis=1)),
                  np.concatenate([[0], np.cumsum(counts)]).astype(np.intp))


@dataclass(frozen=True)
class ClosestApproach:
    """One entry per pair `(P,)`: the certified minimum of one distance (rounded down) and
    the other distance and the fleet time where it is reached; +inf, NaN, NaN for a pair
    whose constraint never holds (or, with a cap, whose minimum is not below it)."""

    horizontal_m: FloatArray
    vertical_m: FloatArray
    time_s: FloatArray


def reparametrised(tau_c: FloatArray, alpha: FloatArray, beta: FloatArray) -> FloatArray:
    """Ascending coefficients in σ of p(α + β·σ) for ascending quintics p `(6, M, A)` and
    `(M,)` offsets α and scales β (a Taylor shift by α, then powers of β)."""
    q = np.array(tau_c, dtype=float, copy=True)
    a = alpha[:, None]
    for i in range(5):  # Horner's synthetic division: 15 vector steps
        for j in range(4, i - 1, -1):
            q[j] += a * q[j + 1]
    scale = np.ones_like(beta)
    for m in range(1, 6):
        scale = scale * beta
        q[m] *= scale[:, None]
    return q


def _split_boxes(c: FloatArray) -> tuple[FloatArray, FloatArray]:
    """`(M, A)` lower and upper bounds of ascending quintics `(6, M, A)` on [0, 1]: the
    Bernstein coefficients of both halves (convex hull property)."""
    m, axes = c.shape[1], c.shape[2]
    halves = small_matmul(_SPLIT5, np.ascontiguousarray(c).reshape(6, -1))
    return halves.min(axis=0).reshape(m, axes), halves.max(axis=0).reshape(m, axes)


def _box_gaps(lo_a: FloatArray, hi_a: FloatArray, lo_b: FloatArray, hi_b: FloatArray
              ) -> FloatArray:
    """`(..., 3)` per-axis gaps (≥ 0) between boxes `(..., 3)`."""
    return np.maximum(np.maximum(lo_a - hi_b, lo_b - hi_a), 0.0)


@dataclass(frozen=True)
class _Objective:
    """What is minimised per pair: the horizontal distance h subject to |Δd| ≤ limit
    (`vertical` False; no limit: unconstrained), or |Δd| subject to h ≤ limit (`vertical`
    True). limit: `(P,)` per pair, or None."""

    vertical: bool
    limit: FloatArray | None

    def split(self, h: FloatArray, z: FloatArray) -> tuple[FloatArray, FloatArray]:
        return (z, h) if self.vertical else (h, z)

    def bound(self, gaps: FloatArray, limit: FloatArray | None) -> FloatArray:
        """Lower bound of the objective over boxes with per-axis `gaps` `(..., 3)`; +inf
        where the constraint cannot hold in them. `limit`: the pairs' limits, broadcastable."""
        value, other = self.split(np.hypot(gaps[..., 0], gaps[..., 1]), gaps[..., 2])
        if limit is not None:
            value = np.where(other > limit, np.inf, value)
        return value

    def at(self, diff: FloatArray, limit: FloatArray | None, tolerance: float) -> FloatArray:
        """The objective at real differences `(..., 3)`; +inf where the constraint is broken
        by more than `tolerance` (< 0: only points surely inside, for upper bounds)."""
        value, other = self.split(np.hypot(diff[..., 0], diff[..., 1]), np.abs(diff[..., 2]))
        if limit is not None:
            value = np.where(other > limit + tolerance, np.inf, value)
        return value


@dataclass(frozen=True)
class _Windows:
    """Window grid `(W+1,)` edges; per (track, window) `(N, W, 3)` boxes and the first and
    last segment `(N, W)` with a positive-length part in the window."""

    edges: FloatArray
    lo: FloatArray
    hi: FloatArray
    first: IntArray
    last: IntArray


def _windows(tracks: Tracks, count: int) -> _Windows:
    t0, t1 = tracks.start_s, tracks.end_s
    edges = t0 + (t1 - t0) * np.arange(count + 1) / count
    edges[-1] = t1
    s0, s1 = tracks.segment_start_s, tracks.segment_end_s
    w_lo = np.clip(np.searchsorted(edges, s0, side="right") - 1, 0, count - 1)
    w_hi = np.clip(np.searchsorted(edges, s1, side="left") - 1, 0, count - 1)
    w_hi = np.maximum(w_hi, w_lo)
    span = w_hi - w_lo + 1
    seg = np.repeat(np.arange(s0.size), span)
    window = w_lo[seg] + np.arange(seg.size) - np.repeat(np.cumsum(span) - span, span)
    c0 = np.maximum(s0[seg], edges[window])
    c1 = np.minimum(s1[seg], edges[window + 1])
    duration = s1[seg] - s0[seg]
    part = reparametrised(tracks.tau_c[:, seg], (c0 - s0[seg]) / duration, (c1 - c0) / duration)
    lo, hi = _split_boxes(part)
    # Entries run track by track, segment by segment, windows ascending: sorted by cell.
    cell = tracks.track_of_segment()[seg] * count + window
    starts = np.flatnonzero(np.r_[True, cell[1:] != cell[:-1]])
    n = tracks.count
    if starts.size != n * count:
        raise ValueError("every track must cover the whole horizon")
    ends = np.r_[starts[1:], cell.size] - 1
    return _Windows(edges, np.minimum.reduceat(lo, starts).reshape(n, count, 3),
                    np.maximum.reduceat(hi, starts).reshape(n, count, 3),
                    seg[starts].reshape(n, count), seg[ends].reshape(n, count))


def track_positions(tracks: Tracks, times_s: ArrayLike) -> FloatArray:
    """`(N, T, 3)` position of every track at fleet times `(T,)` within the horizon (Horner on
    each segment's τ-coefficients; times outside the horizon are held at its ends)."""
    t = np.clip(np.asarray(times_s, dtype=float).reshape(-1), tracks.start_s, tracks.end_s)
    out = np.empty((tracks.count, t.size, 3))
    for i in range(tracks.count):  # one search per track, vectorised over the times
        lo, hi = tracks.first_segment[i], tracks.first_segment[i + 1]
        seg = lo + np.clip(np.searchsorted(tracks.segment_start_s[lo:hi], t, side="right") - 1,
                           0, hi - lo - 1)
        s0, s1 = tracks.segment_start_s[seg], tracks.segment_end_s[seg]
        tau = np.clip((t - s0) / (s1 - s0), 0.0, 1.0)
        c = tracks.tau_c[:, seg]
        acc = c[5].copy()
        for j in range(4, -1, -1):
            acc = acc * tau[:, None] + c[j]
        out[i] = acc
    return out


def _pair_chunks(pair_count: int, width: int) -> list[slice]:
    """Slices of the pairs that keep each block within _CHUNK_CELLS cells of `width`."""
    step = max(1, _CHUNK_CELLS // max(width, 1))
    return [slice(lo, min(lo + step, pair_count)) for lo in range(0, pair_count, step)]


def _sample_upper(positions: FloatArray, pairs: IntArray, objective: _Objective
                  ) -> FloatArray:
    """`(P,)` smallest objective over the common sample times where the constraint surely
    holds (+inf where it never does)."""
    upper = np.full(pairs.shape[0], np.inf)
    for chunk in _pair_chunks(pairs.shape[0], positions.shape[1]):
        a, b = pairs[chunk, 0], pairs[chunk, 1]
        limit = None if objective.limit is None else objective.limit[chunk, None]
        value = objective.at(positions[b] - positions[a], limit, -TOLERANCE_M)
        upper[chunk] = value.min(axis=1)
    return upper


def _kept_windows(win: _Windows, pairs: IntArray, upper: FloatArray, objective: _Objective
                  ) -> tuple[IntArray, IntArray]:
    """(pair, window) cells whose lower bound is within the pair's upper bound."""
    count = win.edges.size - 1
    keep_p, keep_w = [], []
    for rows in _pair_chunks(pairs.shape[0], count):
        a, b = pairs[rows, 0], pairs[rows, 1]
        limit = None if objective.limit is None else objective.limit[rows, None]
        bound = objective.bound(_box_gaps(win.lo[a], win.hi[a], win.lo[b], win.hi[b]), limit)
        p, w = np.nonzero(bound <= upper[rows, None] + PRUNE_SLACK_M)
        keep_p.append(p + rows.start)
        keep_w.append(w)
    return np.concatenate(keep_p), np.concatenate(keep_w)


def _intervals(tracks: Tracks, win: _Windows, pairs: IntArray, cell_pair: IntArray,
               cell_window: IntArray) -> tuple[IntArray, IntArray, IntArray, FloatArray,
                                                 FloatArray]:
    """The intervals of the kept cells on which both tracks are one segment each:
    (pair, segment of A, segment of B, fleet start, fleet end), all `(M,)`.

    Per cell, each track contributes an entry at the window start (its segment there), one at
    every segment start inside the window and an end marker; sorting all entries by (cell,
    time), the segment of a track on the interval after entry j is that of its last entry up to
    j. Only intervals of positive length are kept.
    """
    s0 = tracks.segment_start_s
    w0, w1 = win.edges[cell_window], win.edges[cell_window + 1]
    entries = []
    for side in (0, 1):
        track = pairs[cell_pair, side]
        first, last = win.first[track, cell_window], win.last[track, cell_window]
        size = last - first + 2                       # window start, inner starts, end marker
        cell = np.repeat(np.arange(cell_pair.size), size)
        rank = np.arange(cell.size) - np.repeat(np.cumsum(size) - size, size)
        seg = np.repeat(first, size) + rank
        is_end = rank == np.repeat(size - 1, size)
        time = np.where(rank == 0, np.repeat(w0, size),
                        np.where(is_end, np.repeat(w1, size), s0[np.minimum(seg, s0.size - 1)]))
        entries.append((cell, time, np.where(is_end, -1, seg), np.full(cell.size, side)))
    cell, time, seg, side = (np.concatenate(parts) for parts in zip(*entries))
    order = np.lexsort((time, cell))
    cell, time, seg, side = cell[order], time[order], seg[order], side[order]
    position = np.arange(cell.size)
    last_a = np.maximum.accumulate(np.where(side == 0, position, -1))
    last_b = np.maximum.accumulate(np.where(side == 1, position, -1))
    j = np.flatnonzero((cell[1:] == cell[:-1]) & (time[1:] > time[:-1]))
    return (cell_pair[cell[j]], seg[last_a[j]], seg[last_b[j]], time[j], time[j + 1])


def _differences(tracks: Tracks, seg_a: IntArray, seg_b: IntArray, u0: FloatArray,
                 u1: FloatArray) -> FloatArray:
    """`(6, M, 3)` ascending σ-coefficients of track B − track A over each interval."""
    s0, s1 = tracks.segment_start_s, tracks.segment_end_s
    parts = []
    for seg in (seg_a, seg_b):
        duration = s1[seg] - s0[seg]
        parts.append(reparametrised(tracks.tau_c[:, seg], (u0 - s0[seg]) / duration,
                                    (u1 - u0) / duration))
    return parts[1] - parts[0]


def _candidates(diff: FloatArray, objective: _Objective, limit: FloatArray | None
                ) -> tuple[IntArray, FloatArray]:
    """(interval, σ) of every candidate for the minimum (module docstring), flat; `limit`
    `(M,)` the intervals' constraint limits."""
    m = diff.shape[1]
    dn, de, dz = diff[..., 0], diff[..., 1], diff[..., 2]
    every = np.arange(m)
    parts_c, parts_s = [every, every], [np.zeros(m), np.ones(m)]

    def add(polynomials: FloatArray, **options: object) -> None:
        cols, sigma = real_roots(polynomials, precise=True, **options)
        parts_c.append(cols % m)
        parts_s.append(sigma)

    h2 = poly_mul(dn, dn) + poly_mul(de, de)
    if objective.vertical:
        add(deriv(dz), flat_floor=FLAT_FLOOR_M)          # critical points of Δd
        add(dz, flat_floor=FLAT_FLOOR_M)                 # crossings: |Δd| = 0
        if limit is not None:                            # where h = limit
            bound = h2.copy()
            bound[0] -= limit * limit
            add(bound)
    else:
        # Beside a vehicle coming to rest, d/dσ h² has a near-double root at the interval's
        # end, where false position (the imprecise mode) stalls far from a simple root next
        # to it: precise roots throughout.
        add(deriv(h2), flat_floor=FLAT_FLOOR_M2)
        if limit is not None:                            # where |Δd| = limit
            bounds = np.concatenate([dz, dz], axis=1)
            bounds[0, :m] -= limit
            bounds[0, m:] += limit
            add(bounds)
    return np.concatenate(parts_c), np.concatenate(parts_s)


def _minimise(tracks: Tracks, pair: IntArray, objective: _Objective, cap: FloatArray | None,
              window_count: int | None) -> ClosestApproach:
    """Per pair the certified minimum of `objective` (module docstring), only sought below
    `cap` `(P,)` when given."""
    p_count = pair.shape[0]
    best = np.full(p_count, np.inf)
    other = np.full(p_count, np.nan)
    when = np.full(p_count, np.nan)
    if p_count == 0:
        return ClosestApproach(best, other, when)
    if pair.min() < 0 or pair.max() >= tracks.count:
        raise ValueError(f"pairs must index the {tracks.count} tracks")
    if window_count is None:
        per_track = tracks.segment_start_s.size / tracks.count
        window_count = int(np.clip(round(per_track / WINDOW_SEGMENTS), 1, MAX_WINDOWS))
    win = _windows(tracks, window_count)
    edges = win.edges
    sample_t = (edges[:-1, None] + np.diff(edges)[:, None]
                * np.arange(SAMPLES_PER_WINDOW) / SAMPLES_PER_WINDOW).ravel()
    upper = _sample_upper(track_positions(tracks, np.r_[sample_t, edges[-1]]), pair, objective)
    if cap is not None:
        upper = np.minimum(upper, cap)
    cell_pair, cell_window = _kept_windows(win, pair, upper, objective)
    limit = objective.limit

    def kept(bound: FloatArray, owner: IntArray) -> NDArray[np.bool_]:
        return bound <= upper[owner] + PRUNE_SLACK_M

    # Level 2: intervals, first against the two segments' boxes.
    owner, seg_a, seg_b, u0, u1 = _intervals(tracks, win, pair, cell_pair, cell_window)
    lo, hi = _split_boxes(tracks.tau_c)
    keep = kept(objective.bound(_box_gaps(lo[seg_a], hi[seg_a], lo[seg_b], hi[seg_b]),
                                None if limit is None else limit[owner]), owner)
    owner, seg_a, seg_b, u0, u1 = owner[keep], seg_a[keep], seg_b[keep], u0[keep], u1[keep]
    diff = _differences(tracks, seg_a, seg_b, u0, u1)
    owner_limit = None if limit is None else limit[owner]
    for end in (diff[0], diff.sum(axis=0)):  # real values: a tighter upper bound
        np.minimum.at(upper, owner, objective.at(end, owner_limit, -TOLERANCE_M))
    d_lo, d_hi = _split_boxes(diff)
    gaps = np.maximum(np.maximum(d_lo, -d_hi), 0.0)  # the difference box's gap to 0
    keep = kept(objective.bound(gaps, owner_limit), owner)
    owner, diff, u0, u1 = owner[keep], diff[:, keep], u0[keep], u1[keep]
    owner_limit = None if limit is None else limit[owner]

    # Level 3: the exact solve.
    cols, sigma = _candidates(diff, objective, owner_limit)
    values = np.stack([horner(diff[:, cols, axis], sigma) for axis in range(3)], axis=-1)
    value = objective.at(values, None if owner_limit is None else owner_limit[cols],
                         TOLERANCE_M)
    who = owner[cols]
    np.minimum.at(best, who, value)
    hit = np.flatnonzero(np.isfinite(value) & (value == best[who]))
    h, z = np.hypot(values[hit, 0], values[hit, 1]), np.abs(values[hit, 2])
    other[who[hit]] = objective.split(h, z)[1]
    when[who[hit]] = u0[cols[hit]] + sigma[hit] * (u1[cols[hit]] - u0[cols[hit]])
    best = best - CERTIFICATE_ROUNDING_M
    if objective.vertical:
        return ClosestApproach(other, best, when)
    return ClosestApproach(best, other, when)


def _per_pair(value: ArrayLike | None, count: int, name: str) -> FloatArray | None:
    if value is None:
        return None
    out = np.broadcast_to(np.asarray(value, dtype=float), (count,)).copy()
    if not np.all(out > 0):
        raise ValueError(f"{name} must be > 0")
    return out


def closest_approaches(tracks: Tracks, pairs: ArrayLike, vertical_m: ArrayLike | None = None,
                       below_m: ArrayLike | None = None, window_count: int | None = None
                       ) -> ClosestApproach:
    """Certified smallest horizontal distance of each pair `(P, 2)` of track indices over the
    times when |Δd| ≤ vertical_m (scalar or `(P,)`; None: at all times), with |Δd| and the
    time there. below_m (scalar or `(P,)`): the minimum is only sought below it, so a pair
    whose minimum is not below gets +inf or some value ≥ below_m (far less work for a
    conflict test). window_count: the first pruning level's windows (default: about
    WINDOW_SEGMENTS segments of an average track each, at most MAX_WINDOWS); it changes the
    work, never the result."""
    pair = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
    n = pair.shape[0]
    return _minimise(tracks, pair, _Objective(False, _per_pair(vertical_m, n, "vertical_m")),
                     _per_pair(below_m, n, "below_m"), window_count)


def vertical_separations(tracks: Tracks, pairs: ArrayLike, within_m: ArrayLike,
                         window_count: int | None = None) -> ClosestApproach:
    """Certified smallest vertical distance |Δd| of each pair `(P, 2)` over the times when
    the pair is horizontally within within_m (scalar or `(P,)`), with h and the time there;
    +inf for a pair never that close horizontally."""
    pair = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
    return _minimise(tracks, pair, _Objective(True, _per_pair(within_m, pair.shape[0],
                                                              "within_m")), None, window_count)


@dataclass(frozen=True)
class SampledSeparation:
    """Dense-sampling reference, one entry per pair `(P,)`: the smallest sampled h and its
    time; the smallest sampled |Δd| among samples with h < within_m (+inf: none, or no
    within_m)."""

    horizontal_m: FloatArray
    time_s: FloatArray
    vertical_within_m: FloatArray


def sampled_separations(tracks: Tracks, pairs: ArrayLike, rate_hz: float,
                        within_m: float | None = None) -> SampledSeparation:
    """The dense-sampling reference (module docstring) at the times start + k/rate_hz and the
    horizon's end. A sampled conflict of (H, V) is `vertical_within_m < V` with within_m = H
    (the conflict rule's strict tests)."""
    pair = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
    t0, t1 = tracks.start_s, tracks.end_s
    times = np.r_[t0 + np.arange(int(np.floor((t1 - t0) * rate_hz)) + 1) / rate_hz, t1]
    positions = track_positions(tracks, times)
    best = np.full(pair.shape[0], np.inf)
    best_t = np.full(pair.shape[0], np.nan)
    vertical = np.full(pair.shape[0], np.inf)
    for chunk in _pair_chunks(pair.shape[0], times.size):
        a, b = pair[chunk, 0], pair[chunk, 1]
        diff = positions[b] - positions[a]
        h = np.hypot(diff[..., 0], diff[..., 1])
        at = h.argmin(axis=1)
        best[chunk] = h[np.arange(a.size), at]
        best_t[chunk] = times[at]
        if within_m is not None:
            vertical[chunk] = np.where(h < within_m, np.abs(diff[..., 2]), np.inf).min(axis=1)
    return SampledSeparation(best, best_t, vertical)

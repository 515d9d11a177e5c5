"""Certified separation between vehicles' trajectories, exact from the polynomials.

`Tracks` holds N vehicles' piecewise-quintic trajectories on one time axis (fleet time, s) in
one local NED frame (m). Before its start a vehicle rests at its first point and after its end
at its last point: `stack_tracks` adds those rests as constant segments, so every track covers
the whole horizon [T0, T1] (outside it everybody rests and no distance changes).

The separation of a pair (A, B) is the smallest horizontal distance h(t) = ‖ne_B(t) − ne_A(t)‖
over the times when the pair is vertically close, |Δd(t)| = |d_B(t) − d_A(t)| ≤ V, or over all
times when no V is given. A conflict of a separation rule (H, V) is a time when h < H and
|Δd| < V, so there is one exactly when the separation is below H (the closed set |Δd| ≤ V only
adds instants of exact tangency: the certificate can be lower for them, never higher). A pair
that is never vertically close has separation +inf.

Method. The two tracks' breakpoints cut the horizon into intervals on which each track is one
quintic; over an interval their difference, reparametrised to σ ∈ [0, 1], is a quintic per axis.
On the closed set where |Δd| ≤ V the minimum of h is at an end of the interval, at a root of
Δd ∓ V (a boundary of the set) or at a critical point of h, a root of d/dσ h² (degree 9): every
candidate comes from `roots.real_roots` and is evaluated, never sampled.

Pruning, as in `fence_pruning` (only pieces whose lower bound exceeds a value the pair really
takes are dropped, so every pair's minimum stays exact, not only the conflicting ones):
1. windows: the horizon is cut into equal windows and each track gets a box per window (the
   Bernstein boxes of its pieces in the window). A (pair, window) is kept while the gap of the
   two boxes is within the pair's upper bound, the smallest h at common sample times (where
   |Δd| ≤ V − VERTICAL_TOLERANCE_M); a window whose vertical gap exceeds V holds no candidate.
2. intervals of the kept windows: the gap of the two segments' boxes, then the box of the
   difference quintic itself (one de Casteljau split), whose end values tighten the upper bound.
3. the exact solve above on what is left.

Certified minima are rounded down by `clearance.CERTIFICATE_ROUNDING_M`, which covers the
rounding of the reparametrisation and evaluation (≤ 1e-10 m for coordinates up to 100 km) and
the flat floor of the critical points (≤ 1e-10 m): no sample of the two trajectories is ever
closer than the certificate says.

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
VERTICAL_TOLERANCE_M = 1e-9
# |d/dσ h²| below this (m²) over a sub-interval is flat: h changes there by at most
# √FLAT_FLOOR_M2 = 1e-10 m, and the sub-interval's midpoint stands for its minimum.
FLAT_FLOOR_M2 = 1e-20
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
class Separation:
    """One entry per pair `(P,)`.

    horizontal_m: certified minimum horizontal distance while vertically close (module
    docstring; +inf: never vertically close), rounded down; vertical_m: |Δd| at that moment;
    time_s: fleet time of it (NaN with +inf).
    """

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


def _box_gap(lo_a: FloatArray, hi_a: FloatArray, lo_b: FloatArray, hi_b: FloatArray,
             vertical_m: float | None) -> FloatArray:
    """Lower bound of h between boxes `(..., 3)`; +inf where the vertical gap exceeds V."""
    gap = np.maximum(np.maximum(lo_a - hi_b, lo_b - hi_a), 0.0)
    out = np.hypot(gap[..., 0], gap[..., 1])
    if vertical_m is not None:
        out[gap[..., 2] > vertical_m] = np.inf
    return out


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


def _sample_upper(positions: FloatArray, pairs: IntArray, vertical_m: float | None,
                  ) -> FloatArray:
    """`(P,)` smallest h over the common sample times where the pair is surely vertically
    close (+inf where it never is)."""
    upper = np.full(pairs.shape[0], np.inf)
    for chunk in _pair_chunks(pairs.shape[0], positions.shape[1]):
        a, b = pairs[chunk, 0], pairs[chunk, 1]
        diff = positions[b] - positions[a]
        h = np.hypot(diff[..., 0], diff[..., 1])
        if vertical_m is not None:
            h[np.abs(diff[..., 2]) > vertical_m - VERTICAL_TOLERANCE_M] = np.inf
        upper[chunk] = h.min(axis=1)
    return upper


def _kept_windows(win: _Windows, pairs: IntArray, upper: FloatArray, vertical_m: float | None
                  ) -> tuple[IntArray, IntArray]:
    """(pair, window) cells whose box gap is within the pair's upper bound."""
    count = win.edges.size - 1
    keep_p, keep_w = [], []
    for rows in _pair_chunks(pairs.shape[0], count):
        a, b = pairs[rows, 0], pairs[rows, 1]
        gap = _box_gap(win.lo[a], win.hi[a], win.lo[b], win.hi[b], vertical_m)
        p, w = np.nonzero(gap <= upper[rows, None] + PRUNE_SLACK_M)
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


def _candidates(diff: FloatArray, vertical_m: float | None) -> tuple[IntArray, FloatArray]:
    """(interval, σ) of every candidate for the minimum (module docstring), flat."""
    m = diff.shape[1]
    dn, de, dz = diff[..., 0], diff[..., 1], diff[..., 2]
    h2 = poly_mul(dn, dn) + poly_mul(de, de)
    cols, sigma = real_roots(deriv(h2), flat_floor=FLAT_FLOOR_M2)
    every = np.arange(m)
    parts_c, parts_s = [every, every, cols], [np.zeros(m), np.ones(m), sigma]
    if vertical_m is not None:
        bounds = np.concatenate([dz, dz], axis=1)
        bounds[0, :m] -= vertical_m
        bounds[0, m:] += vertical_m
        b_cols, b_sigma = real_roots(bounds, precise=True)
        parts_c.append(b_cols % m)
        parts_s.append(b_sigma)
    return np.concatenate(parts_c), np.concatenate(parts_s)


def pair_separations(tracks: Tracks, pairs: ArrayLike, vertical_m: float | None = None,
                     window_count: int | None = None) -> Separation:
    """Certified separation (module docstring) of each pair `(P, 2)` of track indices.

    vertical_m: V (> 0), or None for the horizontal distance at all times. window_count: the
    first pruning level's windows (default: about WINDOW_SEGMENTS segments of an average track
    each, at most MAX_WINDOWS); it changes the work, never the result.
    """
    pair = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
    if vertical_m is not None and not vertical_m > 0:
        raise ValueError(f"vertical separation must be > 0, got {vertical_m!r}")
    if pair.size and (pair.min() < 0 or pair.max() >= tracks.count):
        raise ValueError(f"pairs must index the {tracks.count} tracks")
    p_count = pair.shape[0]
    best = np.full(p_count, np.inf)
    best_v = np.full(p_count, np.nan)
    best_t = np.full(p_count, np.nan)
    if p_count == 0:
        return Separation(best, best_v, best_t)
    if window_count is None:
        per_track = tracks.segment_start_s.size / tracks.count
        window_count = int(np.clip(round(per_track / WINDOW_SEGMENTS), 1, MAX_WINDOWS))
    win = _windows(tracks, window_count)
    edges = win.edges
    sample_t = (edges[:-1, None] + np.diff(edges)[:, None]
                * np.arange(SAMPLES_PER_WINDOW) / SAMPLES_PER_WINDOW).ravel()
    upper = _sample_upper(track_positions(tracks, np.r_[sample_t, edges[-1]]), pair, vertical_m)
    cell_pair, cell_window = _kept_windows(win, pair, upper, vertical_m)

    # Level 2: intervals, first against the two segments' boxes.
    owner, seg_a, seg_b, u0, u1 = _intervals(tracks, win, pair, cell_pair, cell_window)
    lo, hi = _split_boxes(tracks.tau_c)
    keep = _box_gap(lo[seg_a], hi[seg_a], lo[seg_b], hi[seg_b], vertical_m) \
        <= upper[owner] + PRUNE_SLACK_M
    owner, seg_a, seg_b, u0, u1 = owner[keep], seg_a[keep], seg_b[keep], u0[keep], u1[keep]
    diff = _differences(tracks, seg_a, seg_b, u0, u1)
    # Their end values are real distances: a tighter upper bound.
    for end in (diff[0], diff.sum(axis=0)):
        h = np.hypot(end[:, 0], end[:, 1])
        if vertical_m is not None:
            h[np.abs(end[:, 2]) > vertical_m - VERTICAL_TOLERANCE_M] = np.inf
        np.minimum.at(upper, owner, h)
    d_lo, d_hi = _split_boxes(diff)
    keep = _box_gap(d_lo, d_hi, np.zeros_like(d_lo), np.zeros_like(d_hi), vertical_m) \
        <= upper[owner] + PRUNE_SLACK_M
    owner, diff, u0, u1 = owner[keep], diff[:, keep], u0[keep], u1[keep]

    # Level 3: the exact solve.
    cols, sigma = _candidates(diff, vertical_m)
    n = horner(diff[:, cols, 0], sigma)
    e = horner(diff[:, cols, 1], sigma)
    z = np.abs(horner(diff[:, cols, 2], sigma))
    h = np.hypot(n, e)
    if vertical_m is not None:
        h[z > vertical_m + VERTICAL_TOLERANCE_M] = np.inf
    who = owner[cols]
    np.minimum.at(best, who, h)
    hit = np.flatnonzero(np.isfinite(h) & (h == best[who]))
    best_v[who[hit]] = z[hit]
    best_t[who[hit]] = u0[cols[hit]] + sigma[hit] * (u1[cols[hit]] - u0[cols[hit]])
    return Separation(best - CERTIFICATE_ROUNDING_M, best_v, best_t)


def sampled_separations(tracks: Tracks, pairs: ArrayLike, rate_hz: float,
                        vertical_m: float | None = None) -> Separation:
    """The dense-sampling reference: per pair the smallest h at the times start + k/rate_hz
    (and the horizon's end) where |Δd| < V (the conflict rule's strict test), not rounded."""
    pair = np.asarray(pairs, dtype=np.intp).reshape(-1, 2)
    t0, t1 = tracks.start_s, tracks.end_s
    times = np.r_[t0 + np.arange(int(np.floor((t1 - t0) * rate_hz)) + 1) / rate_hz, t1]
    positions = track_positions(tracks, times)
    best = np.full(pair.shape[0], np.inf)
    best_v = np.full(pair.shape[0], np.nan)
    best_t = np.full(pair.shape[0], np.nan)
    for chunk in _pair_chunks(pair.shape[0], times.size):
        a, b = pair[chunk, 0], pair[chunk, 1]
        rows = np.arange(chunk.start, chunk.stop)
        diff = positions[b] - positions[a]
        h = np.hypot(diff[..., 0], diff[..., 1])
        z = np.abs(diff[..., 2])
        if vertical_m is not None:
            h[z >= vertical_m] = np.inf
        at = h.argmin(axis=1)
        best[rows] = h[np.arange(a.size), at]
        found = np.isfinite(best[rows])
        best_v[rows[found]] = z[np.arange(a.size), at][found]
        best_t[rows[found]] = times[at[found]]
    return Separation(best, best_v, best_t)

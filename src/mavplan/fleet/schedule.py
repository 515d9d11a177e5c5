"""Pairwise separation certificates of a fleet and the start schedule that makes them hold.

Works on plain arrays, one entry per vehicle: ascending τ-coefficients `(6, K_i, 3)` already in
the fleet's frame, plan breakpoints `(K_i+1,)`, requested starts (s, fleet time) and frame
residuals (m, `fleet.frame`). A pair's certificate (`certify_pairs`) is its closest horizontal
approach (`trajectory.separation.closest_approaches`) and, with a vertical rule, when that is
below the rule's horizontal distance, its smallest vertical distance while that close
(`vertical_separations`); horizontal distances are lowered by both vehicles' frame residuals
(and the horizontal limit raised by them). The pair conflicts (`SeparationRule`) when the
closest approach is below the horizontal distance and, with a vertical rule, the vertical
distance while that close is below the vertical one.

Schedule (`schedule_starts`): vehicles are taken in the order of their requested starts (list
order between equal ones); each is checked against every vehicle before it, at the starts
already fixed (only against those it conflicted with at the requested starts and those
already delayed: the other pairs have not moved). When it conflicts, its start is delayed by
the smallest delay that separates it from all of them: delays are tried on a grid of
DELAY_STEP_S (coarser when max_delay_s needs more than MAX_SCAN_TRIES tries), each try an
exact certification, and the first delay that works is refined by bisection to
DELAY_RESOLUTION_S against the grid point before it (the delay found works, and a delay less
by at most DELAY_RESOLUTION_S was tried and does not). A try first re-checks the vehicles that conflicted at the
previous try (cheap rejections), then all of them. The search is a scan, not a proof that no
smaller delay exists between two grid points.
When no delay up to max_delay_s works, `FleetConflict` names the pair of the first conflict.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavplan.trajectory.separation import (Tracks, closest_approaches, stack_tracks,
                                           vertical_separations)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
DELAY_STEP_S = 1.0
DELAY_RESOLUTION_S = 0.01
MAX_SCAN_TRIES = 600


@dataclass(frozen=True)
class SeparationRule:
    """A conflict: horizontal distance below horizontal_m and, when vertical_m is given,
    vertical distance below vertical_m, at the same moment."""

    horizontal_m: float
    vertical_m: float | None = None


@dataclass(frozen=True)
class PairSeparations:
    """Certificates of P pairs `(P, 2)` (vehicle indices), every array `(P,)`, distances in m
    less both vehicles' frame residuals, times in fleet time (s):

    horizontal_m, time_s, vertical_m: the closest horizontal approach at any altitudes and
    the vertical distance then; vertical_within_m: with a vertical rule, the smallest vertical
    distance while horizontally within the rule's horizontal_m (+inf: never that close; NaN
    without a vertical rule); conflict: the pair breaks the rule; conflict_horizontal_m,
    conflict_vertical_m, conflict_time_s: for a conflict, its closest horizontal approach
    among the vertically close times (NaN otherwise).
    """

    pairs: IntArray
    horizontal_m: FloatArray
    time_s: FloatArray
    vertical_m: FloatArray
    vertical_within_m: FloatArray
    conflict: NDArray[np.bool_]
    conflict_horizontal_m: FloatArray
    conflict_vertical_m: FloatArray
    conflict_time_s: FloatArray

    def conflicts(self) -> IntArray:
        """Indices of the conflicting pairs, closest first."""
        bad = np.flatnonzero(self.conflict)
        return bad[np.argsort(self.conflict_horizontal_m[bad], kind="stable")]

    def subset(self, index: IntArray, pairs: IntArray) -> "PairSeparations":
        """The entries `index`, renamed to `pairs` `(len(index), 2)`."""
        return PairSeparations(pairs, *(getattr(self, f)[index] for f in (
            "horizontal_m", "time_s", "vertical_m", "vertical_within_m", "conflict",
            "conflict_horizontal_m", "conflict_vertical_m", "conflict_time_s")))


class FleetConflict(Exception):
    """Pair `pair` (vehicle indices) comes `horizontal_m` apart (`vertical_m` vertically) at
    fleet time `time_s`, and no start delay up to `max_delay_s` of its later vehicle (or none
    at all: `max_delay_s` None, refuse) separates them."""

    def __init__(self, pair: tuple[int, int], horizontal_m: float, vertical_m: float,
                 time_s: float, max_delay_s: float | None) -> None:
        self.pair, self.horizontal_m, self.vertical_m = pair, horizontal_m, vertical_m
        self.time_s, self.max_delay_s = time_s, max_delay_s
        super().__init__(f"vehicles {pair[0]} and {pair[1]} are {horizontal_m:.3f} m apart at "
                         f"t = {time_s:.3f} s")


def fleet_tracks(tau_coefficients: Sequence[FloatArray], breakpoints_s: Sequence[FloatArray],
                 starts_s: ArrayLike) -> Tracks:
    """The vehicles' tracks on the fleet's time axis (`separation.stack_tracks`)."""
    return stack_tracks(tau_coefficients, breakpoints_s, starts_s)


def certify_pairs(tau_coefficients: Sequence[FloatArray], breakpoints_s: Sequence[FloatArray],
                  starts_s: ArrayLike, residual_m: ArrayLike, rule: SeparationRule,
                  pairs: ArrayLike | None = None, locate: bool = True) -> PairSeparations:
    """Certified separation of `pairs` `(P, 2)` (default: every pair i < j): the closest
    approach of every pair, and with a vertical rule the vertical separation of the pairs
    horizontally closer than the rule (`trajectory.separation`). locate=False leaves the
    conflict_* fields of a vertical rule's conflicts NaN (a third exact solve saved)."""
    n = len(tau_coefficients)
    pair = (np.c_[np.triu_indices(n, 1)] if pairs is None
            else np.asarray(pairs, dtype=np.intp).reshape(-1, 2))
    count = pair.shape[0]
    residual = np.asarray(residual_m, dtype=float)[pair].sum(axis=1)
    tracks = fleet_tracks(tau_coefficients, breakpoints_s, starts_s)
    closest = closest_approaches(tracks, pair)
    horizontal = closest.horizontal_m - residual
    within = horizontal < rule.horizontal_m
    nan = np.full(count, np.nan)
    if rule.vertical_m is None:
        conflict = within
        return PairSeparations(pair, horizontal, closest.time_s, closest.vertical_m, nan,
                               conflict, np.where(conflict, horizontal, np.nan),
                               np.where(conflict, closest.vertical_m, np.nan),
                               np.where(conflict, closest.time_s, np.nan))
    vertical_within = np.where(within, np.nan, np.inf)
    close = np.flatnonzero(within)
    inside = vertical_separations(tracks, pair[close], rule.horizontal_m + residual[close])
    vertical_within[close] = inside.vertical_m
    conflict = vertical_within < rule.vertical_m
    c_h, c_v, c_t = nan.copy(), nan.copy(), nan.copy()
    bad = np.flatnonzero(conflict)
    if bad.size and locate:
        found = closest_approaches(tracks, pair[bad], rule.vertical_m,
                                   below_m=rule.horizontal_m + residual[bad])
        # A conflict touching the horizontal limit only at its end: the vertical point.
        where = np.searchsorted(close, bad)
        missing = ~np.isfinite(found.horizontal_m)
        c_h[bad] = np.where(missing, inside.horizontal_m[where], found.horizontal_m) \
            - residual[bad]
        c_v[bad] = np.where(missing, inside.vertical_m[where], found.vertical_m)
        c_t[bad] = np.where(missing, inside.time_s[where], found.time_s)
    return PairSeparations(pair, horizontal, closest.time_s, closest.vertical_m,
                           vertical_within, conflict, c_h, c_v, c_t)


def _against(taus: Sequence[FloatArray], breaks: Sequence[FloatArray], starts: FloatArray,
             residual: FloatArray, rule: SeparationRule, vehicle: int, others: IntArray,
             start_s: float, locate: bool = True) -> PairSeparations:
    """`vehicle` at `start_s` against `others` (at their starts): pairs (other, vehicle)."""
    members = np.r_[others, vehicle]
    member_starts = np.r_[starts[others], start_s]
    sep = certify_pairs([taus[i] for i in members], [breaks[i] for i in members],
                        member_starts, residual[members], rule,
                        np.c_[np.arange(others.size), np.full(others.size, others.size)],
                        locate)
    return sep.subset(np.arange(others.size), np.c_[others, np.full(others.size, vehicle)])


def _smallest_delay(taus: Sequence[FloatArray], breaks: Sequence[FloatArray],
                    starts: FloatArray, residual: FloatArray, rule: SeparationRule,
                    vehicle: int, earlier: IntArray, suspects: IntArray, max_delay_s: float
                    ) -> float | None:
    """The delay of `vehicle` that separates it from `earlier` (module docstring), or None."""

    def works(delay: float, suspects: IntArray) -> tuple[bool, IntArray]:
        for group in (suspects, earlier):
            if group.size == 0:
                continue
            sep = _against(taus, breaks, starts, residual, rule, vehicle, group,
                           starts[vehicle] + delay, locate=False)
            if sep.conflict.any():
                return False, sep.pairs[sep.conflict, 0]
        return True, suspects

    step = max(DELAY_STEP_S, max_delay_s / MAX_SCAN_TRIES)
    below, k = 0.0, 1
    while True:
        if below >= max_delay_s:
            return None
        delay = min(k * step, max_delay_s)
        ok, suspects = works(delay, suspects)
        if ok:
            break
        below, k = delay, k + 1
    above = delay
    while above - below > DELAY_RESOLUTION_S:
        middle = 0.5 * (below + above)
        ok, found = works(middle, suspects)
        if ok:
            above = middle
        else:
            below, suspects = middle, np.union1d(suspects, found)
    return above


def schedule_starts(tau_coefficients: Sequence[FloatArray], breakpoints_s: Sequence[FloatArray],
                    requested_s: ArrayLike, residual_m: ArrayLike, rule: SeparationRule,
                    delay: bool, max_delay_s: float) -> FloatArray:
    """Starts `(N,)` (fleet time, s) at which every pair is separated (module docstring):
    the requested ones, with delays added to later vehicles when `delay`. Raises
    FleetConflict for the first conflict that cannot be (or, without `delay`, is not)
    resolved."""
    requested = np.asarray(requested_s, dtype=float).reshape(-1)
    residual = np.asarray(residual_m, dtype=float).reshape(-1)
    starts = requested.copy()
    n = requested.size
    if n < 2:
        return starts
    full = certify_pairs(tau_coefficients, breakpoints_s, starts, residual, rule)
    bad = full.conflicts()
    if bad.size == 0:
        return starts
    order = np.argsort(requested, kind="stable")
    rank = np.empty(n, np.intp)
    rank[order] = np.arange(n)
    if not delay:
        raise _conflict(full, int(bad[0]), rank, None)
    # Pairs keep the full certificate until one of their vehicles moves: a vehicle is
    # re-checked only against the earlier ones it conflicted with and the delayed ones.
    partners: list[set[int]] = [set() for _ in range(n)]
    for a, b in full.pairs[full.conflict].tolist():
        later, first = (a, b) if rank[a] > rank[b] else (b, a)
        partners[later].add(first)
    delayed: set[int] = set()
    for position in range(1, n):
        vehicle = int(order[position])
        earlier = order[:position]
        relevant = np.array(sorted(partners[vehicle] | (delayed & set(earlier.tolist()))),
                            dtype=np.intp)
        if relevant.size == 0:
            continue
        sep = _against(tau_coefficients, breakpoints_s, starts, residual, rule, vehicle,
                       relevant, starts[vehicle])
        bad = sep.conflicts()
        if bad.size == 0:
            continue
        added = _smallest_delay(tau_coefficients, breakpoints_s, starts, residual, rule,
                                vehicle, earlier, sep.pairs[bad, 0], max_delay_s)
        if added is None:
            raise _conflict(sep, int(bad[0]), rank, max_delay_s)
        starts[vehicle] += added
        delayed.add(vehicle)
    return starts


def _conflict(sep: PairSeparations, index: int, rank: IntArray, max_delay_s: float | None
              ) -> FleetConflict:
    """The conflict of pair `index`, its earlier-scheduled vehicle first."""
    a, b = (int(v) for v in sep.pairs[index])
    if rank[a] > rank[b]:
        a, b = b, a
    return FleetConflict((a, b), float(sep.conflict_horizontal_m[index]),
                         float(sep.conflict_vertical_m[index]),
                         float(sep.conflict_time_s[index]), max_delay_s)

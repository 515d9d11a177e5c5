"""Pairwise separation certificates of a fleet and the start schedule that makes them hold.

Works on plain arrays, one entry per vehicle: ascending τ-coefficients `(6, K_i, 3)` already in
the fleet's frame, plan breakpoints `(K_i+1,)`, requested starts (s, fleet time) and frame
residuals (m, `fleet.frame`). A pair's certified separation is
`trajectory.separation.pair_separations` less both vehicles' frame residuals; it conflicts when
that is below the horizontal separation (`SeparationRule`).

Schedule (`schedule_starts`): vehicles are taken in the order of their requested starts (list
order between equal ones); each is checked against every vehicle before it, at the starts
already fixed. When it conflicts, its start is delayed by the smallest delay that separates it
from all of them: delays are tried on a grid of DELAY_STEP_S (coarser when max_delay_s needs
more than MAX_SCAN_TRIES tries), each try an exact certification, and the first delay that
works is refined by bisection to DELAY_RESOLUTION_S against the grid point before it. A try
first re-checks the vehicles that conflicted at the previous try (cheap rejections), then all.
When no delay up to max_delay_s works, `FleetConflict` names the pair of the first conflict.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavplan.trajectory.separation import Tracks, pair_separations, stack_tracks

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
    """Certificates of P pairs: pairs `(P, 2)` vehicle indices (first < second in the fleet's
    order of the call); horizontal_m `(P,)` certified separation (+inf: never vertically
    close); vertical_m, time_s `(P,)` at the closest approach (NaN with +inf)."""

    pairs: IntArray
    horizontal_m: FloatArray
    vertical_m: FloatArray
    time_s: FloatArray

    def conflicts(self, rule: SeparationRule) -> IntArray:
        """Indices of the conflicting pairs, closest first."""
        bad = np.flatnonzero(self.horizontal_m < rule.horizontal_m)
        return bad[np.argsort(self.horizontal_m[bad], kind="stable")]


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
                  pairs: ArrayLike | None = None) -> PairSeparations:
    """Certified separation of `pairs` `(P, 2)` (default: every pair i < j)."""
    n = len(tau_coefficients)
    pair = (np.c_[np.triu_indices(n, 1)] if pairs is None
            else np.asarray(pairs, dtype=np.intp).reshape(-1, 2))
    residual = np.asarray(residual_m, dtype=float)
    sep = pair_separations(fleet_tracks(tau_coefficients, breakpoints_s, starts_s), pair,
                           rule.vertical_m)
    return PairSeparations(pair, sep.horizontal_m - residual[pair].sum(axis=1),
                           sep.vertical_m, sep.time_s)


def _against(taus: Sequence[FloatArray], breaks: Sequence[FloatArray], starts: FloatArray,
             residual: FloatArray, rule: SeparationRule, vehicle: int, others: IntArray,
             start_s: float) -> PairSeparations:
    """`vehicle` at `start_s` against `others` (at their starts): pairs (other, vehicle)."""
    members = np.r_[others, vehicle]
    member_starts = np.r_[starts[others], start_s]
    sep = certify_pairs([taus[i] for i in members], [breaks[i] for i in members],
                        member_starts, residual[members], rule,
                        np.c_[np.arange(others.size), np.full(others.size, others.size)])
    return PairSeparations(np.c_[others, np.full(others.size, vehicle)], sep.horizontal_m,
                           sep.vertical_m, sep.time_s)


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
                           starts[vehicle] + delay)
            bad = sep.conflicts(rule)
            if bad.size:
                return False, sep.pairs[bad, 0]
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
    bad = full.conflicts(rule)
    if bad.size == 0:
        return starts
    order = np.argsort(requested, kind="stable")
    rank = np.empty(n, np.intp)
    rank[order] = np.arange(n)
    if not delay:
        raise _conflict(full, int(bad[0]), rank, None)
    for position in range(1, n):
        vehicle = int(order[position])
        earlier = order[:position]
        sep = _against(tau_coefficients, breakpoints_s, starts, residual, rule, vehicle,
                       earlier, starts[vehicle])
        bad = sep.conflicts(rule)
        if bad.size == 0:
            continue
        added = _smallest_delay(tau_coefficients, breakpoints_s, starts, residual, rule,
                                vehicle, earlier, sep.pairs[bad, 0], max_delay_s)
        if added is None:
            raise _conflict(sep, int(bad[0]), rank, max_delay_s)
        starts[vehicle] += added
    return starts


def _conflict(sep: PairSeparations, index: int, rank: IntArray, max_delay_s: float | None
              ) -> FleetConflict:
    """The conflict of pair `index`, its earlier-scheduled vehicle first."""
    a, b = (int(v) for v in sep.pairs[index])
    if rank[a] > rank[b]:
        a, b = b, a
    return FleetConflict((a, b), float(sep.horizontal_m[index]), float(sep.vertical_m[index]),
                         float(sep.time_s[index]), max_delay_s)

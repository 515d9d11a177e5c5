"""The airspace certificate of a trajectory: fence clearances and corridor deviations, exact.

`certify_trajectory` computes, from the polynomials (root isolation in
`mavplan.trajectory.clearance`, never sampling):
- the minimum clearance of the trajectory to every fence (inclusion and exclusion circles and
  polygons, horizontal distance; the ceiling, vertical) against the airspace's margin;
- the maximum horizontal and vertical deviation of every *leg* (the straight line the pilot drew
  from one mission waypoint to the next) against its corridor half-widths.

A leg is one motion segment of the mission's waypoints; when the compiler inserts knots on a leg
(`mavplan.repair`), the trajectory segments between them still belong to the original leg and
are measured against its straight line.

Inclusion fences are taken as an intersection: the plan must stay inside every one of them
(each must contain home, `mission.airspace`), which is conservative against PX4's rule of being
inside at least one.

`check_straight_legs` is the precondition of any repair: every waypoint and every straight leg
must keep the margin to every fence. A leg that stops at both ends is flown exactly along its
straight line, so a mission that passes this check can always be certified.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from mavplan.errors import InputError
from mavplan.mission.airspace import Airspace
from mavplan.trajectory import clearance

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
WORST_LEGS_KEPT = 5  # corridor entries a certificate keeps (largest deviation / allowed first)
_ABS_TOL_M = 1e-9    # rounding allowance when comparing a certified value with its bound


@dataclass(frozen=True)
class FenceClearance:
    """The closest approach of the trajectory to one fence.

    clearance_m: certified minimum distance on the allowed side (≤ 0: the trajectory touches
    or enters the forbidden side); required_m: the airspace margin it must keep; time_s: plan
    time of the closest approach; leg: the leg flown then (−1 during a hold).
    """

    label: str
    kind: str          # "circle" | "polygon" | "ceiling"
    inclusion: bool
    clearance_m: float
    required_m: float
    time_s: float
    leg: int
    leg_name: str = ""  # "item 2 → item 3" once named by the compiler

    @property
    def ok(self) -> bool:
        return self.clearance_m >= self.required_m - _ABS_TOL_M


@dataclass(frozen=True)
class CorridorEntry:
    """One leg's exact maximum deviation from its straight line and what it is allowed."""

    leg: int
    horizontal_m: float
    allowed_horizontal_m: float
    vertical_m: float
    allowed_vertical_m: float
    leg_name: str = ""

    @property
    def ratio(self) -> float:
        """The larger of deviation / allowed, horizontal and vertical (≤ 1: inside)."""
        return max(self.horizontal_m / self.allowed_horizontal_m,
                   self.vertical_m / self.allowed_vertical_m)

    @property
    def ok(self) -> bool:
        return (self.horizontal_m <= self.allowed_horizontal_m + _ABS_TOL_M
                and self.vertical_m <= self.allowed_vertical_m + _ABS_TOL_M)


@dataclass(frozen=True)
class Certificate:
    """What a plan is proven to respect.

    fences: one entry per fence (circles, polygons, then the ceiling); worst_legs: the legs
    closest to their corridor (largest deviation/allowed ratio first, at most WORST_LEGS_KEPT);
    legs_checked: how many legs were measured; repairs: what the compiler changed to get here;
    warnings: fences the vehicle's own flight after the plan (RTL's straight return) would
    meet, which the plan cannot change.
    """

    fences: tuple[FenceClearance, ...] = ()
    worst_legs: tuple[CorridorEntry, ...] = ()
    legs_checked: int = 0
    repairs: tuple[str, ...] = ()
    warnings: tuple[str, ...] = ()  # about what the vehicle flies itself (the RTL return)

    @property
    def ok(self) -> bool:
        return all(f.ok for f in self.fences) and all(e.ok for e in self.worst_legs)

    @property
    def worst_horizontal(self) -> CorridorEntry | None:
        return max(self.worst_legs, key=lambda e: e.horizontal_m / e.allowed_horizontal_m,
                   default=None)

    @property
    def worst_vertical(self) -> CorridorEntry | None:
        return max(self.worst_legs, key=lambda e: e.vertical_m / e.allowed_vertical_m,
                   default=None)


@dataclass(frozen=True, eq=False)
class Corridors:
    """The mission's legs inside a plan: leg j runs from plan waypoint `waypoint_index[j]` to
    `waypoint_index[j + 1]` (plan waypoints in between are knots the compiler inserted on its
    straight line), within `horizontal_m[j]` and `vertical_m[j]` of it.

    waypoint_index `(L+1,)` increasing ints; horizontal_m, vertical_m `(L,)` metres.
    """

    waypoint_index: IntArray
    horizontal_m: FloatArray
    vertical_m: FloatArray

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, Corridors)
                and np.array_equal(self.waypoint_index, other.waypoint_index)
                and np.array_equal(self.horizontal_m, other.horizontal_m)
                and np.array_equal(self.vertical_m, other.vertical_m))

    @property
    def leg_count(self) -> int:
        return int(self.horizontal_m.size)


@dataclass(frozen=True)
class Measurement:
    """A full measurement of one trajectory (every leg), from which repairs are chosen.

    horizontal_m, vertical_m `(L,)` exact maxima per leg, their plan times `(L,)`;
    allowed_* `(L,)`; fences as in Certificate.
    """

    fences: tuple[FenceClearance, ...]
    horizontal_m: FloatArray
    vertical_m: FloatArray
    horizontal_time_s: FloatArray
    vertical_time_s: FloatArray
    allowed_horizontal_m: FloatArray
    allowed_vertical_m: FloatArray

    def corridor_violations(self) -> IntArray:
        """Legs outside their corridor, `(V,)` indices."""
        bad = ((self.horizontal_m > self.allowed_horizontal_m + _ABS_TOL_M)
               | (self.vertical_m > self.allowed_vertical_m + _ABS_TOL_M))
        return np.flatnonzero(bad)

    def fence_violations(self) -> list[FenceClearance]:
        return [f for f in self.fences if not f.ok]

    @property
    def ok(self) -> bool:
        return not self.fence_violations() and self.corridor_violations().size == 0

    def certificate(self, repairs: Sequence[str] = (), leg_names: Sequence[str] = ()
                    ) -> Certificate:
        """The summary a plan keeps; `leg_names` `(L,)` name the legs ("item 2 → item 3")."""
        def name(j: int) -> str:
            return leg_names[j] if 0 <= j < len(leg_names) else ("hold" if j < 0 else f"leg {j}")
        legs = self.horizontal_m.size
        ratio = np.maximum(self.horizontal_m / self.allowed_horizontal_m,
                           self.vertical_m / self.allowed_vertical_m) if legs else np.zeros(0)
        keep = np.argsort(-ratio, kind="stable")[:WORST_LEGS_KEPT]
        worst = tuple(CorridorEntry(int(j), float(self.horizontal_m[j]),
                                    float(self.allowed_horizontal_m[j]),
                                    float(self.vertical_m[j]), float(self.allowed_vertical_m[j]),
                                    name(int(j)))
                      for j in keep)
        fences = tuple(replace(f, leg_name=name(f.leg)) for f in self.fences)
        return Certificate(fences, worst, legs, tuple(repairs))


def _fences(airspace: Airspace, tau_c: FloatArray, breakpoints_s: FloatArray,
            segment_leg: IntArray) -> tuple[FenceClearance, ...]:
    out: list[FenceClearance] = []
    margin = float(airspace.margin_m)

    def add(kind: str, shapes: Sequence, approach: clearance.ClosestApproach) -> None:
        for i, shape in enumerate(shapes):
            seg = int(approach.segment[i])
            out.append(FenceClearance(shape.label, kind, bool(shape.inclusion),
                                      float(approach.clearance_m[i]), margin,
                                      float(approach.time_s[i]), int(segment_leg[seg])))

    if airspace.circles:
        c = airspace.circles
        add("circle", c, clearance.circle_clearances(
            tau_c, breakpoints_s, np.array([x.center_ne_m for x in c], dtype=float),
            np.array([x.radius_m for x in c], dtype=float), np.array([x.inclusion for x in c])))
    if airspace.polygons:
        p = airspace.polygons
        add("polygon", p, clearance.polygon_clearances(
            tau_c, breakpoints_s, [np.array(x.vertices_ne_m, dtype=float) for x in p],
            np.array([x.inclusion for x in p])))
    if airspace.max_alt_m is not None:
        approach = clearance.ceiling_clearance(tau_c, breakpoints_s, float(airspace.max_alt_m))
        seg = int(approach.segment[0])
        out.append(FenceClearance(f"ceiling {airspace.max_alt_m:g} m above home", "ceiling", True,
                                  float(approach.clearance_m[0]), margin,
                                  float(approach.time_s[0]), int(segment_leg[seg])))
    return tuple(out)


def measure_trajectory(tau_c: FloatArray, breakpoints_s: FloatArray, segment_leg: IntArray,
                       leg_start_ned_m: FloatArray, leg_end_ned_m: FloatArray,
                       allowed_horizontal_m: FloatArray, allowed_vertical_m: FloatArray,
                       airspace: Airspace) -> Measurement:
    """Exact fence clearances and per-leg corridor deviations of one trajectory.

    tau_c `(6, K, 3)` ascending τ-coefficients; breakpoints_s `(K+1,)`; segment_leg `(K,)` the
    leg of each segment (−1: a hold); leg_start/leg_end `(L, 3)` NED m; allowed_* `(L,)` m.
    """
    fences = _fences(airspace, tau_c, breakpoints_s, segment_leg)
    if leg_start_ned_m.shape[0]:
        dev = clearance.corridor_deviations(tau_c, breakpoints_s, segment_leg,
                                            leg_start_ned_m, leg_end_ned_m)
        h, v = dev.horizontal_m, dev.vertical_m
        ht, vt = dev.horizontal_time_s, dev.vertical_time_s
    else:
        h = v = ht = vt = np.zeros(0)
    return Measurement(fences, h, v, ht, vt, np.asarray(allowed_horizontal_m, float),
                       np.asarray(allowed_vertical_m, float))


def track_clearances(airspace: Airspace, time_s: FloatArray, points_ned_m: FloatArray
                     ) -> tuple[FenceClearance, ...]:
    """Clearance of sampled points `(M, 3)` NED m at `time_s` `(M,)` to every fence: each
    point is a constant piece, so this is the same exact distance the certificate uses
    (for a flown track, `report --plan`). time_s of each entry is the closest sample's."""
    m = points_ned_m.shape[0]
    if airspace.empty or m == 0:
        return ()
    tau_c = np.zeros((6, m, 3))
    tau_c[0] = points_ned_m
    fences = _fences(airspace, tau_c, np.arange(m + 1.0), np.full(m, -1, dtype=np.intp))
    index = np.clip(np.array([f.time_s for f in fences]).astype(np.intp), 0, m - 1)
    return tuple(replace(f, time_s=float(time_s[i]), leg_name="")
                 for f, i in zip(fences, index))


def return_leg_warnings(last_ned_m: FloatArray, airspace: Airspace, last_name: str
                        ) -> tuple[str, ...]:
    """Fences that RTL's straight return from the last waypoint `(3,)` to above home (at the
    same height, as PX4 and ArduPilot fly it from there) would come closer to than the
    margin: one line each. The vehicle flies that leg, not the plan, so these are warnings."""
    if airspace.empty:
        return ()
    start = np.asarray(last_ned_m, dtype=float).reshape(1, 3)
    end = np.array([[0.0, 0.0, start[0, 2]]])
    tau_c = straight_tau_coefficients(start, end)
    out = []
    for f in _fences(airspace, tau_c, np.array([0.0, 1.0]), np.zeros(1, dtype=np.intp)):
        if not f.ok:
            out.append(f"end rtl: the vehicle's straight return from {last_name} to home "
                       f"{describe_fence(f)} (the margin is {f.required_m:g} m); PX4 and "
                       "ArduPilot fly it themselves: add a waypoint or a rally point")
    return tuple(out)


def straight_tau_coefficients(start_ned_m: FloatArray, end_ned_m: FloatArray) -> FloatArray:
    """τ-coefficients `(6, L, 3)` of the straight legs start + (end − start)·τ."""
    c = np.zeros((6, start_ned_m.shape[0], 3))
    c[0] = start_ned_m
    c[1] = end_ned_m - start_ned_m
    return c


def check_straight_legs(points_ned_m: FloatArray, names: Sequence[str], airspace: Airspace,
                        source: str | Path | None) -> None:
    """InputError unless every waypoint `(N, 3)` and every straight leg between consecutive
    waypoints keeps the airspace margin to every fence. `names` `(N,)` name the waypoints
    ("item 3"); the error names the waypoint or the leg, the fence and the distance."""
    if airspace.empty:
        return
    # Every leg's line holds its start (τ = 0, exactly the waypoint), so the legs and the last
    # waypoint (a zero-length leg) decide in one pass; only a failure needs the naming below.
    if points_ned_m.shape[0] >= 2:
        start = np.concatenate([points_ned_m[:-1], points_ned_m[-1:]])
        end = np.concatenate([points_ned_m[1:], points_ned_m[-1:]])
        fences = _fences(airspace, straight_tau_coefficients(start, end),
                         np.arange(start.shape[0] + 1.0), np.arange(start.shape[0]))
        if all(f.ok for f in fences):
            return
    # Each waypoint as a zero-length leg, then each leg: the first failure is the one named.
    for start, end, what in (
            (points_ned_m, points_ned_m, lambda j: f"waypoint {names[j]}"),
            (points_ned_m[:-1], points_ned_m[1:],
             lambda j: f"leg {names[j]} → {names[j + 1]} (the straight line itself)")):
        if start.shape[0] == 0:
            continue
        tau_c = straight_tau_coefficients(start, end)
        legs = np.arange(start.shape[0])
        fences = _fences(airspace, tau_c, np.arange(start.shape[0] + 1.0), legs)
        for f in fences:
            if not f.ok:
                raise InputError(source, f"{describe_fence(f)}: no smoothing can keep the plan "
                                 f"{f.required_m:g} m clear of it", item=what(f.leg))


def describe_fence(f: FenceClearance) -> str:
    """One phrase for messages and reports: "goes 10.60 m inside exclusion circle 'x'",
    "comes within 0.50 m of …", "rises 2.00 m above the ceiling …"."""
    if f.kind == "ceiling":
        target = f"the {f.label}"
    else:
        target = f"{'inclusion' if f.inclusion else 'exclusion'} {f.kind} '{f.label}'"
    if f.clearance_m < 0:
        side = "outside" if f.inclusion or f.kind == "ceiling" else "inside"
        if f.kind == "ceiling":
            return f"rises {-f.clearance_m:.2f} m above {target}"
        return f"goes {-f.clearance_m:.2f} m {side} {target}"
    return f"comes within {f.clearance_m:.2f} m of {target}"


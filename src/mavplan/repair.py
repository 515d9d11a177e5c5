"""Compile, certify, repair: the loop that makes a plan stay where the pilot allowed.

`fit_to_airspace` builds the trajectory through the mission's waypoints, measures it exactly
(`mavplan.certify.measure_trajectory`) and, while a fence or a corridor is violated, changes
the plan and builds again. Each violating leg climbs one rung per round:

1. a knot: a waypoint inserted on the leg's straight line at the foot of the worst point
   (the largest corridor deviation, or the closest approach to the fence), so the curve is
   pinned to the line there; at most `KNOTS_PER_LEG` per leg;
2. a stop at both ends of the leg: with v = a = 0 at both ends and every knot on the line, the
   optimal junction solve is linear in the positions and gives exactly the straight line.

The straight legs are checked first (`certify.check_straight_legs`), so stopping everywhere
always certifies; after `MAX_ROUNDS` rounds every leg still violating is stopped at once, and
so is any leg a stop elsewhere breaks, round after round. Only a leg stopped at both ends
that still fails is refused, naming the leg, the fence and the distance.
Nothing here writes files: the compiler returns a certified plan or raises.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from mavplan.certify import (Certificate, Corridors, Measurement, check_straight_legs,
                             describe_fence, measure_trajectory, return_leg_warnings)
from mavplan.errors import InfeasibleError
from mavplan.mission.model import EndAction, Mission, PositionNed, Waypoint, waypoint_names
from mavplan.trajectory.piecewise import PiecewiseQuintic
from mavplan.trajectory.quintic import local_to_tau

FloatArray = NDArray[np.float64]
KNOTS_PER_LEG = 2
MAX_ROUNDS = 6
_KNOT_SPACING = 0.05  # knots stay this fraction of the leg from its ends and from each other
# build(waypoints, leg_of_motion) → (trajectory, report); leg_of_motion `(M-1,)` maps its motion
# segments to the mission's legs (so errors name the mission's items).
Build = Callable[[Sequence[Waypoint], NDArray[np.intp]], tuple[PiecewiseQuintic, object]]


@dataclass(frozen=True)
class Fitted:
    """A trajectory whose certificate holds, the waypoints it was built through (the
    mission's, with knots inserted), its build report, its τ-coefficients, and where the
    mission's legs and their corridors are among those waypoints."""

    trajectory: PiecewiseQuintic
    report: object
    waypoints: tuple[Waypoint, ...]
    tau_coefficients: FloatArray
    certificate: Certificate
    corridors: Corridors


class _Legs:
    """The mission's legs (waypoint k → k+1) and the working waypoint list with knots."""

    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self.original = list(mission.waypoints)
        self.positions = np.array([w.position.as_tuple() for w in self.original], dtype=float)
        self.names = waypoint_names(self.original)
        count = max(len(self.original) - 1, 0)
        arrive = self.original[1:]
        self.allowed_h = np.array([w.corridor_m if w.corridor_m is not None else mission.corridor_m
                                   for w in arrive], dtype=float).reshape(count)
        self.allowed_v = np.array([w.corridor_vertical_m if w.corridor_vertical_m is not None
                                   else mission.corridor_vertical_m for w in arrive],
                                  dtype=float).reshape(count)
        self.knots: list[list[float]] = [[] for _ in range(count)]  # λ along each leg
        self.stopped = np.zeros(len(self.original), bool)
        self.rung = np.zeros(count, np.intp)

    def working(self) -> tuple[list[Waypoint], NDArray[np.intp]]:
        """Waypoints to build through, and the leg of each motion segment `(M-1,)`."""
        out: list[Waypoint] = []
        leg_of_motion: list[int] = []
        for k, w in enumerate(self.original):
            out.append(replace(w, speed_m_s=0.0) if self.stopped[k] else w)
            if k + 1 < len(self.original):
                a, b = self.positions[k], self.positions[k + 1]
                for lam in sorted(self.knots[k]):
                    n, e, d = (a + lam * (b - a)).tolist()
                    out.append(Waypoint(position=PositionNed(n, e, d)))
                    leg_of_motion.append(k)
                leg_of_motion.append(k)
        return out, np.array(leg_of_motion, dtype=np.intp)

    def leg_name(self, leg: int) -> str:
        return f"leg {self.names[leg]} → {self.names[leg + 1]}"


def _segment_leg(report, leg_of_motion: NDArray[np.intp], segment_count: int) -> NDArray[np.intp]:
    """`(K,)` leg of every trajectory segment (−1 for holds)."""
    seg_leg = np.full(segment_count, -1, dtype=np.intp)
    seg_leg[report.motion_segment_index] = leg_of_motion
    return seg_leg


def _knot_lambda(legs: _Legs, leg: int, trajectory: PiecewiseQuintic, time_s: float) -> float | None:
    """Where on the leg's straight line (fraction of its length) a knot pins the worst point,
    or None when the leg is too short or that place already has a knot."""
    a, b = legs.positions[leg], legs.positions[leg + 1]
    ab = b - a
    length_sq = float(ab @ ab)
    if length_sq < 1e-6:
        return None
    point = trajectory.evaluate(np.clip(time_s, trajectory.breakpoints_s[0],
                                        trajectory.breakpoints_s[-1]))
    lam = float(np.clip((point - a) @ ab / length_sq, _KNOT_SPACING, 1.0 - _KNOT_SPACING))
    if any(abs(lam - k) < _KNOT_SPACING for k in legs.knots[leg]):
        return None
    return lam


def _violations(m: Measurement) -> dict[int, tuple[float, str]]:
    """{leg: (plan time of the worst point, what is wrong)} for every violating leg."""
    out: dict[int, tuple[float, str]] = {}
    for f in m.fence_violations():
        if f.leg >= 0 and f.leg not in out:
            out[f.leg] = (f.time_s, f"{describe_fence(f)} (needs {f.required_m:g} m)")
    for j in m.corridor_violations().tolist():
        if j in out:
            continue
        h = m.horizontal_m[j] / m.allowed_horizontal_m[j]
        v = m.vertical_m[j] / m.allowed_vertical_m[j]
        if h >= v:
            out[j] = (float(m.horizontal_time_s[j]), f"strays {m.horizontal_m[j]:.2f} m from "
                      f"its line (corridor {m.allowed_horizontal_m[j]:g} m)")
        else:
            out[j] = (float(m.vertical_time_s[j]), f"strays {m.vertical_m[j]:.2f} m vertically "
                      f"from its line (corridor {m.allowed_vertical_m[j]:g} m)")
    return out


def fit_to_airspace(mission: Mission, build: Build,
                    source: str | Path | None = None) -> Fitted:
    """The mission's trajectory, repaired until its fences and corridors are certified.

    `build` (see Build) returns (trajectory, report) as `trajectory.build.build_trajectory`
    does (report.motion_segment_index maps motion segments to trajectory segments).
    Raises InputError when a waypoint or a straight leg itself violates a fence,
    InfeasibleError when no repair certifies the plan.
    """
    legs = _Legs(mission)
    check_straight_legs(legs.positions, legs.names, mission.airspace, source)
    repairs: list[str] = []
    # Past MAX_ROUNDS every round stops at least one more end, so this many always suffice.
    last_round = MAX_ROUNDS + len(legs.original) + 1
    for round_index in range(last_round + 1):
        waypoints, leg_of_motion = legs.working()
        trajectory, report = build(waypoints, leg_of_motion)
        tau = local_to_tau(trajectory.coefficients, trajectory.durations_s)
        seg_leg = _segment_leg(report, leg_of_motion, trajectory.segment_count)
        m = measure_trajectory(tau, trajectory.breakpoints_s, seg_leg, legs.positions[:-1],
                               legs.positions[1:], legs.allowed_h, legs.allowed_v,
                               mission.airspace)
        bad = _violations(m)
        if not bad:
            names = [legs.leg_name(j)[4:] for j in range(legs.allowed_h.size)]
            starts = (np.r_[0, np.flatnonzero(np.diff(leg_of_motion)) + 1, leg_of_motion.size]
                      if leg_of_motion.size else np.zeros(1))
            corridors = Corridors(starts.astype(np.intp), legs.allowed_h, legs.allowed_v)
            certificate = m.certificate(repairs, names)
            if mission.end_action == EndAction.RTL:
                certificate = replace(certificate, warnings=return_leg_warnings(
                    legs.positions[-1], mission.airspace, legs.names[-1]))
            return Fitted(trajectory, report, tuple(waypoints), tau, certificate, corridors)
        # A stop on one leg re-solves the whole path and may break another: stop that too.
        # Only a leg stopped at both ends that still fails (its straight line was cleared, so
        # never in exact arithmetic) is beyond repair.
        stuck = [leg for leg in sorted(bad) if legs.stopped[leg] and legs.stopped[leg + 1]]
        if stuck or round_index == last_round:
            leg = stuck[0] if stuck else min(bad)
            how = "even with a stop at both ends" if stuck else \
                f"after {round_index} rounds of repair"
            raise InfeasibleError(f"{legs.leg_name(leg)} {bad[leg][1]} {how}", segment=leg,
                                  limit="airspace", source=source)
        for leg, (time_s, problem) in sorted(bad.items()):
            lam = None
            if legs.rung[leg] < KNOTS_PER_LEG and round_index < MAX_ROUNDS:
                lam = _knot_lambda(legs, leg, trajectory, time_s)
            if lam is not None:
                legs.knots[leg].append(lam)
                legs.rung[leg] += 1
                length = float(np.linalg.norm(legs.positions[leg + 1] - legs.positions[leg]))
                repairs.append(f"{legs.leg_name(leg)} {problem}: knot inserted "
                               f"{lam * length:.1f} m along the leg")
            else:
                ends = [k for k in (leg, leg + 1) if not legs.stopped[k]]
                legs.stopped[[leg, leg + 1]] = True
                legs.rung[leg] = KNOTS_PER_LEG + 1
                what = " and ".join(legs.names[k] for k in ends) or "both ends (already)"
                repairs.append(f"{legs.leg_name(leg)} {problem}: stop at {what}")
    raise AssertionError("unreachable")  # the last round returns or raises

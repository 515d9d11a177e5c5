"""Checks a plan read from a file must pass before it is flown (`check_trajectory`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from mavplan.trajectory.piecewise import PiecewiseQuintic

if TYPE_CHECKING:
    from mavplan.plan import Plan

MAX_PLAN_DURATION_S = 86_400.0     # a day: longer than any multicopter flight
_WAYPOINT_TOLERANCE_M = 1e-3
_SANE_POSITION_M = 1e6             # beyond any mission (missions stay within 100 km)
_SANE_DERIVATIVE = 1e4             # m/s, m/s²


def check_trajectory(plan: Plan) -> None:
    """ValueError unless the trajectory is the one its waypoints describe: it rests at
    every waypoint from its arrival time to the end of its hold, ends at the last one, and
    its positions, velocities and accelerations are finite and of a sane size.

    A plan file is JSON anyone can edit; without this a damaged coefficient or breakpoint
    would load and stream infinite or absurd setpoints (or a year-long sample table)."""
    from mavplan.plan import sample_times
    duration = plan.duration_s
    times, holds = plan.waypoint_times_s, plan.waypoint_hold_s
    if not 0 < duration <= MAX_PLAN_DURATION_S:
        raise ValueError(f"trajectory: duration {duration:g} s outside (0, {MAX_PLAN_DURATION_S:g}]")
    if np.any(holds < 0) or np.any(np.diff(times) < 0):
        raise ValueError("waypoints: times must increase and holds be ≥ 0")
    if abs(times[-1] + holds[-1] - duration) > 1e-6 * max(1.0, duration):
        raise ValueError(f"trajectory: duration {duration:g} s does not end at the last "
                         f"waypoint's time plus hold ({times[-1] + holds[-1]:g} s)")
    probe = np.concatenate([times, times + holds, sample_times(duration, 1.0)])
    if np.any(probe < 0) or np.any(probe > duration * (1 + 1e-12)):
        raise ValueError("waypoints: time outside the trajectory")
    probe = np.clip(probe, 0.0, duration)
    with np.errstate(all="ignore"):
        values = [plan.evaluate(probe, k) for k in range(3)]
    for k, (what, bound) in enumerate((("position", _SANE_POSITION_M), ("velocity", _SANE_DERIVATIVE),
                                       ("acceleration", _SANE_DERIVATIVE))):
        if not np.all(np.abs(values[k]) <= bound):   # NaN fails too
            raise ValueError(f"trajectory: {what} not finite or beyond {bound:g}")
    _check_continuity(plan.trajectory)
    n = len(times)
    off = np.maximum(np.abs(values[0][:n] - plan.waypoints_ned_m).max(axis=1),
                     np.abs(values[0][n:2 * n] - plan.waypoints_ned_m).max(axis=1))
    worst = int(np.argmax(off))
    if off[worst] > _WAYPOINT_TOLERANCE_M:
        raise ValueError(f"trajectory: misses waypoint {worst} by {off[worst]:.3g} m "
                         "(coefficients do not match the waypoints)")


def _check_continuity(trajectory: PiecewiseQuintic) -> None:
    """ValueError unless position, velocity and acceleration are continuous at every
    junction and the end (C2, as compiled): each segment's end state, from its own
    coefficients, meets the next segment's start state."""
    c, h = trajectory.coefficients, np.diff(trajectory.breakpoints_s)[:, None]
    with np.errstate(all="ignore"):
        end = [sum(c[m] * h ** (5 - m) for m in range(6)),
               sum((5 - m) * c[m] * h ** (4 - m) for m in range(5)),
               sum((5 - m) * (4 - m) * c[m] * h ** (3 - m) for m in range(4))]
    start = [c[5], c[4], 2.0 * c[3]]
    for k, (what, tolerance) in enumerate((("position", 1e-3), ("velocity", 1e-3),
                                           ("acceleration", 1e-2))):
        jump = np.abs(end[k][:-1] - start[k][1:])
        if not np.all(jump <= tolerance * np.maximum(1.0, np.abs(start[k][1:]))):
            segment = int(np.argmax(np.nan_to_num(jump, nan=np.inf).max(axis=1)))
            raise ValueError(f"trajectory: {what} jumps between segments {segment} and "
                             f"{segment + 1} (coefficients do not join up)")
        if not np.all(np.isfinite(end[k])):
            raise ValueError(f"trajectory: {what} not finite at a segment end")

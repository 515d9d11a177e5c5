"""Waypoints that follow a smooth trajectory within a tolerance, for AUTO-mode flight.

A vehicle flying a mission in AUTO goes (roughly) straight from waypoint to waypoint, so
the error of a waypoint list against the trajectory is the chord error: the largest
distance between the curve and the straight line joining consecutive waypoints. The
trajectory's breakpoints are always kept; each span is split recursively at its
midpoint until the sampled chord error is at most the tolerance.

Pure numpy: no MAVLink here. `densified_mission_items` turns the points into
MissionItem values (NAV_TAKEOFF, DO_CHANGE_SPEED, NAV_WAYPOINT, the end action) that
link/ uploads like any other mission.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from mavplan.limits import MAX_POINTS, MAX_TOLERANCE_M, MIN_TOLERANCE_M
from mavplan.mission.geodesy import ned_to_geodetic
from mavplan.mission.model import EndAction, MissionItem
from mavplan.trajectory.piecewise import PiecewiseQuintic

NAV_WAYPOINT, NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF, DO_CHANGE_SPEED = 16, 20, 21, 22, 178
FRAME_MISSION, FRAME_GLOBAL_RELATIVE_ALT_INT = 2, 6
_SAMPLES_PER_SPAN = 16
_MAX_DEPTH = 24


class DensifyError(ValueError):
    """The tolerance is out of range or needs more than `max_points` waypoints."""


def chord_error_m(trajectory: PiecewiseQuintic, t0_s: float, t1_s: float,
                  samples: int = _SAMPLES_PER_SPAN) -> float:
    """Largest sampled distance (m) between the curve on [t0, t1] and its chord."""
    t = np.linspace(t0_s, t1_s, samples + 2)
    points = trajectory.evaluate(t, outside="hold")
    start, end = points[0], points[-1]
    chord = end - start
    length = float(np.linalg.norm(chord))
    offsets = points - start
    if length < 1e-9:
        return float(np.max(np.linalg.norm(offsets, axis=1)))
    along = offsets @ (chord / length)
    nearest = start + np.clip(along, 0.0, length)[:, None] * (chord / length)
    return float(np.max(np.linalg.norm(points - nearest, axis=1)))


def densify_times(trajectory: PiecewiseQuintic, tolerance_m: float,
                  max_points: int = MAX_POINTS) -> NDArray[np.float64]:
    """`(M,)` increasing times, breakpoints included, whose chords stay within tolerance.

    The work is bounded: each chord test either splits a span or keeps a point, so at most
    2·max_points chord tests run before DensifyError is raised."""
    if not MIN_TOLERANCE_M <= tolerance_m <= MAX_TOLERANCE_M:
        raise DensifyError(f"tolerance must be within {MIN_TOLERANCE_M:g}..{MAX_TOLERANCE_M:g} m, "
                           f"not {tolerance_m:g}")
    times: list[float] = [float(trajectory.breakpoints_s[0])]
    if trajectory.breakpoints_s.shape[0] > max_points:
        raise DensifyError(f"the trajectory alone has more than {max_points} breakpoints")

    def split(t0: float, t1: float, depth: int) -> None:
        if len(times) > max_points:
            raise DensifyError(f"tolerance {tolerance_m:g} m needs more than {max_points} "
                               f"waypoints")
        if depth < _MAX_DEPTH and chord_error_m(trajectory, t0, t1) > tolerance_m:
            middle = 0.5 * (t0 + t1)
            split(t0, middle, depth + 1)
            split(middle, t1, depth + 1)
        else:
            times.append(t1)

    for t0, t1 in zip(trajectory.breakpoints_s[:-1], trajectory.breakpoints_s[1:]):
        if t1 > t0:
            split(float(t0), float(t1), 0)
    return np.asarray(times)


def densify(trajectory: PiecewiseQuintic, tolerance_m: float
            ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(times `(M,)` s, positions `(M, 3)` NED m) of the densified waypoint list."""
    times = densify_times(trajectory, tolerance_m)
    return times, trajectory.evaluate(times, outside="hold")


def densified_mission_items(plan: Any, tolerance_m: float,
                            speed_step_m_s: float = 0.25) -> list[MissionItem]:
    """Mission items that fly `plan` (a Plan: home, trajectory, waypoint times and holds,
    end action) in AUTO: take-off to the first point, then one NAV_WAYPOINT per densified
    point, with DO_CHANGE_SPEED whenever the chord's mean speed changes by more than
    `speed_step_m_s`, holds where the plan holds, and the plan's end action."""
    times, positions = densify(plan.trajectory, tolerance_m)
    lat, lon, _alt = ned_to_geodetic(positions[:, 0], positions[:, 1], positions[:, 2], plan.home)
    lat, lon = np.atleast_1d(lat), np.atleast_1d(lon)
    relative_alt = -positions[:, 2]
    holds = {round(float(t), 6): float(h) for t, h in
             zip(plan.waypoint_times_s, plan.waypoint_hold_s) if h > 0}
    items: list[MissionItem] = [MissionItem(
        0, FRAME_GLOBAL_RELATIVE_ALT_INT, NAV_TAKEOFF, param4=float("nan"),
        x=plan.home.lat_deg, y=plan.home.lon_deg, z=float(relative_alt[0]), current=1)]
    last_speed = None
    for k in range(1, len(times)):
        dt = times[k] - times[k - 1]
        speed = float(np.linalg.norm(positions[k] - positions[k - 1]) / dt) if dt > 0 else 0.0
        if speed > 0.1 and (last_speed is None or abs(speed - last_speed) > speed_step_m_s):
            items.append(MissionItem(len(items), FRAME_MISSION, DO_CHANGE_SPEED, param1=1.0,
                                     param2=round(speed, 2), param3=-1.0))
            last_speed = speed
        items.append(MissionItem(len(items), FRAME_GLOBAL_RELATIVE_ALT_INT, NAV_WAYPOINT,
                                 param1=holds.get(round(float(times[k]), 6), 0.0),
                                 param2=tolerance_m, param4=float("nan"), x=float(lat[k]),
                                 y=float(lon[k]), z=float(relative_alt[k])))
    if plan.end_action == EndAction.RTL:
        items.append(MissionItem(len(items), FRAME_MISSION, NAV_RETURN_TO_LAUNCH))
    elif plan.end_action == EndAction.LAND:
        items.append(MissionItem(len(items), FRAME_GLOBAL_RELATIVE_ALT_INT, NAV_LAND,
                                 param4=float("nan"), x=float(lat[-1]), y=float(lon[-1])))
    return items

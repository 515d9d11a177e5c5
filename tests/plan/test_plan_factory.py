"""A real Plan for the plan tests, built without time allocation: quintics through the
waypoints at chosen durations (junctions.solve_quintics), holds as stationary segments."""

from __future__ import annotations

import math

import numpy as np

from mavplan.compiler import plan_from_trajectory
from mavplan.mission.model import (EndAction, GeodeticPoint, Limits, Mission, MissionItem, NotFlown,
                                   PositionNed, Waypoint, Weights)
from mavplan.trajectory.junctions import solve_quintics
from mavplan.trajectory.piecewise import PiecewiseQuintic
from mavplan.trajectory.quintic import stationary_coefficients

# Take-off climb, a leg heading south-south-east then one south-south-west (the heading
# crosses ±180°), a waypoint with given yaw and a hold, a vertical descent, a last leg north.
WAYPOINTS = [(0, 0, -10), (-30, 5, -10), (-60, -5, -12), (-40, -30, -12), (-40, -30, -4),
             (5, -30, -6)]
DURATIONS = [6.0, 9.0, 9.0, 8.0, 7.0, 10.0]  # one more than legs: index 3 is the hold at wp 3
HOLD_AT, HOLD_S, GIVEN_YAW_DEG = 3, 8.0, 135.0


def make_plan(weights: Weights = Weights(), name: str = "factory") -> "Plan":  # noqa: F821
    legs = [DURATIONS[i] for i in range(len(DURATIONS)) if i != HOLD_AT]
    p = np.array(WAYPOINTS, dtype=float)
    first = solve_quintics(p[:HOLD_AT + 1], legs[:HOLD_AT], stop=_stops(HOLD_AT + 1))
    second = solve_quintics(p[HOLD_AT:], legs[HOLD_AT:], stop=_stops(len(p) - HOLD_AT))
    coef = np.concatenate([first, stationary_coefficients(p[HOLD_AT:HOLD_AT + 1]), second], axis=1)
    breaks = np.concatenate([[0.0], np.cumsum(DURATIONS)])
    traj = PiecewiseQuintic(breaks, coef)
    times = np.concatenate([[0.0], np.cumsum(legs[:HOLD_AT]),
                            np.cumsum(legs[:HOLD_AT]).max() + HOLD_S + np.cumsum(legs[HOLD_AT:])])
    wps = tuple(Waypoint(PositionNed(*map(float, w)), hold_s=HOLD_S if i == HOLD_AT else 0.0,
                         yaw_deg=GIVEN_YAW_DEG if i == HOLD_AT else None, source_seq=i + 1)
                for i, w in enumerate(WAYPOINTS))
    items = tuple(MissionItem(seq=i + 1, frame=3, command=16, param4=math.nan, x=47.0 + i * 1e-4,
                              y=8.5, z=-w[2]) for i, w in enumerate(WAYPOINTS))
    camera = MissionItem(seq=9, frame=2, command=203, param1=1.0, param2=math.inf)
    fence = (MissionItem(seq=0, frame=3, command=5003, param1=1.0, x=47.0, y=8.5, mission_type=1),)
    rally = (MissionItem(seq=0, frame=3, command=5100, x=47.001, y=8.501, z=30.0, mission_type=2),)
    mission = Mission(home=GeodeticPoint(47.0, 8.5, 412.25), waypoints=wps,
                      limits=Limits(horizontal_speed_m_s=12.0, vertical_speed_m_s=3.0,
                                    horizontal_acceleration_m_s2=5.0,
                                    vertical_acceleration_m_s2=4.0),
                      weights=weights, stream_rate_hz=50.0, end_action=EndAction.LAND, name=name,
                      items=items + (camera,), not_flown=(NotFlown(camera, "camera command"),),
                      fence=fence, rally=rally, autopilot=12)
    return plan_from_trajectory(mission, traj, times)


def _stops(n: int) -> np.ndarray:
    stop = np.zeros(n, bool)
    stop[[0, -1]] = True
    return stop


def test_factory_plan_hits_waypoints_at_their_times():
    plan = make_plan()
    np.testing.assert_allclose(plan.evaluate(plan.waypoint_times_s), plan.waypoints_ned_m, atol=1e-9)
    hold_start = plan.waypoint_times_s[HOLD_AT]
    held = plan.evaluate(np.linspace(hold_start, hold_start + HOLD_S, 9))
    np.testing.assert_allclose(held, np.broadcast_to(WAYPOINTS[HOLD_AT], held.shape), atol=1e-12)
    assert plan.segment_count == len(DURATIONS)
    assert plan.duration_s == sum(DURATIONS)

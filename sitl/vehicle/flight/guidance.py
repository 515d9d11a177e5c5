"""Guidance of the shared flight behaviours: what position the vehicle is sent to, and how fast.

Each manoeuvre returns a Guidance (a position target in local NED plus speed limits). The
cascade controller in sitl.core flies it; speed limits come from the personality's tuning
(sitl.vehicle.flight.tuning), as an autopilot's position controller takes them from its
parameters (PX4 MPC_*, ArduPilot WPNAV_*).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.core.sim import Setpoint

from .target import TargetNed
from .tuning import Tuning

Vec3 = tuple[float, float, float]
LAND_SLOW_ALT_M = 10.0   # below this height the descent slows to land_speed_m_s (PX4 MPC_LAND_ALT1-like)


@dataclass(frozen=True)
class Guidance:
    """Position target (NED m), yaw (rad, NaN = keep) and speed limits (m/s)."""

    position_ned_m: Vec3
    yaw_rad: float
    horizontal_speed_m_s: float
    up_speed_m_s: float
    down_speed_m_s: float
    landing: bool = False


def horizontal_distance(a: Vec3, b: Vec3) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def heading_to(src: Vec3, dst: Vec3, fallback: float) -> float:
    """Yaw facing from src to dst (PX4 MIS_YAWMODE 0), or fallback when nearly above it."""
    if horizontal_distance(src, dst) < 2.0:
        return fallback
    return math.atan2(dst[1] - src[1], dst[0] - src[0])


def goto(tuning: Tuning, target: Vec3, yaw: float, speed_m_s: float | None = None) -> Guidance:
    cruise = speed_m_s if speed_m_s is not None else tuning.cruise_speed_m_s
    cruise = max(0.5, min(cruise, tuning.max_horizontal_speed_m_s))
    return Guidance(target, yaw, cruise, tuning.up_speed_m_s, tuning.down_speed_m_s)


def climb(tuning: Tuning, xy: Vec3, altitude_m: float, yaw: float) -> Guidance:
    """Vertical take-off to `altitude_m` above home at the take-off climb rate."""
    return Guidance((xy[0], xy[1], -altitude_m), yaw, tuning.cruise_speed_m_s,
                    min(tuning.takeoff_speed_m_s, tuning.up_speed_m_s), tuning.down_speed_m_s)


def descend(tuning: Tuning, xy: Vec3, position: Vec3, yaw: float) -> Guidance:
    """Land at xy: the target lies below ground so the descent rate limit sets the speed."""
    height = -position[2]
    rate = tuning.land_speed_m_s if height < LAND_SLOW_ALT_M else tuning.down_speed_m_s
    return Guidance((xy[0], xy[1], position[2] + 5.0), yaw, tuning.cruise_speed_m_s,
                    tuning.up_speed_m_s, rate, landing=True)


def stopping_point(tuning: Tuning, position: Vec3, velocity: Vec3) -> Vec3:
    """Where braking at the tuning's deceleration from `velocity` ends (PX4 and ArduPilot do
    not snap back to where a hold was asked): position + v·|v| / (2·a), horizontally."""
    k = math.hypot(velocity[0], velocity[1]) / (2.0 * max(tuning.horizontal_accel_m_s2, 0.5))
    return (position[0] + velocity[0] * k, position[1] + velocity[1] * k, position[2])


def reached(tuning: Tuning, position: Vec3, target: Vec3, radius_m: float | None = None) -> bool:
    """Multicopter acceptance: inside the horizontal radius and the vertical acceptance."""
    radius = radius_m if radius_m is not None and radius_m > 0.0 else tuning.acceptance_radius_m
    return (horizontal_distance(position, target) <= radius
            and abs(position[2] - target[2]) <= tuning.altitude_acceptance_m)


Limits = tuple[float, float, float, float]  # horizontal, up, down speed (m/s), tilt (deg)


def to_setpoint(g: Guidance | TargetNed | None, tuning: Tuning,
                position: Vec3) -> tuple[Setpoint, Limits, TargetNed | None]:
    """The simulator setpoint and limits for this tick, and the target to report in
    POSITION_TARGET_LOCAL_NED (None when idle on the ground)."""
    t = tuning
    if isinstance(g, TargetNed):
        limits = (t.max_horizontal_speed_m_s, t.up_speed_m_s, t.down_speed_m_s, t.tilt_max_deg)
        return (Setpoint(g.position_ned_m, g.velocity_ned_m_s, g.acceleration_ned_m_s2, g.yaw_rad,
                         g.yaw_rate_rad_s), limits, g)
    if g is None:  # idle: press on the ground
        limits = (t.cruise_speed_m_s, t.up_speed_m_s, t.down_speed_m_s, t.tilt_max_deg)
        return Setpoint(position_ned_m=(position[0], position[1], position[2] + 1.0)), limits, None
    limits = (g.horizontal_speed_m_s, g.up_speed_m_s, g.down_speed_m_s, t.tilt_max_deg)
    return (Setpoint(position_ned_m=g.position_ned_m, yaw_rad=g.yaw_rad), limits,
            TargetNed(position_ned_m=g.position_ned_m, yaw_rad=g.yaw_rad))

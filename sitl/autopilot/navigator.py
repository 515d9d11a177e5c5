"""Per-mode guidance of the simulated PX4: what position the vehicle is sent to, and how fast.

Each manoeuvre returns a Guidance (a position target in local NED plus speed limits) and says
when it is done. The cascade controller in sitl.core flies it; speed limits come from the
MPC_* parameters, as PX4's position controller takes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from sitl.core.sim import Setpoint

from .offboard import OffboardTarget
from .px4_params import ParamTable

Vec3 = tuple[float, float, float]
LAND_SLOW_ALT_M = 10.0   # below this height PX4 descends at MPC_LAND_SPEED (MPC_LAND_ALT1-like)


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


def goto(params: ParamTable, target: Vec3, yaw: float, speed_m_s: float | None = None) -> Guidance:
    cruise = speed_m_s if speed_m_s is not None else params["MPC_XY_CRUISE"]
    cruise = max(0.5, min(cruise, params["MPC_XY_VEL_MAX"]))
    return Guidance(target, yaw, cruise, params["MPC_Z_VEL_MAX_UP"], params["MPC_Z_VEL_MAX_DN"])


def climb(params: ParamTable, xy: Vec3, altitude_m: float, yaw: float) -> Guidance:
    """Vertical take-off to `altitude_m` above home at MPC_TKO_SPEED."""
    return Guidance((xy[0], xy[1], -altitude_m), yaw, params["MPC_XY_CRUISE"],
                    min(params["MPC_TKO_SPEED"], params["MPC_Z_VEL_MAX_UP"]), params["MPC_Z_VEL_MAX_DN"])


def descend(params: ParamTable, xy: Vec3, position: Vec3, yaw: float) -> Guidance:
    """Land at xy: the target lies below ground so the descent rate limit sets the speed."""
    height = -position[2]
    rate = params["MPC_LAND_SPEED"] if height < LAND_SLOW_ALT_M else params["MPC_Z_VEL_MAX_DN"]
    return Guidance((xy[0], xy[1], position[2] + 5.0), yaw, params["MPC_XY_CRUISE"],
                    params["MPC_Z_VEL_MAX_UP"], rate, landing=True)


def stopping_point(params: ParamTable, position: Vec3, velocity: Vec3) -> Vec3:
    """Where braking at MPC_ACC_HOR from `velocity` ends (PX4 does not snap back to where a
    hold was asked): position + v·|v| / (2·a), horizontally."""
    k = math.hypot(velocity[0], velocity[1]) / (2.0 * max(params["MPC_ACC_HOR"], 0.5))
    return (position[0] + velocity[0] * k, position[1] + velocity[1] * k, position[2])


def reached(params: ParamTable, position: Vec3, target: Vec3, radius_m: float | None = None) -> bool:
    """PX4 multicopter acceptance: inside the horizontal radius and NAV_MC_ALT_RAD vertically."""
    radius = radius_m if radius_m is not None and radius_m > 0.0 else params["NAV_ACC_RAD"]
    return (horizontal_distance(position, target) <= radius
            and abs(position[2] - target[2]) <= params["NAV_MC_ALT_RAD"])


class RtlPhase(Enum):
    CLIMB = 1
    RETURN = 2
    LAND = 3


class Rtl:
    """PX4 RTL: climb to RTL_RETURN_ALT if lower, fly home at that altitude, land."""

    def __init__(self, params: ParamTable, position: Vec3, landed: bool = False) -> None:
        self.params = params
        self.altitude_m = max(-position[2], params["RTL_RETURN_ALT"])
        self.phase = RtlPhase.CLIMB if -position[2] < self.altitude_m - 0.5 else RtlPhase.RETURN
        if landed:  # PX4: "already landed", RTL does not take off again
            self.phase = RtlPhase.LAND
        self.start = position

    def guidance(self, position: Vec3, yaw: float) -> Guidance:
        p = self.params
        home_high = (0.0, 0.0, -self.altitude_m)
        if self.phase is RtlPhase.CLIMB:
            target = (self.start[0], self.start[1], -self.altitude_m)
            if abs(position[2] - target[2]) <= p["NAV_MC_ALT_RAD"]:
                self.phase = RtlPhase.RETURN
            return Guidance(target, yaw, p["MPC_XY_CRUISE"], p["MPC_Z_VEL_MAX_UP"], p["MPC_Z_VEL_MAX_DN"])
        if self.phase is RtlPhase.RETURN:
            if horizontal_distance(position, home_high) <= 1.0:
                self.phase = RtlPhase.LAND
            else:
                return goto(p, home_high, heading_to(position, home_high, yaw))
        return descend(p, (0.0, 0.0, 0.0), position, yaw)


Limits = tuple[float, float, float, float]  # horizontal, up, down speed (m/s), tilt (deg)


def to_setpoint(g: Guidance | OffboardTarget | None, params: ParamTable,
                position: Vec3) -> tuple[Setpoint, Limits, OffboardTarget | None]:
    """The simulator setpoint and limits for this tick, and the target to report in
    POSITION_TARGET_LOCAL_NED (None when idle on the ground)."""
    p = params
    if isinstance(g, OffboardTarget):
        limits = (p["MPC_XY_VEL_MAX"], p["MPC_Z_VEL_MAX_UP"], p["MPC_Z_VEL_MAX_DN"], p["MPC_TILTMAX_AIR"])
        return (Setpoint(g.position_ned_m, g.velocity_ned_m_s, g.acceleration_ned_m_s2, g.yaw_rad,
                         g.yaw_rate_rad_s), limits, g)
    if g is None:  # idle: press on the ground
        limits = (p["MPC_XY_CRUISE"], p["MPC_Z_VEL_MAX_UP"], p["MPC_Z_VEL_MAX_DN"], p["MPC_TILTMAX_AIR"])
        return Setpoint(position_ned_m=(position[0], position[1], position[2] + 1.0)), limits, None
    limits = (g.horizontal_speed_m_s, g.up_speed_m_s, g.down_speed_m_s, p["MPC_TILTMAX_AIR"])
    return (Setpoint(position_ned_m=g.position_ned_m, yaw_rad=g.yaw_rad), limits,
            OffboardTarget(position_ned_m=g.position_ned_m, yaw_rad=g.yaw_rad))

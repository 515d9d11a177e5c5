"""MAV_CMD_DO_ORBIT flown as PX4's orbit flight task (flight_mode_manager FlightTaskOrbit).

PX4 reports the orbit as main mode POSCTL, sub mode ORBIT (px4_custom_mode.h). On entry the
orbit is 1 m at 1 m/s around the current position; a command changes what it gives:
p1 radius (m, the sign is the direction: positive clockwise seen from above, NaN = keep),
p2 tangential speed (m/s, NaN = keep), p3 yaw behaviour (ORBIT_YAW_BEHAVIOUR, NaN = keep:
0 front to the centre, 1 hold the initial heading, 2 uncontrolled, 3 front tangent to the
circle, 4 pilot controlled), p5/p6 centre latitude/longitude (NaN = keep), p7 centre altitude
AMSL (NaN = keep). The radius is clipped to 1..MC_ORBIT_RAD_MAX, the speed to 10 m/s and then
to the 2 m/s² centripetal limit (v² < a·r). Away from the circle (more than 2 m radially, or
NAV_MC_ALT_RAD vertically) the vehicle first flies to its nearest point at MPC_XY_CRUISE facing
the centre; on it, it flies the tangential velocity with a radial correction and the
centripetal acceleration as feed-forward, at the centre's altitude.
"""

from __future__ import annotations

import math

from sitl.vehicle.flight.guidance import Guidance
from sitl.vehicle.flight.target import TargetNed
from sitl.vehicle.params import ParamStore

Vec3 = tuple[float, float, float]
RADIUS_MIN_M = 1.0
SPEED_MAX_M_S = 10.0
CENTRIPETAL_MAX_M_S2 = 2.0
ON_CIRCLE_M = 2.0
YAW_TO_CENTRE, YAW_HOLD_INITIAL, YAW_UNCONTROLLED, YAW_TANGENT, YAW_PILOT = 0, 1, 2, 3, 4


class Orbit:
    """One orbit: centre (local NED), signed speed (positive clockwise), radius, yaw rule."""

    def __init__(self, params: ParamStore, position: Vec3, yaw_rad: float) -> None:
        self.params = params
        self.centre_ned_m: Vec3 = position
        self.radius_m, self.speed_m_s = self._sanitise(RADIUS_MIN_M, 1.0)
        self.yaw_behaviour = int(params["MC_ORBIT_YAW_MOD"])
        self.initial_yaw_rad = yaw_rad

    def _sanitise(self, radius_m: float, speed_m_s: float) -> tuple[float, float]:
        radius = max(RADIUS_MIN_M, min(abs(radius_m), self.params["MC_ORBIT_RAD_MAX"]))
        speed = max(-SPEED_MAX_M_S, min(speed_m_s, SPEED_MAX_M_S))
        if speed * speed >= CENTRIPETAL_MAX_M_S2 * radius:  # slower rather than wider: safer
            speed = math.copysign(math.sqrt(CENTRIPETAL_MAX_M_S2 * radius), speed)
        return radius, speed

    def apply(self, radius_m: float, speed_m_s: float, yaw_behaviour: float,
              centre_ne: tuple[float, float] | None, centre_down_m: float | None, yaw_rad: float) -> None:
        """A DO_ORBIT's parameters (NaN / None = keep what the orbit has)."""
        clockwise = self.speed_m_s > 0
        radius, speed = self.radius_m, abs(self.speed_m_s)
        if math.isfinite(radius_m):
            clockwise, radius = radius_m > 0, abs(radius_m)
        if math.isfinite(speed_m_s):
            speed = speed_m_s
        self.radius_m, self.speed_m_s = self._sanitise(radius, speed if clockwise else -speed)
        if math.isfinite(yaw_behaviour) and 0 <= int(yaw_behaviour) <= YAW_PILOT:
            self.yaw_behaviour = int(yaw_behaviour)
        self.initial_yaw_rad = yaw_rad
        n, e, d = self.centre_ned_m
        if centre_ne is not None:
            n, e = centre_ne
        if centre_down_m is not None:
            d = centre_down_m
        self.centre_ned_m = (n, e, d)

    def on_circle(self, position: Vec3) -> bool:
        cn, ce, cd = self.centre_ned_m
        return (abs(math.hypot(position[0] - cn, position[1] - ce) - self.radius_m) < ON_CIRCLE_M
                and abs(position[2] - cd) < self.params["NAV_MC_ALT_RAD"])

    def guidance(self, position: Vec3, yaw_rad: float) -> Guidance | TargetNed:
        cn, ce, cd = self.centre_ned_m
        dn, de = position[0] - cn, position[1] - ce
        dist = math.hypot(dn, de)
        un, ue = (dn / dist, de / dist) if dist > 1e-6 else (1.0, 0.0)
        if not self.on_circle(position):
            p = self.params
            target = (cn + un * self.radius_m, ce + ue * self.radius_m, cd)
            return Guidance(target, math.atan2(-ue, -un), p["MPC_XY_CRUISE"], p["MPC_Z_VEL_MAX_UP"],
                            p["MPC_Z_VEL_MAX_DN"])
        v, r = self.speed_m_s, self.radius_m
        correction = r - dist
        velocity = (-ue * v + correction * un, un * v + correction * ue, math.nan)
        acceleration = (-un * v * v / r, -ue * v * v / r, math.nan)
        yaw, yaw_rate = math.nan, math.nan
        if self.yaw_behaviour == YAW_HOLD_INITIAL:
            yaw = self.initial_yaw_rad
        elif self.yaw_behaviour == YAW_TANGENT:
            s = math.copysign(1.0, v)
            yaw, yaw_rate = math.atan2(s * dn, -s * de), v / r
        elif self.yaw_behaviour in (YAW_UNCONTROLLED, YAW_PILOT):
            pass  # no stick in an orbit: the heading is left alone
        else:
            yaw, yaw_rate = math.atan2(-de, -dn), v / r
        return TargetNed((math.nan, math.nan, cd), velocity, acceleration, yaw, yaw_rate)

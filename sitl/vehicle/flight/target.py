"""A setpoint a ground station sent (PX4 offboard, ArduPilot GUIDED), decoded to local NED.

The type_mask bits are MAVLink's POSITION_TARGET_TYPEMASK (common.xml), which both autopilots
report in POSITION_TARGET_LOCAL_NED.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

IGNORE_X, IGNORE_Y, IGNORE_Z = 1, 2, 4
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 8, 16, 32
IGNORE_AX, IGNORE_AY, IGNORE_AZ = 64, 128, 256
FORCE_SET = 512
IGNORE_YAW, IGNORE_YAW_RATE = 1024, 2048

Vec3 = tuple[float, float, float]
NAN3: Vec3 = (math.nan, math.nan, math.nan)


@dataclass(frozen=True)
class TargetNed:
    """A decoded setpoint in local NED (m, m/s, m/s², rad, rad/s); NaN = not given."""

    position_ned_m: Vec3 = NAN3
    velocity_ned_m_s: Vec3 = NAN3
    acceleration_ned_m_s2: Vec3 = NAN3
    yaw_rad: float = math.nan
    yaw_rate_rad_s: float = math.nan

    @property
    def type_mask(self) -> int:
        """The POSITION_TARGET_TYPEMASK of what is given, for POSITION_TARGET_LOCAL_NED."""
        mask = 0
        bits = ((self.position_ned_m, (IGNORE_X, IGNORE_Y, IGNORE_Z)),
                (self.velocity_ned_m_s, (IGNORE_VX, IGNORE_VY, IGNORE_VZ)),
                (self.acceleration_ned_m_s2, (IGNORE_AX, IGNORE_AY, IGNORE_AZ)))
        for vec, flags in bits:
            for v, f in zip(vec, flags):
                if math.isnan(v):
                    mask |= f
        if math.isnan(self.yaw_rad):
            mask |= IGNORE_YAW
        if math.isnan(self.yaw_rate_rad_s):
            mask |= IGNORE_YAW_RATE
        return mask


def rotate_by_heading(v_frd: Vec3, yaw_rad: float) -> Vec3:
    """A (forward, right, down) vector in the heading-aligned level frame → NED."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return (c * v_frd[0] - s * v_frd[1], s * v_frd[0] + c * v_frd[1], v_frd[2])

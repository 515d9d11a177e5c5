"""SET_POSITION_TARGET_LOCAL_NED under ArduCopter's rules (ArduCopter/GCS_MAVLink_Copter.cpp
`handle_message_set_position_target_local_ned`; ArduCopter/defines.h ignore groups).

A group (position, velocity, acceleration) counts as ignored when any of its bits is set.
Accepted: pos, vel, acc, pos+vel, pos+vel+acc, vel+acc; frames LOCAL_NED (1), LOCAL_OFFSET_NED
(7), BODY_NED (8), BODY_OFFSET_NED (9), body frames rotated by yaw only, offset frames (and
BODY_NED position) relative to the current position. Anything else, FORCE with acceleration,
or a velocity that is NaN or beyond 1000 m/s, makes GUIDED stop (hold where it is).
"""

from __future__ import annotations

import math

from sitl.vehicle.flight.target import NAN3, TargetNed

POS_IGNORE, VEL_IGNORE, ACC_IGNORE = 0b111, 0b111000, 0b111000000
FORCE_SET, YAW_IGNORE, YAW_RATE_IGNORE = 512, 1024, 2048
LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED = 1, 7, 8, 9
_ACCEPTED = {(True, False, False), (False, True, False), (False, False, True),
             (True, True, False), (True, True, True), (False, True, True)}

Vec3 = tuple[float, float, float]
UNUSED_HERE: Vec3 = NAN3   # `here_ned_m` of a LOCAL_NED target, which does not read it


def _rotate_yaw(v: Vec3, yaw: float) -> Vec3:
    c, s = math.cos(yaw), math.sin(yaw)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def _finite(v: Vec3) -> bool:
    isfinite = math.isfinite
    return isfinite(v[0]) and isfinite(v[1]) and isfinite(v[2])


def decode(frame: int, type_mask: int, position: Vec3, velocity: Vec3, acceleration: Vec3,
           yaw: float, yaw_rate: float, here_ned_m: Vec3, vehicle_yaw_rad: float
           ) -> tuple[TargetNed | None, str]:
    """(target, "") for a followed setpoint, or (None, why) for one that makes GUIDED stop."""
    if frame not in (LOCAL_NED, LOCAL_OFFSET_NED, BODY_NED, BODY_OFFSET_NED):
        return None, f"frame {frame} unsupported"
    use = (not type_mask & POS_IGNORE, not type_mask & VEL_IGNORE, not type_mask & ACC_IGNORE)
    if use not in _ACCEPTED:
        return None, f"type_mask {type_mask:#06x} is no accepted combination"
    if type_mask & FORCE_SET and use[2]:
        return None, "force not supported"
    if (use[0] and not _finite(position)) or (use[1] and not _finite(velocity)) or \
            (use[2] and not _finite(acceleration)):
        return None, "not finite"
    if use[1] and (abs(velocity[0]) > 1000.0 or abs(velocity[1]) > 1000.0 or abs(velocity[2]) > 1000.0):
        return None, "velocity out of range"
    body = frame in (BODY_NED, BODY_OFFSET_NED)
    pos, vel, acc = (tuple(map(float, position)) if use[0] else NAN3,
                     tuple(map(float, velocity)) if use[1] else NAN3,
                     tuple(map(float, acceleration)) if use[2] else NAN3)
    if body:
        pos = _rotate_yaw(pos, vehicle_yaw_rad) if use[0] else pos  # type: ignore[arg-type]
        vel = _rotate_yaw(vel, vehicle_yaw_rad) if use[1] else vel  # type: ignore[arg-type]
        acc = _rotate_yaw(acc, vehicle_yaw_rad) if use[2] else acc  # type: ignore[arg-type]
    if use[0] and frame != LOCAL_NED:
        pos = (here_ned_m[0] + pos[0], here_ned_m[1] + pos[1], here_ned_m[2] + pos[2])
    yaw_v = math.nan if type_mask & YAW_IGNORE or not math.isfinite(yaw) else float(yaw)
    if body and math.isfinite(yaw_v):
        yaw_v += vehicle_yaw_rad   # body frames: yaw is relative
    rate_v = math.nan if type_mask & YAW_RATE_IGNORE or not math.isfinite(yaw_rate) else float(yaw_rate)
    return TargetNed(pos, vel, acc, yaw_v, rate_v), ""  # type: ignore[arg-type]

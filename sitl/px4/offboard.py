"""SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT → simulator setpoints, as PX4's receiver does.

PX4 (mavlink_receiver.cpp, facts §2): each ignored field becomes NaN; the FORCE bit with an
acceleration is rejected; only LOCAL_NED (1) and BODY_NED (8) frames are accepted (BODY_OFFSET_NED
and LOCAL_OFFSET_NED are dropped as invalid); in BODY_NED position is dropped, velocity is rotated
by the heading only (forward/right/down in a level frame, so a forward velocity flies level
whatever the pitch) and acceleration by the full attitude (PX4-Autopilot issue 23255 describes
this asymmetry); a message with no finite position, velocity or acceleration component is
invalid. A valid message is the offboard "proof of life" whatever the mode.
"""

from __future__ import annotations

import math
from sitl.core.params import GRAVITY_M_S2
from sitl.core.rotation import quat_normalize, quat_rotate, quat_yaw
from sitl.vehicle.flight.target import (FORCE_SET, IGNORE_AX, IGNORE_AY, IGNORE_AZ, IGNORE_VX,
                                       IGNORE_VY, IGNORE_VZ, IGNORE_X, IGNORE_Y, IGNORE_YAW,
                                       IGNORE_YAW_RATE, IGNORE_Z, NAN3, TargetNed, Vec3,
                                       rotate_by_heading)

FRAME_LOCAL_NED, FRAME_BODY_NED = 1, 8
GLOBAL_FRAMES = {5: "amsl", 6: "relative", 0: "amsl", 3: "relative"}

# Anything beyond this is treated as corrupt rather than a setpoint.
_MAX_ABS = 1.0e6


_NAN = math.nan
LEVEL_NORTH = (1.0, 0.0, 0.0, 0.0)   # an attitude for the frames that do not read it


def _pick(values: Vec3, mask: int, flags: tuple[int, int, int]) -> Vec3:
    """Each component, NaN where its bit of `mask` ignores it."""
    x, y, z = values
    fx, fy, fz = flags
    return (_NAN if mask & fx else float(x), _NAN if mask & fy else float(y),
            _NAN if mask & fz else float(z))


def _sane(values: Vec3) -> bool:
    """Every component NaN (not given) or finite and below _MAX_ABS: abs(NaN) >= _MAX_ABS is
    false, abs(±inf) >= _MAX_ABS true."""
    x, y, z = values
    return not (abs(x) >= _MAX_ABS or abs(y) >= _MAX_ABS or abs(z) >= _MAX_ABS)


def _given(values: Vec3) -> bool:
    """Some component is not NaN."""
    x, y, z = values
    return x == x or y == y or z == z


def decode_local_ned(frame: int, type_mask: int, position: Vec3, velocity: Vec3,
                     acceleration: Vec3, yaw: float, yaw_rate: float,
                     attitude_wxyz: tuple[float, float, float, float]) -> tuple[TargetNed | None, str]:
    """Decode one SET_POSITION_TARGET_LOCAL_NED; returns (target, "") or (None, reason)."""
    if frame not in (FRAME_LOCAL_NED, FRAME_BODY_NED):
        return None, f"SET_POSITION_TARGET_LOCAL_NED coordinate frame {frame} unsupported"
    pos = _pick(position, type_mask, (IGNORE_X, IGNORE_Y, IGNORE_Z))
    vel = _pick(velocity, type_mask, (IGNORE_VX, IGNORE_VY, IGNORE_VZ))
    acc = _pick(acceleration, type_mask, (IGNORE_AX, IGNORE_AY, IGNORE_AZ))
    yaw_v = math.nan if type_mask & IGNORE_YAW else float(yaw)
    rate_v = math.nan if type_mask & IGNORE_YAW_RATE else float(yaw_rate)
    has_acc = _given(acc)
    if type_mask & FORCE_SET and has_acc:
        return None, "SET_POSITION_TARGET_LOCAL_NED force not supported"
    if not (_sane(pos) and _sane(vel) and _sane(acc) and _sane((yaw_v, rate_v, 0.0))):
        return None, "SET_POSITION_TARGET_LOCAL_NED value out of range"
    if frame == FRAME_BODY_NED:
        pos = NAN3
        if _given(vel):
            vel = rotate_by_heading(tuple(0.0 if math.isnan(v) else v for v in vel),  # type: ignore[arg-type]
                                    quat_yaw(attitude_wxyz))
        if has_acc:
            acc = quat_rotate(attitude_wxyz, tuple(0.0 if math.isnan(a) else a for a in acc))  # type: ignore[arg-type]
    if not (_given(pos) or _given(vel) or _given(acc)):
        return None, "SET_POSITION_TARGET_LOCAL_NED invalid"
    return TargetNed(pos, vel, acc, yaw_v, rate_v), ""


ATTITUDE_IGNORE = 128


def decode_attitude_target(type_mask: int, q_wxyz: tuple[float, float, float, float], thrust: float,
                           hover_thrust: float) -> tuple[TargetNed | None, str]:
    """SET_ATTITUDE_TARGET (q + collective thrust 0..1) as the equivalent acceleration setpoint.

    The thrust vector along body -z, scaled so that hover_thrust balances gravity, plus gravity,
    gives the NED acceleration the attitude and thrust would produce; yaw comes from q.
    Body-rate setpoints (ATTITUDE_IGNORE) are not supported by the simulator's controller.
    """
    if type_mask & ATTITUDE_IGNORE:
        return None, "SET_ATTITUDE_TARGET body rates unsupported"
    w, x, y, z = q_wxyz
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not (math.isfinite(norm) and norm > 0.5 and math.isfinite(thrust) and 0.0 <= thrust <= 1.0):
        return None, "SET_ATTITUDE_TARGET invalid"
    q = quat_normalize(q_wxyz)
    specific = thrust / max(hover_thrust, 1e-3) * GRAVITY_M_S2
    ax, ay, az = quat_rotate(q, (0.0, 0.0, -specific))
    return TargetNed(acceleration_ned_m_s2=(ax, ay, az + GRAVITY_M_S2),
                          yaw_rad=quat_yaw(q)), ""

"""MANUAL_CONTROL sticks flown as PX4's Position (POSCTL) and Altitude (ALTCTL) modes fly them.

PX4 (mavlink_receiver.cpp handle_message_manual_control; flight_mode_manager FlightTaskManual*):
x (pitch) and y (roll) in -1000..1000, z (throttle) in 0..1000 with 500 the centre of a
self-centring stick, r (yaw) in -1000..1000. Each stick passes PX4's expo_deadzone
(deadzone MPC_HOLD_DZ, expo MPC_XY_MAN_EXPO / MPC_Z_MAN_EXPO / MPC_YAW_EXPO). Then:
- POSCTL: x, y → horizontal velocity in the heading frame, full stick = MPC_VEL_MANUAL; sticks
  centred → brake and hold the stopping point.
- ALTCTL: x, y → tilt, full stick = MPC_MAN_TILT_MAX (as a horizontal acceleration g·tan(tilt));
  sticks centred → level, the vehicle drifts.
- both: throttle above / below centre → climb up to MPC_Z_VEL_MAX_UP / sink up to
  MPC_Z_VEL_MAX_DN, centred → hold altitude; r → yaw rate up to MPC_MAN_Y_MAX, centred → hold
  heading. On the ground the motors idle until the throttle asks to climb.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl.core.params import GRAVITY_M_S2

from sitl.vehicle.flight.guidance import stopping_point
from sitl.vehicle.flight.target import NAN3, TargetNed, rotate_by_heading
from sitl.vehicle.flight.tuning import Tuning
from sitl.vehicle.params import ParamStore

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Sticks:
    """Normalised sticks: pitch/roll/yaw in -1..1, throttle -1..1 (0 = centre); time received."""

    pitch: float
    roll: float
    throttle: float
    yaw: float
    time_s: float


def sticks_from_manual_control(x: int, y: int, z: int, r: int, time_s: float) -> Sticks:
    """MANUAL_CONTROL's integer axes → Sticks (PX4 maps z 0..1000 to throttle -1..1)."""
    def clip(v: float) -> float:
        return max(-1.0, min(1.0, v))
    return Sticks(clip(x / 1000.0), clip(y / 1000.0), clip(z / 500.0 - 1.0), clip(r / 1000.0), time_s)


def expo_deadzone(value: float, expo: float, deadzone: float) -> float:
    """PX4 math::expo_deadzone: remove the deadzone, rescale to ±1, then (1-e)·v + e·v³."""
    dz = max(0.0, min(0.99, deadzone))
    v = math.copysign(max(0.0, abs(value) - dz) / (1.0 - dz), value)
    e = max(0.0, min(1.0, expo))
    return (1.0 - e) * v + e * v * v * v


class ManualFlight:
    """Guidance of the stick-flown modes; holds what the centred sticks lock."""

    def __init__(self, params: ParamStore, tuning: Tuning) -> None:
        self.params = params
        self.tuning = tuning
        self._hold_xy: tuple[float, float] | None = None
        self._hold_z: float | None = None
        self._hold_yaw: float | None = None

    def reset(self) -> None:
        """Entering a manual mode: lock again on the next centred stick."""
        self._hold_xy = self._hold_z = self._hold_yaw = None

    def guidance(self, position_mode: bool, sticks: Sticks, position: Vec3, velocity: Vec3,
                 yaw_rad: float, landed: bool) -> TargetNed | None:
        """The setpoint for this period (None = idle on the ground)."""
        p = self.params
        dz = p["MPC_HOLD_DZ"]
        pitch = expo_deadzone(sticks.pitch, p["MPC_XY_MAN_EXPO"], dz)
        roll = expo_deadzone(sticks.roll, p["MPC_XY_MAN_EXPO"], dz)
        throttle = expo_deadzone(sticks.throttle, p["MPC_Z_MAN_EXPO"], dz)
        yaw_stick = expo_deadzone(sticks.yaw, p["MPC_YAW_EXPO"], dz)
        if landed and throttle <= 0.0:
            self.reset()
            return None
        # vertical: a climb rate around the centre, the altitude held when centred
        pos_z, vel_z = math.nan, math.nan
        if throttle == 0.0:
            if self._hold_z is None:
                self._hold_z = position[2]
            pos_z = self._hold_z
        else:
            self._hold_z = None
            vel_z = -throttle * (p["MPC_Z_VEL_MAX_UP"] if throttle > 0 else p["MPC_Z_VEL_MAX_DN"])
        # heading: a yaw rate, the heading held when centred
        yaw, yaw_rate = math.nan, math.nan
        if yaw_stick == 0.0:
            if self._hold_yaw is None:
                self._hold_yaw = yaw_rad
            yaw = self._hold_yaw
        else:
            self._hold_yaw = None
            yaw_rate = yaw_stick * math.radians(p["MPC_MAN_Y_MAX"])
        pos, vel, acc = [math.nan, math.nan, pos_z], [math.nan, math.nan, vel_z], list(NAN3)
        if position_mode:
            if pitch == 0.0 and roll == 0.0:
                if self._hold_xy is None:   # brake at MPC_ACC_HOR to the stopping point
                    self._hold_xy = stopping_point(self.tuning, position, velocity)[:2]
                pos[0], pos[1] = self._hold_xy
            else:
                self._hold_xy = None
                vn, ve, _ = rotate_by_heading((pitch, roll, 0.0), yaw_rad)
                speed = p["MPC_VEL_MANUAL"]
                vel[0], vel[1] = vn * speed, ve * speed
        else:
            tilt_max = math.radians(max(0.0, min(p["MPC_MAN_TILT_MAX"], 89.0)))
            an, ae, _ = rotate_by_heading((pitch, roll, 0.0), yaw_rad)
            scale = GRAVITY_M_S2 * math.tan(tilt_max)
            acc[0], acc[1] = an * scale, ae * scale
        return TargetNed(tuple(pos), tuple(vel), tuple(acc), yaw, yaw_rate)  # type: ignore[arg-type]

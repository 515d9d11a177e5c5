"""PX4's command handlers: COMMAND_LONG/INT with the MAV_RESULTs and STATUSTEXTs of PX4's
Commander and navigator. The commands every personality answers alike, and the decoding,
are sitl.vehicle.commands'."""

from __future__ import annotations

import math
from typing import Any, Protocol

from sitl.core.types import VehicleState
from sitl.vehicle.commands import (ACCEPTED, DENIED, FAILED, TEMPORARILY_REJECTED, UNSUPPORTED,
                                   state_finite)
from sitl.vehicle.flight.mission_runner import MAX_DISTANCE_FROM_HOME_M
from sitl.vehicle.geo import Home
from sitl.vehicle.params import ParamStore

from .modes import Mode, ModeRequest, decode_mode

FORCE_MAGIC = 21196
MAX_HEIGHT_M = 10_000.0
# FAILURE_UNIT values the simulator can honour, and FAILURE_TYPE OK / OFF / WRONG
FAILURE_UNIT_GPS, FAILURE_UNIT_SYSTEM_MOTOR, FAILURE_UNIT_RC_SIGNAL = 4, 101, 104
INJECTABLE_UNITS = frozenset({FAILURE_UNIT_GPS, FAILURE_UNIT_SYSTEM_MOTOR, FAILURE_UNIT_RC_SIGNAL})
FAILURE_OK, FAILURE_OFF, FAILURE_WRONG = 0, 1, 4
CONNECTED_ESC_MAX = 8   # esc_status_s: motor instances 1..8 are PX4's

__all__ = ["ACCEPTED", "DENIED", "FAILED", "TEMPORARILY_REJECTED", "UNSUPPORTED", "execute"]


class MissionControl(Protocol):
    valid: bool

    def set_current(self, seq: int) -> bool: ...
    def change_speed(self, speed_m_s: float) -> None: ...


class FenceCheck(Protocol):
    def arming_refusal(self, position: tuple[float, float, float], home: Home) -> str: ...


class Px4CommandTarget(Protocol):
    """What PX4's command handlers read from, and ask of, the autopilot."""

    mode: Mode
    armed: bool
    home: Home
    params: ParamStore
    runner: MissionControl
    geofence: FenceCheck

    @property
    def state(self) -> VehicleState: ...
    @property
    def geodetic(self) -> tuple[float, float, float]: ...
    @property
    def gps_fix(self) -> bool: ...
    @property
    def prearm_ok(self) -> bool: ...
    @property
    def offboard_signal(self) -> bool: ...

    def statustext(self, severity: int, text: str) -> None: ...
    def arm(self) -> None: ...
    def disarm(self, reason: str = "") -> None: ...
    def mode_refusal(self, mode: Mode) -> str: ...
    def set_mode(self, mode: Mode, *, takeoff_alt_m: float | None = None) -> None: ...
    def hold_at(self, position: tuple[float, float, float], yaw: float,
                speed_m_s: float | None = None) -> None: ...
    def start_orbit(self, p: list[float]) -> None: ...
    def inject_failure(self, unit: int, off: bool, instance: int = 0) -> None: ...


def execute(ap: Px4CommandTarget, cmd: int, p: list[float], frame: int | None) -> int:
    """PX4's handling of one command (p = param1..7, NaN = unset; `frame` that of a COMMAND_INT,
    None for a COMMAND_LONG); returns the MAV_RESULT."""
    s = ap.state
    if cmd == 400:  # COMPONENT_ARM_DISARM
        force = int(p[1]) == FORCE_MAGIC if math.isfinite(p[1]) else False
        if p[0] == 1.0:
            if ap.armed:
                return ACCEPTED
            if not state_finite(s):   # not even forced: a NaN state flies nowhere
                ap.statustext(3, "Arming denied: simulator state not finite")
                return DENIED
            why = _arm_refusal(ap) if not force else ""
            if why:
                ap.statustext(4, f"Arming denied: {why}")
                return TEMPORARILY_REJECTED
            ap.arm()
            ap.statustext(6, "Armed by external command\t")   # Commander: "Armed by %s\t"
            return ACCEPTED
        if not ap.armed:
            return ACCEPTED
        if not s.landed and not force:
            ap.statustext(4, "Disarming denied: not landed")
            return TEMPORARILY_REJECTED
        ap.disarm("Disarmed by external command\t")
        return ACCEPTED
    if cmd == 176:  # DO_SET_MODE: p1 base mode, p2 main, p3 sub
        # PX4 answers every refused switch with TEMPORARILY_REJECTED (Commander.cpp DO_SET_MODE)
        if not (math.isfinite(p[0]) and int(p[0]) & 1 and math.isfinite(p[1])):
            return TEMPORARILY_REJECTED
        request, mode = decode_mode(int(p[1]), int(p[2]) if math.isfinite(p[2]) else 0)
        if mode is None:
            ap.statustext(4, "Switching to this mode is not possible" if request is ModeRequest.NEEDS_RC
                          else "Unknown mode")
            return TEMPORARILY_REJECTED
        return _switch(ap, mode)
    if cmd == 22:  # NAV_TAKEOFF: p7 altitude AMSL, NaN = MIS_TAKEOFF_ALT
        alt = p[6] - ap.home.alt_m if math.isfinite(p[6]) else None
        if alt is not None and not 0.0 < alt <= MAX_HEIGHT_M:
            return DENIED
        return _switch(ap, Mode.TAKEOFF, takeoff_alt_m=alt)
    if cmd == 21:  # NAV_LAND
        return _switch(ap, Mode.LAND)
    if cmd == 20:  # NAV_RETURN_TO_LAUNCH
        return _switch(ap, Mode.RTL)
    if cmd == 17:  # NAV_LOITER_UNLIM
        return _switch(ap, Mode.LOITER)
    if cmd == 300:  # MISSION_START: p1 first item
        if math.isfinite(p[0]) and p[0] >= 0 and not ap.runner.set_current(int(p[0])):
            return DENIED
        return _switch(ap, Mode.MISSION)
    if cmd == 193:  # DO_PAUSE_CONTINUE
        return _switch(ap, Mode.MISSION if p[0] == 1.0 else Mode.LOITER)
    if cmd == 192:  # DO_REPOSITION: p4 yaw, p5/p6 lat/lon, p7 alt AMSL
        if not ap.armed or s.landed:
            return TEMPORARILY_REJECTED
        pos = s.position_ned_m
        lat, lon, alt = ap.home.to_geodetic(*pos)
        lat = p[4] if math.isfinite(p[4]) else lat
        lon = p[5] if math.isfinite(p[5]) else lon
        alt = p[6] if math.isfinite(p[6]) else alt
        if not (abs(lat) <= 90 and abs(lon) <= 180 and abs(alt - ap.home.alt_m) <= MAX_HEIGHT_M):
            return DENIED
        target = ap.home.to_ned(lat, lon, alt)
        if math.hypot(target[0], target[1]) > MAX_DISTANCE_FROM_HOME_M:
            return DENIED
        speed = p[0] if math.isfinite(p[0]) and 0.0 < p[0] <= 100.0 else None  # p1 ground speed
        ap.hold_at(target, p[3] if math.isfinite(p[3]) else math.nan, speed)
        return ACCEPTED
    if cmd == 34:  # DO_ORBIT: p1 radius (sign = direction), p2 speed, p3 yaw, p5/p6/p7 centre
        if ap.mode_refusal(Mode.ORBIT):   # Commander: FAILED, "Orbit command rejected"
            ap.statustext(2, "Orbit command rejected")
            return FAILED
        if math.isfinite(p[4]) != math.isfinite(p[5]) or \
                (math.isfinite(p[4]) and not (abs(p[4]) <= 90 and abs(p[5]) <= 180)):
            return DENIED
        if frame in (3, 6) and math.isfinite(p[6]):
            p[6] -= ap.home.alt_m   # PX4 takes an orbit's z as AMSL whatever the frame (MAVSDK: 3)
        if math.isfinite(p[6]) and abs(p[6] - ap.home.alt_m) > MAX_HEIGHT_M:
            return DENIED
        ap.start_orbit(p)
        return ACCEPTED
    if cmd == 420:  # INJECT_FAILURE: p1 unit, p2 type (0 OK, 1 OFF), p3 instance (0 = all)
        if ap.params["SYS_FAILURE_EN"] != 1:
            ap.statustext(4, "Failure injection disabled")
            return DENIED
        unit = int(p[0] + 0.5) if math.isfinite(p[0]) else -1
        kind = int(p[1] + 0.5) if math.isfinite(p[1]) else -1
        instance = int(p[2] + 0.5) if math.isfinite(p[2]) else 0
        if unit == FAILURE_UNIT_SYSTEM_MOTOR:
            return _motor_failure(ap, kind, instance)
        if unit not in INJECTABLE_UNITS or kind not in (FAILURE_OK, FAILURE_OFF):
            return UNSUPPORTED
        ap.inject_failure(unit, kind == FAILURE_OFF)
        return ACCEPTED
    if cmd == 178:  # DO_CHANGE_SPEED: p2 speed
        if math.isfinite(p[1]) and 0 < p[1] <= 100.0:
            ap.runner.change_speed(p[1])
            return ACCEPTED
        return DENIED
    return UNSUPPORTED


def _arm_refusal(ap: Px4CommandTarget) -> str:
    if not ap.gps_fix:
        return "no 3D GPS fix"
    if not ap.prearm_ok:
        return "battery low"
    if ap.mode is Mode.OFFBOARD and not ap.offboard_signal:
        return "no offboard signal"
    if ap.mode is Mode.MISSION and not ap.runner.valid:
        return "no valid mission"
    return ap.geofence.arming_refusal(ap.geodetic, ap.home)


def _switch(ap: Px4CommandTarget, mode: Mode, **kwargs: Any) -> int:
    why = ap.mode_refusal(mode)
    if why:
        ap.statustext(4, f"{mode.label} denied: {why}")
        return TEMPORARILY_REJECTED
    ap.set_mode(mode, **kwargs)
    return ACCEPTED


def _motor_failure(ap: Px4CommandTarget, kind: int, instance: int) -> int:
    """FAILURE_UNIT_SYSTEM_MOTOR as PX4's FailureInjector (commander) takes it: instance 0 = all
    motors, 1..8 = one; OFF blocks the motor (in SITL its thrust goes to zero), OK restores it
    (an OK beyond 1..8 is UNSUPPORTED), WRONG only falsifies the ESC report, which the
    simulator does not send, so it is accepted and changes nothing."""
    if kind == FAILURE_OK:
        if not 0 <= instance <= CONNECTED_ESC_MAX:
            return UNSUPPORTED
        ap.inject_failure(FAILURE_UNIT_SYSTEM_MOTOR, False, instance)
        return ACCEPTED
    if kind == FAILURE_OFF:
        if 0 <= instance <= CONNECTED_ESC_MAX:
            ap.inject_failure(FAILURE_UNIT_SYSTEM_MOTOR, True, instance)
        return ACCEPTED
    if kind == FAILURE_WRONG:
        return ACCEPTED
    return UNSUPPORTED

"""Inbound message handling: COMMAND_LONG/INT with PX4's MAV_RESULTs, SET_MODE, parameters,
offboard setpoints, TIMESYNC, PING, MAVLink FTP refusal, and the mission protocol hand-off."""

from __future__ import annotations

import math
import struct
from typing import TYPE_CHECKING, Any

from . import telemetry
from .mission_exec import MAX_DISTANCE_FROM_HOME_M
from .modes import Mode, ModeRequest, decode_custom_mode, decode_mode
from .offboard import OffboardTarget, decode_attitude_target, decode_local_ned

if TYPE_CHECKING:
    from .autopilot import Autopilot

ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
FORCE_MAGIC = 21196
MAX_HEIGHT_M = 10_000.0
_MISSION_MSGS = {"MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
                 "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT",
                 "MISSION_ACK"}
FTP_NAK, FTP_ERR_UNKNOWN_COMMAND = 129, 7
PARAM_ERROR_DOES_NOT_EXIST = 1
INT32_MAX = 2**31 - 1
# FAILURE_UNIT values the simulator can honour, and FAILURE_TYPE OK / OFF
FAILURE_UNIT_GPS, FAILURE_UNIT_RC_SIGNAL = 4, 104
INJECTABLE_UNITS = frozenset({FAILURE_UNIT_GPS, FAILURE_UNIT_RC_SIGNAL})
FAILURE_OK, FAILURE_OFF = 0, 1


def _for_us(ap: Autopilot, msg: Any) -> bool:
    ts = getattr(msg, "target_system", 0)
    tc = getattr(msg, "target_component", 0)
    return ts in (0, ap.sysid) and tc in (0, 1)


def dispatch(ap: Autopilot, msg: Any, src: tuple[int, int]) -> None:
    kind = msg.get_type()
    if kind in ("HEARTBEAT", "BAD_DATA", "UNKNOWN") or src == (ap.sysid, 1):
        return  # (our own packets reflected back by a shared port are not commands)
    if not _for_us(ap, msg):
        return
    if kind in ("COMMAND_LONG", "COMMAND_INT"):
        _command(ap, msg, src)
    elif kind == "SET_POSITION_TARGET_LOCAL_NED":
        ap.handle_local_ned_target(msg)
    elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
        ap.handle_global_target(msg)
    elif kind == "SET_ATTITUDE_TARGET":
        target, reason = decode_attitude_target(msg.type_mask, tuple(msg.q), msg.thrust, ap.sim.hover_thrust)
        _offboard(ap, target, reason)
    elif kind in _MISSION_MSGS:
        ap.protocol.handle(msg, src)
    elif kind.startswith("PARAM_"):
        _param(ap, kind, msg, src)
    elif kind == "MANUAL_CONTROL":
        ap.handle_manual_control(msg)
    elif kind == "SET_MODE":
        ap.handle_set_mode(msg.custom_mode)
    elif kind == "TIMESYNC":
        if msg.tc1 == 0:
            ap.send("timesync", tc1=int(ap.now_s * 1e9), ts1=msg.ts1)
    elif kind == "PING":
        if msg.target_system == 0:
            ap.send("ping", time_usec=ap.time_boot_us, seq=msg.seq, target_system=src[0],
                    target_component=src[1])
    elif kind == "FILE_TRANSFER_PROTOCOL":
        _refuse_ftp(ap, msg, src)


def local_ned_target(ap: Autopilot, msg: Any) -> None:
    """SET_POSITION_TARGET_LOCAL_NED as PX4 takes it (offboard proof of life in any mode)."""
    target, reason = decode_local_ned(
        msg.coordinate_frame, msg.type_mask, (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz),
        (msg.afx, msg.afy, msg.afz), msg.yaw, msg.yaw_rate, ap.state.attitude_wxyz)
    _offboard(ap, target, reason)


def set_mode_message(ap: Autopilot, custom_mode: int) -> None:
    """SET_MODE with a PX4 custom_mode word."""
    _request, mode = decode_custom_mode(custom_mode)
    if mode is not None and not ap.mode_refusal(mode):
        ap.set_mode(mode)


def _offboard(ap: Autopilot, target: OffboardTarget | None, reason: str) -> None:
    if target is None:  # PX4 drops it: no proof of life, no new setpoint
        ap.rejected_setpoints += 1
        ap.last_setpoint_rejection = reason
        return
    ap.offboard_target = target
    ap.offboard_time_s = ap.now_s


def global_target(ap: Autopilot, msg: Any) -> None:
    if msg.coordinate_frame not in (5, 6, 11) or msg.type_mask & 7 == 7:
        _offboard(ap, None, "unsupported")
        return
    alt = msg.alt if msg.coordinate_frame == 5 else ap.home.alt_m + msg.alt
    if not (abs(msg.lat_int) <= 900_000_000 and abs(msg.lon_int) <= 1_800_000_000 and math.isfinite(alt)):
        _offboard(ap, None, "out of range")
        return
    n, e, d = ap.home.to_ned(msg.lat_int * 1e-7, msg.lon_int * 1e-7, alt)
    target, reason = decode_local_ned(1, msg.type_mask, (n, e, d), (msg.vx, msg.vy, msg.vz),
                                      (msg.afx, msg.afy, msg.afz), msg.yaw, msg.yaw_rate,
                                      ap.state.attitude_wxyz)
    _offboard(ap, target, reason)


def _refuse_ftp(ap: Autopilot, msg: Any, src: tuple[int, int]) -> None:
    """NAK every MAVLink-FTP request so clients fall back to PARAM_REQUEST_LIST."""
    payload = bytes(msg.payload)
    if len(payload) < 12:
        return
    ap.ftp_refusals += 1
    reply = bytearray(251)
    reply[0:2] = payload[0:2]          # seq: echo (clients match on it)
    reply[2] = payload[2]              # session
    reply[3] = FTP_NAK
    reply[4] = 1                       # size of data
    reply[5] = payload[3]              # req_opcode
    reply[12] = FTP_ERR_UNKNOWN_COMMAND
    ap.send("file_transfer_protocol", target_network=0, target_system=src[0],
            target_component=src[1], payload=list(reply))


def param_value(ap: Autopilot, index: int) -> None:
    """PARAM_VALUE of the parameter at `index` (nothing if there is none)."""
    p = ap.params.at(index)
    if p is None:
        return
    ap.send("param_value", param_id=p.name.encode("ascii"), param_value=ap.params.encode(p.value, p.param_type),
            param_type=p.param_type, param_count=len(ap.params), param_index=index)


def _param_name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\0", 1)[0].strip()


def param_error(ap: Autopilot, name: str, index: int, src: tuple[int, int]) -> None:
    """PX4's answer to an unknown parameter name or index (mavlink_parameters.cpp, since PX4
    v1.16: PARAM_ERROR MAV_PARAM_ERROR_DOES_NOT_EXIST to the asker; up to v1.15 it stayed
    silent, which left a client such as MAVSDK retrying until its timeout)."""
    ap.send("param_error", target_system=src[0], target_component=src[1],
            param_id=name[:16].encode("ascii", "replace"), param_index=index,
            error=PARAM_ERROR_DOES_NOT_EXIST)


def _param(ap: Autopilot, kind: str, msg: Any, src: tuple[int, int]) -> None:
    if kind == "PARAM_REQUEST_LIST":
        ap.request_param_list()
    elif kind == "PARAM_REQUEST_READ":
        name = _param_name(msg.param_id) if msg.param_index < 0 else ""
        index = msg.param_index if msg.param_index >= 0 else ap.params.index_of(name)
        if index is not None and ap.params.at(index) is not None:
            param_value(ap, index)
        else:
            ap.unknown_param(name, msg.param_index if msg.param_index >= 0 else -1, src)
    elif kind == "PARAM_SET":
        name = _param_name(msg.param_id)
        index = ap.params.index_of(name)
        if index is None:
            ap.unknown_param(name, -1, src)
            return
        p = ap.params.at(index)
        value = ap.params.decode(msg.param_value, msg.param_type, p.param_type)  # type: ignore[union-attr]
        if value is not None and ap.params.accepts(name, value):
            ap.params.set(name, value)
            if name == "BAT1_CAPACITY" and value > 0:
                ap.battery.capacity_mah = value
            ap.announce_param_later(index)
        param_value(ap, index)


def _command(ap: Autopilot, msg: Any, src: tuple[int, int]) -> None:
    cmd = msg.command
    p = [msg.param1, msg.param2, msg.param3, msg.param4]
    if msg.get_type() == "COMMAND_INT":
        lat = msg.x * 1e-7 if msg.frame in (0, 3, 5, 6) else math.nan
        lon = msg.y * 1e-7 if msg.frame in (0, 3, 5, 6) else math.nan
        alt = msg.z + (ap.home.alt_m if msg.frame in (3, 6) else 0.0)
        # 0,0 and INT32_MAX mean "not given"; INT32_MIN is what a NaN latitude becomes when a
        # client (MAVSDK 4's do_orbit) casts it to an integer
        unset = (msg.x, msg.y) == (0, 0) or bool({INT32_MAX, -INT32_MAX - 1} & {msg.x, msg.y})
        p += [math.nan if unset else lat, math.nan if unset else lon, alt]
    else:
        p += [msg.param5, msg.param6, msg.param7]
    ap.command_frame = msg.frame if msg.get_type() == "COMMAND_INT" else None
    try:
        result = ap.execute_command(cmd, p, src)
    except (ValueError, OverflowError, TypeError, struct.error):  # absurd parameters: refused, never fatal
        result = DENIED
    ap.send("command_ack", command=cmd, result=result, target_system=src[0], target_component=src[1])
    followup = getattr(ap, "_followup", None)
    if followup is not None:
        ap._followup = None  # type: ignore[attr-defined]
        followup()


def _later(ap: Autopilot, fn: Any) -> None:
    """Send a requested message after the COMMAND_ACK, as PX4 does."""
    ap._followup = fn  # type: ignore[attr-defined]


def execute(ap: Autopilot, cmd: int, p: list[float], src: tuple[int, int]) -> int:
    """PX4's handling of one command (p = param1..7, NaN = unset); returns the MAV_RESULT."""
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
    if cmd == 224:  # DO_SET_MISSION_CURRENT
        return ACCEPTED if ap.runner.set_current(int(p[0])) else DENIED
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
        if ap.command_frame in (3, 6) and math.isfinite(p[6]):
            p[6] -= ap.home.alt_m   # PX4 takes an orbit's z as AMSL whatever the frame (MAVSDK: 3)
        if math.isfinite(p[6]) and abs(p[6] - ap.home.alt_m) > MAX_HEIGHT_M:
            return DENIED
        ap.start_orbit(p)
        return ACCEPTED
    if cmd == 420:  # INJECT_FAILURE: p1 unit, p2 type (0 OK, 1 OFF), p3 instance (0 = all)
        if ap.params["SYS_FAILURE_EN"] != 1:
            ap.statustext(4, "Failure injection disabled")
            return DENIED
        unit = int(p[0]) if math.isfinite(p[0]) else -1
        kind = int(p[1]) if math.isfinite(p[1]) else -1
        if unit not in INJECTABLE_UNITS or kind not in (FAILURE_OK, FAILURE_OFF):
            return UNSUPPORTED
        ap.inject_failure(unit, kind == FAILURE_OFF)
        return ACCEPTED
    if cmd == 178:  # DO_CHANGE_SPEED: p2 speed
        if math.isfinite(p[1]) and 0 < p[1] <= 100.0:
            ap.runner.speed_m_s = p[1]
            return ACCEPTED
        return DENIED
    if cmd == 179:  # DO_SET_HOME: p1 = 1 use current position
        from .geo import Home
        if p[0] == 1.0:
            ap.home = Home(*ap.geodetic)
        elif all(math.isfinite(v) for v in p[4:7]) and abs(p[4]) <= 90 and abs(p[5]) <= 180 \
                and -500.0 < p[6] < 10_000.0:
            ap.home = Home(p[4], p[5], p[6])
        else:
            return DENIED
        _later(ap, lambda: telemetry.home_position(ap))
        return ACCEPTED
    if cmd == 511:  # SET_MESSAGE_INTERVAL: p1 id, p2 µs
        ok = math.isfinite(p[0]) and math.isfinite(p[1]) and \
            ap.scheduler.set_interval_us(int(p[0]), p[1], ap.now_s)
        return ACCEPTED if ok else DENIED
    if cmd == 510:  # GET_MESSAGE_INTERVAL
        msg_id = int(p[0])
        if not 0 <= msg_id <= 0xFFFF:
            return DENIED
        _later(ap, lambda: ap.send("message_interval", message_id=msg_id,
                                   interval_us=ap.scheduler.interval_us(msg_id)))
        return ACCEPTED
    if cmd in (512, 520):  # REQUEST_MESSAGE / legacy REQUEST_AUTOPILOT_CAPABILITIES
        msg_id = telemetry.AUTOPILOT_VERSION if cmd == 520 else int(p[0])
        builder = telemetry.BUILDERS.get(msg_id)
        if builder is None:
            return DENIED
        _later(ap, lambda: builder(ap))
        return ACCEPTED
    return UNSUPPORTED


def state_finite(state: Any) -> bool:
    """Whether every number of a VehicleState is finite (a diverged simulation is not)."""
    vectors = (state.position_ned_m, state.velocity_ned_m_s, state.acceleration_ned_m_s2,
               state.attitude_wxyz, state.body_rates_frd_rad_s)
    return all(math.isfinite(v) for vector in vectors for v in vector)


def _arm_refusal(ap: Autopilot) -> str:
    if not ap.gps_fix:
        return "no 3D GPS fix"
    if not ap.prearm_ok:
        return "battery low"
    if ap.mode is Mode.OFFBOARD and not ap.offboard_signal:
        return "no offboard signal"
    if ap.mode is Mode.MISSION and not ap.runner.valid:
        return "no valid mission"
    return ap.geofence.arming_refusal(ap.geodetic, ap.home)


def _switch(ap: Autopilot, mode: Mode, **kwargs: Any) -> int:
    why = ap.mode_refusal(mode)
    if why:
        ap.statustext(4, f"{mode.label} denied: {why}")
        return TEMPORARILY_REJECTED
    ap.set_mode(mode, **kwargs)
    return ACCEPTED

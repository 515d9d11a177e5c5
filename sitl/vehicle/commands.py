"""Inbound message handling every personality shares: routing of decoded messages to the
vehicle, COMMAND_LONG/INT decoding and COMMAND_ACK, the commands every autopilot answers alike
(message intervals, REQUEST_MESSAGE, DO_SET_HOME, DO_SET_MISSION_CURRENT), the parameter
protocol, TIMESYNC, PING and the MAVLink-FTP refusal.

Nothing here writes the vehicle's state: it calls the vehicle's methods (`VehicleInbound`);
the personality's own commands are its `execute_command`.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import Any, Protocol

from . import telemetry
from .geo import Home
from .mission import MissionProtocol
from .params import ParamStore
from .telemetry import Scheduler, TelemetrySource

ACCEPTED, TEMPORARILY_REJECTED, DENIED, UNSUPPORTED, FAILED = 0, 1, 2, 3, 4
INT32_MAX = 2**31 - 1
MISSION_MESSAGES = {"MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_LIST",
                    "MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_CLEAR_ALL",
                    "MISSION_SET_CURRENT", "MISSION_ACK"}
FTP_NAK, FTP_ERR_UNKNOWN_COMMAND = 129, 7
# a command answered, and what to send right after its COMMAND_ACK (None = nothing)
Answer = tuple[int, Callable[[], None] | None]


class MissionCursor(Protocol):
    def set_current(self, seq: int) -> bool: ...


class VehicleInbound(TelemetrySource, Protocol):
    """What inbound handling asks of a vehicle of any personality."""

    params: ParamStore
    scheduler: Scheduler
    protocol: MissionProtocol
    TELEMETRY_BUILDERS: dict[int, Callable[[Any], None]]

    @property
    def now_s(self) -> float: ...
    @property
    def mission_cursor(self) -> MissionCursor: ...

    def set_home(self, home: Home) -> None: ...
    def execute_command(self, cmd: int, p: list[float], src: tuple[int, int],
                        frame: int | None = None) -> int: ...
    def handle_local_ned_target(self, msg: Any) -> None: ...
    def handle_global_target(self, msg: Any) -> None: ...
    def handle_attitude_target(self, msg: Any) -> None: ...
    def handle_manual_control(self, msg: Any) -> None: ...
    def handle_set_mode(self, custom_mode: int) -> None: ...
    def handle_request_data_stream(self, stream_id: int, rate_hz: int, start: bool) -> None: ...
    def request_param_list(self) -> None: ...
    def unknown_param(self, name: str, index: int, src: tuple[int, int]) -> None: ...
    def param_was_set(self, index: int, name: str, value: float) -> None: ...
    def ftp_refused(self) -> None: ...


def _for_us(ap: VehicleInbound, msg: Any) -> bool:
    ts = getattr(msg, "target_system", 0)
    tc = getattr(msg, "target_component", 0)
    return ts in (0, ap.sysid) and tc in (0, 1)


def dispatch(ap: VehicleInbound, msg: Any, src: tuple[int, int]) -> None:
    """Hand one decoded message from `src` (system, component) to the vehicle."""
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
        ap.handle_attitude_target(msg)
    elif kind in MISSION_MESSAGES:
        ap.protocol.handle(msg, src)
    elif kind.startswith("PARAM_"):
        _param(ap, kind, msg, src)
    elif kind == "MANUAL_CONTROL":
        ap.handle_manual_control(msg)
    elif kind == "SET_MODE":
        ap.handle_set_mode(msg.custom_mode)
    elif kind == "REQUEST_DATA_STREAM":
        ap.handle_request_data_stream(msg.req_stream_id, msg.req_message_rate, msg.start_stop != 0)
    elif kind == "TIMESYNC":
        if msg.tc1 == 0:
            ap.send("timesync", tc1=ap.time_boot_us * 1000, ts1=msg.ts1)
    elif kind == "PING":
        if msg.target_system == 0:
            ap.send("ping", time_usec=ap.time_boot_us, seq=msg.seq, target_system=src[0],
                    target_component=src[1])
    elif kind == "FILE_TRANSFER_PROTOCOL":
        _refuse_ftp(ap, msg, src)


def _refuse_ftp(ap: VehicleInbound, msg: Any, src: tuple[int, int]) -> None:
    """NAK every MAVLink-FTP request so clients fall back to PARAM_REQUEST_LIST."""
    payload = bytes(msg.payload)
    if len(payload) < 12:
        return
    ap.ftp_refused()
    reply = bytearray(251)
    reply[0:2] = payload[0:2]          # seq: echo (clients match on it)
    reply[2] = payload[2]              # session
    reply[3] = FTP_NAK
    reply[4] = 1                       # size of data
    reply[5] = payload[3]              # req_opcode
    reply[12] = FTP_ERR_UNKNOWN_COMMAND
    ap.send("file_transfer_protocol", target_network=0, target_system=src[0],
            target_component=src[1], payload=list(reply))


def param_value(ap: VehicleInbound, index: int) -> None:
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


def _param(ap: VehicleInbound, kind: str, msg: Any, src: tuple[int, int]) -> None:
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
            ap.param_was_set(index, name, value)
        param_value(ap, index)


def _command(ap: VehicleInbound, msg: Any, src: tuple[int, int]) -> None:
    cmd = msg.command
    p = [msg.param1, msg.param2, msg.param3, msg.param4]
    frame: int | None = None
    if msg.get_type() == "COMMAND_INT":
        frame = msg.frame
        lat = msg.x * 1e-7 if msg.frame in (0, 3, 5, 6) else math.nan
        lon = msg.y * 1e-7 if msg.frame in (0, 3, 5, 6) else math.nan
        alt = msg.z + (ap.home.alt_m if msg.frame in (3, 6) else 0.0)
        # 0,0 and INT32_MAX mean "not given"; INT32_MIN is what a NaN latitude becomes when a
        # client (MAVSDK 4's do_orbit) casts it to an integer
        unset = (msg.x, msg.y) == (0, 0) or bool({INT32_MAX, -INT32_MAX - 1} & {msg.x, msg.y})
        p += [math.nan if unset else lat, math.nan if unset else lon, alt]
    else:
        p += [msg.param5, msg.param6, msg.param7]
    followup = None
    try:
        answer = common_command(ap, cmd, p)
        if answer is None:
            result = ap.execute_command(cmd, p, src, frame)
        else:
            result, followup = answer
    except (ValueError, OverflowError, TypeError, struct.error):  # absurd parameters: refused, never fatal
        result = DENIED
    ap.send("command_ack", command=cmd, result=result, target_system=src[0], target_component=src[1])
    if followup is not None:
        followup()   # a requested message goes after the COMMAND_ACK, as PX4 and ArduPilot send it


def common_command(ap: VehicleInbound, cmd: int, p: list[float]) -> Answer | None:
    """A command every personality answers alike (p = param1..7, NaN = unset); None = not one
    of them (the personality's `execute_command` answers it)."""
    if cmd == 224:  # DO_SET_MISSION_CURRENT
        return (ACCEPTED if ap.mission_cursor.set_current(int(p[0])) else DENIED), None
    if cmd == 179:  # DO_SET_HOME: p1 = 1 use current position
        if p[0] == 1.0:
            ap.set_home(Home(*ap.geodetic))
        elif all(math.isfinite(v) for v in p[4:7]) and abs(p[4]) <= 90 and abs(p[5]) <= 180 \
                and -500.0 < p[6] < 10_000.0:
            ap.set_home(Home(p[4], p[5], p[6]))
        else:
            return DENIED, None
        return ACCEPTED, lambda: telemetry.home_position(ap)
    if cmd == 511:  # SET_MESSAGE_INTERVAL: p1 id, p2 µs
        ok = math.isfinite(p[0]) and math.isfinite(p[1]) and \
            ap.scheduler.set_interval_us(int(p[0]), p[1], ap.now_s)
        return (ACCEPTED if ok else DENIED), None
    if cmd == 510:  # GET_MESSAGE_INTERVAL
        msg_id = int(p[0])
        if not 0 <= msg_id <= 0xFFFF:
            return DENIED, None
        return ACCEPTED, lambda: ap.send("message_interval", message_id=msg_id,
                                         interval_us=ap.scheduler.interval_us(msg_id))
    if cmd in (512, 520):  # REQUEST_MESSAGE / legacy REQUEST_AUTOPILOT_CAPABILITIES
        msg_id = telemetry.AUTOPILOT_VERSION if cmd == 520 else int(p[0])
        builder = ap.TELEMETRY_BUILDERS.get(msg_id)
        if builder is None:
            return DENIED, None
        return ACCEPTED, lambda: builder(ap)
    return None


def state_finite(state: Any) -> bool:
    """Whether every number of a VehicleState is finite (a diverged simulation is not)."""
    vectors = (state.position_ned_m, state.velocity_ned_m_s, state.acceleration_ned_m_s2,
               state.attitude_wxyz, state.body_rates_frd_rad_s)
    return all(math.isfinite(v) for vector in vectors for v in vector)

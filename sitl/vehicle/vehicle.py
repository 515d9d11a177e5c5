"""The vehicle every personality is: the simulator's state as telemetry reads it, the outgoing
encoder (signed when a key is given), STATUSTEXT, the parameter protocol's pacing, counters of
what was refused, and the inbound dispatch (sitl.vehicle.commands).

A personality (through sitl.vehicle.flight.multicopter.Multicopter) subclasses `Vehicle` and
declares the hooks below marked "personality": its identity and modes, its telemetry set and
wire dialect, its command and setpoint handlers, its answer to unknown parameters and to
REQUEST_DATA_STREAM, and its control period (`tick`).
"""

from __future__ import annotations

import logging
import math
import struct
import time
from collections import deque
from types import ModuleType
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from sitl.core.sim import Simulator
from sitl.core.types import VehicleState

from . import telemetry
from .commands import MissionCursor, dispatch, param_value
from .geo import Home
from .params import ParamStore

_log = logging.getLogger(__name__)   # `mavplan sitl -v` shows it; nothing is configured here

PARAM_BURST = 4    # PARAM_VALUEs per 10 ms control period while listing: 400/s of vehicle time,
                   # paced so that a reader's default socket buffer (~270 datagrams) keeps up


class Vehicle:
    """A simulated autopilot on MAVLink, whatever its personality."""

    MAV_AUTOPILOT = 0   # personality: HEARTBEAT.autopilot
    LABEL = "vehicle"   # personality: how the server's status line names it
    FLIGHT_SW_VERSION = 0   # personality: AUTOPILOT_VERSION.flight_sw_version
    # personality: the telemetry set, message id → default rate [Hz of simulated time; 0 =
    # only when asked for], and how each message is built
    TELEMETRY_RATES_HZ: dict[int, float] = telemetry.DEFAULT_RATES_HZ
    TELEMETRY_BUILDERS: dict[int, Any] = telemetry.BUILDERS
    # personality: the MAVLink dialect it encodes with (its own messages, e.g. ArduPilot's MEMINFO)
    MAVLINK_DIALECT: ModuleType = mavlink2

    def __init__(self, sim: Simulator, writer: Any, *, home: Home, sysid: int, params: ParamStore,
                 signing_key: bytes | None = None, signing_state: Any = None) -> None:
        self.sim = sim
        self._state, self._state_time_s = sim.state, sim.time_s
        # derived from one snapshot, for the builders that read them in the same instant:
        # (snapshot, home, geodetic) and (snapshot, euler angles)
        self._geodetic_of: tuple[VehicleState, Home, tuple[float, float, float]] | None = None
        self._euler_of: tuple[VehicleState, tuple[float, float, float]] | None = None
        self.sysid = sysid
        self.home = home
        self.params = params
        self.mav = self.MAVLINK_DIALECT.MAVLink(writer, srcSystem=sysid, srcComponent=1)
        # A writer in the same process as its reader may take the message itself instead of
        # its bytes: `writer.send_message(mav, message)` does what `mav.send(message)` would
        # (sequence, counters) and returns True, or returns False (then the bytes are sent).
        self._send_message = getattr(writer, "send_message", None)
        if signing_key is not None:
            from .signing import configure
            configure(self.mav, signing_key, sign_outgoing=True, state=signing_state)
        self.scheduler = telemetry.Scheduler(self.telemetry_rates_hz())
        self.armed = False
        self.unix_start_s = time.time()
        # How long before the simulation began this vehicle booted (s): its clock reads that
        # much more (fleet vehicles are staggered, as real ones are never booted together).
        self.boot_offset_s = 0.0
        self.failsafe_events: list[tuple[float, str]] = []
        self.reached_events: list[tuple[float, int]] = []
        self.statustexts: deque[tuple[float, int, str]] = deque(maxlen=256)
        self._statustext_id = 0
        # counters of what was refused or went wrong (never fatal), for tests and diagnostics
        self.telemetry_errors = 0
        self.last_telemetry_error = ""
        self.handler_errors = 0
        self.last_handler_error = ""
        self.rejected_setpoints = 0
        self.last_setpoint_rejection = ""
        self.param_list_requests = 0
        self._param_list_next: int | None = None   # next index of a PARAM_REQUEST_LIST answer
        self._param_changed: list[int] = []        # set parameters announced once more
        self.ftp_refusals = 0

    # -- snapshot used by telemetry ----------------------------------------------------------
    @property
    def state(self) -> VehicleState:
        """The simulator's state now (one snapshot per physics instant)."""
        t = self.sim.time_s
        if t != self._state_time_s:  # one snapshot per physics instant, however often read
            self._state, self._state_time_s = self.sim.state, t
        return self._state

    @property
    def now_s(self) -> float:
        return self.sim.time_s

    @property
    def time_boot_ms(self) -> int:
        return int((self.sim.time_s + self.boot_offset_s) * 1000.0)

    @property
    def time_boot_us(self) -> int:
        return int((self.sim.time_s + self.boot_offset_s) * 1e6)

    @property
    def unix_time_us(self) -> int:
        return int((self.unix_start_s + self.sim.time_s) * 1e6)

    @property
    def geodetic(self) -> tuple[float, float, float]:
        state, home = self.state, self.home
        known = self._geodetic_of
        if known is not None and known[0] is state and known[1] is home:
            return known[2]
        geodetic = home.to_geodetic(*state.position_ned_m)
        self._geodetic_of = (state, home, geodetic)
        return geodetic

    @property
    def euler_rad(self) -> tuple[float, float, float]:
        state = self.state
        known = self._euler_of
        if known is not None and known[0] is state:
            return known[1]
        w, x, y, z = state.attitude_wxyz
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        euler = self._euler_of = state, (roll, pitch, yaw)
        return euler[1]

    @property
    def yaw_rad(self) -> float:
        return self.euler_rad[2]

    @property
    def rotor_thrust_max_n(self) -> float:
        """One rotor's full thrust (N), for SERVO_OUTPUT_RAW."""
        return float(getattr(getattr(self.sim, "params", None), "rotor_thrust_max_n", 7.07))

    @property
    def throttle_fraction(self) -> float:
        thrust = sum(self.state.motor_thrust_n)
        mass = getattr(getattr(self.sim, "params", None), "mass_kg", 1.5)
        return max(0.0, min(1.0, thrust / (2.0 * mass * 9.81)))

    # -- personality hooks ----------------------------------------------------------------
    def telemetry_rates_hz(self) -> dict[int, float]:
        """personality: the streams at boot, message id → Hz (TELEMETRY_RATES_HZ unless its
        parameters say otherwise)."""
        return dict(self.TELEMETRY_RATES_HZ)

    def handle_request_data_stream(self, stream_id: int, rate_hz: int, start: bool) -> None:
        """personality: REQUEST_DATA_STREAM (deprecated in MAVLink; PX4 does not handle it, so
        by default it changes nothing)."""

    @property
    def custom_mode(self) -> int:
        """personality: HEARTBEAT.custom_mode of the current mode."""
        raise NotImplementedError

    @property
    def mode_flags(self) -> int:
        """personality: MAV_MODE_FLAG bits of the current mode besides CUSTOM and ARMED."""
        raise NotImplementedError

    @property
    def in_mission_mode(self) -> bool:
        """personality: whether the current mode flies the mission."""
        raise NotImplementedError

    @property
    def landed_state(self) -> int:
        """personality: EXTENDED_SYS_STATE.landed_state (MAV_LANDED_STATE)."""
        raise NotImplementedError

    @property
    def gps_fix(self) -> bool:
        """personality: whether the simulated GPS has a 3-D fix."""
        raise NotImplementedError

    @property
    def prearm_ok(self) -> bool:
        """personality: whether the pre-arm checks pass (SYS_STATUS health)."""
        raise NotImplementedError

    @property
    def mission_cursor(self) -> MissionCursor:
        """personality: what DO_SET_MISSION_CURRENT moves."""
        raise NotImplementedError

    def execute_command(self, cmd: int, p: list[float], src: tuple[int, int],
                        frame: int | None = None) -> int:
        """personality: one COMMAND_LONG/INT (p = param1..7, NaN = unset; `frame` of a
        COMMAND_INT, None for a COMMAND_LONG) → MAV_RESULT. The commands every personality
        answers alike never reach it (sitl.vehicle.commands.common_command)."""
        raise NotImplementedError

    def handle_set_mode(self, custom_mode: int) -> None:
        """personality: SET_MODE."""
        raise NotImplementedError

    def handle_local_ned_target(self, msg: Any) -> None:
        """personality: SET_POSITION_TARGET_LOCAL_NED."""
        raise NotImplementedError

    def handle_global_target(self, msg: Any) -> None:
        """personality: SET_POSITION_TARGET_GLOBAL_INT."""
        raise NotImplementedError

    def handle_attitude_target(self, msg: Any) -> None:
        """personality: SET_ATTITUDE_TARGET."""
        raise NotImplementedError

    def handle_manual_control(self, msg: Any) -> None:
        """personality: MANUAL_CONTROL."""
        raise NotImplementedError

    def unknown_param(self, name: str, index: int, src: tuple[int, int]) -> None:
        """personality: answer a PARAM_SET / PARAM_REQUEST_READ of a name or index the table lacks."""
        raise NotImplementedError

    def tick(self, dt_s: float, steps: int) -> None:
        """personality: one control period of `dt_s` simulated seconds made of `steps` physics
        steps (it ends with `_send_param_burst()` and `_send_telemetry()`)."""
        raise NotImplementedError

    # -- parameters ------------------------------------------------------------------------
    def param_was_set(self, index: int, name: str, value: float) -> None:
        """A PARAM_SET stored `value` in parameter `index` called `name`."""
        self.announce_param_later(index)

    def ftp_refused(self) -> None:
        """A MAVLink-FTP request was NAKed (counted for tests and diagnostics)."""
        self.ftp_refusals += 1

    def request_param_list(self) -> None:
        """Start (or restart) sending every parameter, PARAM_BURST per control period, as PX4
        paces its list so that a burst of several hundred does not overflow a socket."""
        self.param_list_requests += 1
        self._param_list_next = 0

    def announce_param_later(self, index: int) -> None:
        """A PARAM_SET changed parameter `index`: send it once more in the next control period,
        as PX4 does (mavlink_parameters.cpp send_untransmitted), which a client that watches the
        parameter (MAVSDK's failure plugin watches SYS_FAILURE_EN) sees as an update. A
        personality that says no more (ArduPilot) overrides it."""
        if index not in self._param_changed:
            self._param_changed.append(index)

    def _send_param_burst(self) -> None:
        for index in self._param_changed:
            param_value(self, index)
        self._param_changed.clear()
        if self._param_list_next is None:
            return
        end = min(self._param_list_next + PARAM_BURST, len(self.params))
        for index in range(self._param_list_next, end):
            param_value(self, index)
        self._param_list_next = end if end < len(self.params) else None

    def record_failsafe(self, kind: str) -> None:
        """A failsafe of `kind` fired now (failsafe_events: tests and diagnostics)."""
        self.failsafe_events.append((self.now_s, kind))

    def record_handler_error(self, text: str) -> None:
        """A message could not be handled (the server loop keeps going): counted with its text."""
        self.handler_errors += 1
        self.last_handler_error = text

    def set_home(self, home: Home) -> None:
        """DO_SET_HOME: the new home (its HOME_POSITION follows the COMMAND_ACK)."""
        self.home = home

    # -- output ------------------------------------------------------------------------------
    def send(self, name: str, **fields: Any) -> None:
        message = getattr(self.mav, name + "_encode")(**fields)
        if self._send_message is None or not self._send_message(self.mav, message):
            self.mav.send(message)

    def statustext(self, severity: int, text: str) -> None:
        """Send `text`; longer than 50 characters it goes in chunks sharing a non-zero id, as
        PX4's STATUSTEXT stream splits it (a single chunk keeps id 0, "the only chunk")."""
        _log.info("t %.1f s: %s", self.now_s, text)
        self.statustexts.append((self.now_s, severity, text))
        data = text.encode("ascii", "replace")
        chunks = [data[i:i + 50] for i in range(0, len(data), 50)] or [b""]
        if len(chunks) > 1 and len(chunks[-1]) == 50:
            chunks.append(b"")  # a receiver finds the end at the chunk that holds a NUL
        if len(chunks) > 1:
            self._statustext_id = self._statustext_id % 0xFFFF + 1
        for seq, chunk in enumerate(chunks):
            self.send("statustext", severity=severity, text=chunk,
                      id=self._statustext_id if len(chunks) > 1 else 0, chunk_seq=seq)

    def _on_reached(self, seq: int) -> None:
        self.reached_events.append((self.now_s, seq))
        self.send("mission_item_reached", seq=seq)

    # -- inbound -----------------------------------------------------------------------------
    def handle(self, msg: Any, src: tuple[int, int]) -> None:
        dispatch(self, msg, src)

    # -- control period ------------------------------------------------------------------------
    def _send_telemetry(self) -> None:
        """The streams due now (sitl.vehicle.telemetry.Scheduler, simulated time)."""
        for msg_id in self.scheduler.due(self.now_s):
            try:
                self.TELEMETRY_BUILDERS[msg_id](self)
            except (struct.error, ValueError, OverflowError) as error:  # never let a value stop the loop
                self.telemetry_errors += 1
                self.last_telemetry_error = f"{msg_id}: {error}"

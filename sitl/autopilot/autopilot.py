"""The PX4-personality autopilot: vehicle state machine over a sitl.core Simulator.

`Autopilot.tick(dt)` runs one control period on simulated time (guidance → setpoint →
physics steps → failsafes → telemetry); `Autopilot.handle(msg)` processes one decoded message.
Outgoing messages go through one pymavlink MAVLink encoder whose `file` is the transport.
"""

from __future__ import annotations

import logging
import math
import struct
import time
from collections import deque
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from sitl.core.sim import Simulator

from . import commands, failsafe, telemetry
from .battery import Battery
from .geo import Home
from .geofence import PX4_WORDING, Geofence
from .mission import FENCE, MISSION, MissionProtocol
from .mission_exec import MissionRunner
from .manual import ManualFlight, Sticks, sticks_from_manual_control
from .modes import STICK_MODES, Mode
from .navigator import Guidance, Rtl, climb, descend, stopping_point, to_setpoint
from .offboard import OffboardTarget
from .orbit import Orbit
from .px4_params import ParamTable

_log = logging.getLogger(__name__)   # `mavplan sitl -v` shows it; nothing is configured here

ON_GROUND, IN_AIR, TAKEOFF, LANDING = 1, 2, 3, 4
PARAM_BURST = 4    # PARAM_VALUEs per 10 ms control period while listing: 400/s of vehicle time,
                   # paced so that a reader's default socket buffer (~270 datagrams) keeps up
GPS_FIX_AFTER_S = 0.5      # simulated GPS needs a moment after boot before its first 3-D fix


class Autopilot:
    """State of the simulated PX4 and everything that changes it.

    A personality (sitl.ardupilot) subclasses it and overrides the hooks marked "personality":
    the HEARTBEAT identity and mode word, the command and setpoint handlers, mode switching.
    """

    MAV_AUTOPILOT = 12   # personality: HEARTBEAT.autopilot (MAV_AUTOPILOT_PX4)
    LABEL = "PX4 quadrotor"
    FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | 0xFF   # AUTOPILOT_VERSION: 1.15, official
    FENCE_WORDING = PX4_WORDING   # what the geofence says on a breach
    # personality: what the land detector announces (PX4 Commander), "" = nothing. PX4 ends a
    # text that also goes out as an event with a tab (ground stations that read events drop it)
    TAKEOFF_TEXT, LANDING_TEXT = "Takeoff detected\t", "Landing detected\t"

    def __init__(self, sim: Simulator, writer: Any, *, home: Home, sysid: int = 1,
                 params: ParamTable | None = None, signing_key: bytes | None = None,
                 signing_state: Any = None) -> None:
        self.sim = sim
        self._state, self._state_time_s = sim.state, sim.time_s
        self.sysid = sysid
        self.home = home
        self.params = params or ParamTable()
        self.params.set("MAV_SYS_ID", sysid)
        self.battery = Battery(capacity_mah=self.params["BAT1_CAPACITY"])
        self.mav = mavlink2.MAVLink(writer, srcSystem=sysid, srcComponent=1)
        if signing_key is not None:
            from .signing import configure
            configure(self.mav, signing_key, sign_outgoing=True, state=signing_state)
        self.scheduler = telemetry.Scheduler()
        self.mode = Mode.LOITER
        self.armed = False
        self.unix_start_s = time.time()
        self.runner = MissionRunner(self.params, lambda: self.home, self.statustext,
                                    self._on_reached, self._on_current)
        self.protocol = MissionProtocol(self.send, self._on_plan_changed, self.runner.set_current,
                                        self.statustext)
        self.geofence = Geofence(self.params, self.FENCE_WORDING)
        self.offboard_target: OffboardTarget | None = None
        self.offboard_time_s = -math.inf
        self.active_target: OffboardTarget | None = None
        self.sticks: Sticks | None = None          # the last MANUAL_CONTROL
        self.manual = ManualFlight(self.params)
        self.orbit: Orbit | None = None
        self.failed_units: set[int] = set()        # FAILURE_UNITs turned off by INJECT_FAILURE
        self.failsafe_events: list[tuple[float, str]] = []
        self.reached_events: list[tuple[float, int]] = []
        self.statustexts: deque[tuple[float, int, str]] = deque(maxlen=256)
        self._statustext_id = 0
        self._hold: tuple[float, float, float] | None = None
        self._hold_yaw = math.nan
        self._hold_speed_m_s: float | None = None
        self._takeoff_alt_m = self.params["MIS_TAKEOFF_ALT"]
        self._rtl: Rtl | None = None
        self._land_xy: tuple[float, float, float] | None = None
        self.landed_since_s: float | None = None
        self.airborne_since_arm = False
        self._limits: tuple[float, float, float, float] | None = None
        self._last_current_sent: tuple[int, int] = (-1, -1)
        self.telemetry_errors = 0
        self.last_telemetry_error = ""
        # counters of what was refused or went wrong (never fatal), for tests and diagnostics
        self.handler_errors = 0
        self.last_handler_error = ""
        self.rejected_setpoints = 0
        self.last_setpoint_rejection = ""
        self.param_list_requests = 0
        self._param_list_next: int | None = None   # next index of a PARAM_REQUEST_LIST answer
        self._param_changed: list[int] = []        # set parameters PX4 announces once more
        self.ftp_refusals = 0
        self.command_frame: int | None = None   # frame of the COMMAND_INT being handled

    # -- snapshot used by telemetry ----------------------------------------------------------
    @property
    def state(self):  # noqa: ANN201 (sitl.core VehicleState)
        t = self.sim.time_s
        if t != self._state_time_s:  # one snapshot per physics instant, however often read
            self._state, self._state_time_s = self.sim.state, t
        return self._state

    @property
    def now_s(self) -> float:
        return self.sim.time_s

    @property
    def time_boot_ms(self) -> int:
        return int(self.sim.time_s * 1000.0)

    @property
    def time_boot_us(self) -> int:
        return int(self.sim.time_s * 1e6)

    @property
    def unix_time_us(self) -> int:
        return int((self.unix_start_s + self.sim.time_s) * 1e6)

    @property
    def gps_fix(self) -> bool:
        return self.sim.time_s >= GPS_FIX_AFTER_S and commands.FAILURE_UNIT_GPS not in self.failed_units

    @property
    def prearm_ok(self) -> bool:
        return self.gps_fix and self.battery.remaining_fraction > 0.05

    @property
    def geodetic(self) -> tuple[float, float, float]:
        return self.home.to_geodetic(*self.state.position_ned_m)

    @property
    def euler_rad(self) -> tuple[float, float, float]:
        w, x, y, z = self.state.attitude_wxyz
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        return roll, pitch, yaw

    @property
    def yaw_rad(self) -> float:
        return self.euler_rad[2]

    @property
    def throttle_fraction(self) -> float:
        thrust = sum(self.state.motor_thrust_n)
        mass = getattr(getattr(self.sim, "params", None), "mass_kg", 1.5)
        return max(0.0, min(1.0, thrust / (2.0 * mass * 9.81)))

    @property
    def landed_state(self) -> int:
        s = self.state
        if s.landed:
            return ON_GROUND
        if self.mode is Mode.TAKEOFF or (self.mode is Mode.MISSION and self.runner.taking_off):
            return TAKEOFF
        if self._landing_now:
            return LANDING
        return IN_AIR

    @property
    def _landing_now(self) -> bool:
        return self.mode is Mode.LAND or (self.mode is Mode.RTL and self._rtl is not None
                                          and self._rtl.phase.name == "LAND") or \
            (self.mode is Mode.MISSION and self.runner.landing)

    @property
    def manual_signal(self) -> bool:
        """MANUAL_CONTROL heard within COM_RC_LOSS_T (vehicle time)."""
        return self.sticks is not None and \
            self.sim.time_s - self.sticks.time_s <= self.params["COM_RC_LOSS_T"]

    @property
    def offboard_signal(self) -> bool:
        return self.sim.time_s - self.offboard_time_s <= self.params["COM_OF_LOSS_T"]

    # -- personality hooks ----------------------------------------------------------------
    @property
    def custom_mode(self) -> int:
        """HEARTBEAT.custom_mode of the current mode."""
        return self.mode.custom_mode

    @property
    def mode_flags(self) -> int:
        """MAV_MODE_FLAG bits of the current mode besides CUSTOM and ARMED."""
        return 16 | 8 | (4 if self.mode.value[0] in (4, 6) else 64)  # stabilize|guided|auto/manual

    @property
    def in_mission_mode(self) -> bool:
        return self.mode is Mode.MISSION

    def execute_command(self, cmd: int, p: list[float], src: tuple[int, int]) -> int:
        """One COMMAND_LONG/INT (p = param1..7, NaN = unset) → MAV_RESULT."""
        return commands.execute(self, cmd, p, src)

    def handle_set_mode(self, custom_mode: int) -> None:
        commands.set_mode_message(self, custom_mode)

    def handle_local_ned_target(self, msg: Any) -> None:
        commands.local_ned_target(self, msg)

    def handle_global_target(self, msg: Any) -> None:
        commands.global_target(self, msg)

    def request_param_list(self) -> None:
        """Start (or restart) sending every parameter, PARAM_BURST per control period, as PX4
        paces its list so that a burst of several hundred does not overflow a socket."""
        self.param_list_requests += 1
        self._param_list_next = 0

    def announce_param_later(self, index: int) -> None:
        """A PARAM_SET changed parameter `index`: PX4 sends every changed value once more a few
        ms later (mavlink_parameters.cpp send_untransmitted), which a client that watches the
        parameter (MAVSDK's failure plugin watches SYS_FAILURE_EN) sees as an update."""
        if index not in self._param_changed:
            self._param_changed.append(index)

    def _send_param_burst(self) -> None:
        for index in self._param_changed:
            commands.param_value(self, index)
        self._param_changed.clear()
        if self._param_list_next is None:
            return
        end = min(self._param_list_next + PARAM_BURST, len(self.params))
        for index in range(self._param_list_next, end):
            commands.param_value(self, index)
        self._param_list_next = end if end < len(self.params) else None

    def handle_manual_control(self, msg: Any) -> None:
        """MANUAL_CONTROL for this system (PX4 takes it from a joystick ground station)."""
        if msg.target in (0, self.sysid) and commands.FAILURE_UNIT_RC_SIGNAL not in self.failed_units:
            self.sticks = sticks_from_manual_control(msg.x, msg.y, msg.z, msg.r, self.now_s)

    def inject_failure(self, unit: int, off: bool) -> None:
        """INJECT_FAILURE (SYS_FAILURE_EN = 1): turn a FAILURE_UNIT off, or back on."""
        if off:
            self.failed_units.add(unit)
        else:
            self.failed_units.discard(unit)
        _log.info("t %.1f s: failure unit %d %s", self.now_s, unit, "off" if off else "ok")

    def start_orbit(self, p: list[float]) -> None:
        """DO_ORBIT (p = param1..7, NaN = keep; p5/p6 degrees, p7 m AMSL): enter or change it."""
        yaw = self.yaw_rad
        if self.mode is not Mode.ORBIT or self.orbit is None:
            self.set_mode(Mode.ORBIT)
        centre = None
        if math.isfinite(p[4]) and math.isfinite(p[5]):
            n, e, _ = self.home.to_ned(p[4], p[5], self.home.alt_m)
            centre = (n, e)
        down = self.home.alt_m - p[6] if math.isfinite(p[6]) else None
        self.orbit.apply(p[0], p[1], p[2], centre, down, yaw)  # type: ignore[union-attr]
        _log.info("t %.1f s: orbit r %.1f m at %.1f m/s around %s", self.now_s,
                  self.orbit.radius_m, self.orbit.speed_m_s, self.orbit.centre_ned_m)  # type: ignore[union-attr]

    def unknown_param(self, name: str, index: int, src: tuple[int, int]) -> None:
        """Answer a PARAM_SET / PARAM_REQUEST_READ of a name or index the table lacks."""
        commands.param_error(self, name, index, src)

    # -- output ------------------------------------------------------------------------------
    def send(self, name: str, **fields: Any) -> None:
        self.mav.send(getattr(self.mav, name + "_encode")(**fields))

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

    def _on_current(self, seq: int) -> None:
        key = (seq, self.runner.state if hasattr(self, "runner") else 0)
        if key != self._last_current_sent:  # PX4 broadcasts MISSION_CURRENT on every change
            self._last_current_sent = key
            telemetry.mission_current(self)

    def _on_plan_changed(self, mission_type: int) -> None:
        if mission_type == MISSION:
            self.runner.load(self.protocol.plans[MISSION])
            if self.mode is Mode.MISSION and self.armed:
                self.runner.start()
        elif mission_type == FENCE:
            flying_at = self.geodetic if self.armed and not self.state.landed else None
            self.geofence.load(self.protocol.plans[FENCE], self.home, flying_at, self.statustext)

    # -- modes ---------------------------------------------------------------------------------
    def mode_refusal(self, mode: Mode) -> str:
        """Why PX4 would refuse to switch to `mode` now ("" = allowed)."""
        if not self.gps_fix and mode is not Mode.OFFBOARD:
            return "no global position"
        if mode is Mode.OFFBOARD and not self.offboard_signal:
            return "no offboard signal"
        if mode in STICK_MODES and not self.manual_signal:
            return "no manual control input"
        if mode is Mode.MISSION and not self.runner.valid:
            return self.runner.invalid_reason or "no valid mission available"
        return ""

    def set_mode(self, mode: Mode, *, takeoff_alt_m: float | None = None) -> None:
        pos = self.state.position_ned_m
        if self.mode is Mode.MISSION and mode is not Mode.MISSION:
            self.runner.pause()
        if mode is not self.mode:
            _log.info("t %.1f s: mode %s", self.now_s, mode.label)
        self.mode = mode
        self._hold, self._hold_yaw, self._hold_speed_m_s = self._stopping_point(), self.yaw_rad, None
        if mode is Mode.TAKEOFF:
            self._takeoff_alt_m = max(takeoff_alt_m if takeoff_alt_m is not None
                                      else self.params["MIS_TAKEOFF_ALT"], -pos[2])
        elif mode is Mode.RTL:
            self._rtl = Rtl(self.params, pos, landed=self.state.landed)
        elif mode is Mode.LAND:
            self._land_xy = pos
        elif mode is Mode.MISSION and self.armed:
            self.runner.start()
        elif mode in STICK_MODES:
            self.manual.reset()
        elif mode is Mode.ORBIT:
            self.orbit = Orbit(self.params, pos, self.yaw_rad)
        telemetry.heartbeat(self)

    def _stopping_point(self) -> tuple[float, float, float]:
        """Where a hold entered now ends up: PX4 brakes at MPC_ACC_HOR rather than snapping back."""
        s = self.state
        return s.position_ned_m if s.landed else stopping_point(self.params, s.position_ned_m,
                                                                  s.velocity_ned_m_s)

    def hold_at(self, position: tuple[float, float, float], yaw: float,
                speed_m_s: float | None = None) -> None:
        self.set_mode(Mode.LOITER)
        self._hold, self._hold_speed_m_s = position, speed_m_s
        if math.isfinite(yaw):
            self._hold_yaw = yaw

    def arm(self) -> None:
        _log.info("t %.1f s: armed", self.now_s)
        self.armed = True
        self.airborne_since_arm = False
        self.landed_since_s = None
        self.battery.armed = True
        self.sim.arm()
        self._hold = self.state.position_ned_m
        if self.mode is Mode.MISSION:
            self.runner.start()
        telemetry.heartbeat(self)

    def disarm(self, reason: str = "") -> None:
        _log.info("t %.1f s: disarmed", self.now_s)
        self.armed = False
        self.battery.armed = False
        self.sim.disarm()
        if self.mode in (Mode.LAND, Mode.RTL, Mode.TAKEOFF):
            self.mode = Mode.LOITER  # modes that forbid arming hand over to Hold on the ground
        if self.mode is Mode.MISSION:
            self.runner.pause()
        if reason:
            self.statustext(6, reason)
        telemetry.heartbeat(self)

    # -- inbound -------------------------------------------------------------------------------
    def handle(self, msg: Any, src: tuple[int, int]) -> None:
        commands.dispatch(self, msg, src)

    # -- control period --------------------------------------------------------------------------
    def tick(self, dt_s: float, steps: int) -> None:
        """One control period of `dt_s` simulated seconds made of `steps` physics steps."""
        failsafe.offboard_loss(self)
        failsafe.manual_control_loss(self)
        self._apply(self._guidance())
        self.sim.step(steps)
        self.battery.step(dt_s)
        self.geofence.update(self)
        failsafe.auto_disarm(self)
        self._send_param_burst()
        for msg_id in self.scheduler.due(self.now_s):
            try:
                telemetry.BUILDERS[msg_id](self)
            except (struct.error, ValueError, OverflowError) as error:  # never let a value stop the loop
                self.telemetry_errors += 1
                self.last_telemetry_error = f"{msg_id}: {error}"

    def _guidance(self) -> Guidance | OffboardTarget | None:
        if not self.armed:
            return None
        s = self.state
        pos, yaw = s.position_ned_m, self._hold_yaw
        if self.mode is Mode.OFFBOARD:
            return self.offboard_target
        if self.mode in STICK_MODES and self.sticks is not None:
            return self.manual.guidance(self.mode is Mode.POSCTL, self.sticks, pos,
                                        s.velocity_ned_m_s, self.yaw_rad, s.landed)
        if self.mode is Mode.ORBIT and self.orbit is not None:
            return None if s.landed else self.orbit.guidance(pos, self.yaw_rad)
        if self.mode is Mode.TAKEOFF:
            if abs(pos[2] + self._takeoff_alt_m) <= self.params["NAV_MC_ALT_RAD"] * 0.5:
                self.set_mode(Mode.LOITER)
                self._hold = (self._hold[0], self._hold[1], -self._takeoff_alt_m)  # type: ignore[index]
            else:
                return climb(self.params, self._hold or pos, self._takeoff_alt_m, yaw)
        if self.mode is Mode.MISSION:
            g = self.runner.guidance(pos, self.yaw_rad, s.landed, self.now_s)
            if g is not None:
                self._hold = g.position_ned_m if not g.landing else pos
                return g
            if s.landed:
                return None
        if self.mode is Mode.RTL and self._rtl is not None:
            return self._rtl.guidance(pos, yaw)
        if self.mode is Mode.LAND:
            return descend(self.params, self._land_xy or pos, pos, yaw)
        hold = self._hold or pos
        if s.landed and hold[2] >= pos[2] - 0.3:
            return None  # hold on the ground = stay landed with motors at idle
        return Guidance(hold, yaw, self._hold_speed_m_s or self.params["MPC_XY_CRUISE"],
                        self.params["MPC_Z_VEL_MAX_UP"], self.params["MPC_Z_VEL_MAX_DN"])

    def _apply(self, g: Guidance | OffboardTarget | None) -> None:
        setpoint, limits, self.active_target = to_setpoint(g, self.params, self.state.position_ned_m)
        if limits != self._limits:
            self._limits = limits
            self.sim.set_limits(horizontal_speed_m_s=limits[0], up_speed_m_s=limits[1],
                                down_speed_m_s=limits[2], tilt_max_deg=limits[3])
        self.sim.set_setpoint(setpoint)

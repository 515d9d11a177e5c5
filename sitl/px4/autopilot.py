"""The PX4 personality: PX4's modes, commands, failsafes and flight behaviours on the shared
vehicle (sitl.vehicle.vehicle.Vehicle) over a sitl.core Simulator.

`Autopilot.tick(dt)` runs one control period on simulated time (guidance → setpoint →
physics steps → failsafes → telemetry); `Autopilot.handle(msg)` processes one decoded message.
"""

from __future__ import annotations

import logging
import math
from typing import Any

from sitl.core.sim import Simulator
from sitl.vehicle import telemetry
from sitl.vehicle.battery import Battery
from sitl.vehicle.geo import Home
from sitl.vehicle.mission import FENCE, MISSION, MissionProtocol, validate
from sitl.vehicle.params import ParamStore
from sitl.vehicle.vehicle import Vehicle

from . import commands, failsafe
from .geofence import PX4_WORDING, Geofence
from .manual import ManualFlight, Sticks, sticks_from_manual_control
from .mission_exec import MissionRunner
from .modes import STICK_MODES, Mode, decode_custom_mode
from .navigator import Guidance, Rtl, climb, descend, stopping_point, to_setpoint
from .offboard import OffboardTarget, decode_attitude_target, decode_local_ned
from .orbit import Orbit
from .params import Px4Params

_log = logging.getLogger(__name__)   # `mavplan sitl -v` shows it; nothing is configured here

ON_GROUND, IN_AIR, TAKEOFF, LANDING = 1, 2, 3, 4
GPS_FIX_AFTER_S = 0.5      # simulated GPS needs a moment after boot before its first 3-D fix
PARAM_ERROR_DOES_NOT_EXIST = 1


class Autopilot(Vehicle):
    """State of the simulated PX4 and everything that changes it.

    sitl.ardupilot.copter.Copter flies ArduCopter on the same flight behaviours (hold, take-off,
    mission runner, RTL, land, guided targets): it overrides the hooks marked "personality"
    (the HEARTBEAT identity and mode word, the command and setpoint handlers, mode switching).
    """

    MAV_AUTOPILOT = 12   # personality: HEARTBEAT.autopilot (MAV_AUTOPILOT_PX4)
    LABEL = "PX4 quadrotor"
    FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | 0xFF   # AUTOPILOT_VERSION: 1.15, official
    FENCE_WORDING = PX4_WORDING   # what the geofence says on a breach
    TELEMETRY_RATES_HZ = telemetry.DEFAULT_RATES_HZ   # close to PX4's "normal" UDP profile
    # personality: what the land detector announces (PX4 Commander), "" = nothing. PX4 ends a
    # text that also goes out as an event with a tab (ground stations that read events drop it)
    TAKEOFF_TEXT, LANDING_TEXT = "Takeoff detected\t", "Landing detected\t"
    # personality: mission semantics (the first item flown, commands flown as a pass, what
    # the store accepts)
    MISSION_FIRST_ITEM = 0
    MISSION_PASS_COMMANDS: frozenset[int] = frozenset()
    MISSION_VALIDATE = staticmethod(validate)

    def __init__(self, sim: Simulator, writer: Any, *, home: Home, sysid: int = 1,
                 params: ParamStore | None = None, signing_key: bytes | None = None,
                 signing_state: Any = None) -> None:
        super().__init__(sim, writer, home=home, sysid=sysid, params=params or Px4Params(),
                         signing_key=signing_key, signing_state=signing_state)
        self.params.set("MAV_SYS_ID", sysid)
        self.battery = Battery(capacity_mah=self.params["BAT1_CAPACITY"])
        self.mode = Mode.LOITER
        self.runner = MissionRunner(self.params, lambda: self.home, self.statustext,
                                    self._on_reached, self._on_current,
                                    first_item=self.MISSION_FIRST_ITEM,
                                    pass_commands=self.MISSION_PASS_COMMANDS)
        self.protocol = MissionProtocol(self.send, self._on_plan_changed, self.runner.set_current,
                                        self.statustext, validate=self.MISSION_VALIDATE)
        self.geofence = Geofence(self.params, self.FENCE_WORDING)
        self.offboard_target: OffboardTarget | None = None
        self.offboard_time_s = -math.inf
        self.active_target: OffboardTarget | None = None
        self.sticks: Sticks | None = None          # the last MANUAL_CONTROL
        self.manual = ManualFlight(self.params)
        self.orbit: Orbit | None = None
        self.failed_units: set[int] = set()        # FAILURE_UNITs turned off by INJECT_FAILURE
        self._hold: tuple[float, float, float] | None = None
        self._hold_yaw = math.nan
        self._hold_speed_m_s: float | None = None
        self._takeoff_alt_m = self.params["MIS_TAKEOFF_ALT"]
        self._rtl: Rtl | None = None
        self._land_xy: tuple[float, float, float] | None = None
        self.land_detector = failsafe.LandDetector()
        self._limits: tuple[float, float, float, float] | None = None
        self._last_current_sent: tuple[int, int] = (-1, -1)

    @property
    def gps_fix(self) -> bool:
        return self.sim.time_s >= GPS_FIX_AFTER_S and commands.FAILURE_UNIT_GPS not in self.failed_units

    @property
    def prearm_ok(self) -> bool:
        return self.gps_fix and self.battery.remaining_fraction > 0.05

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

    def execute_command(self, cmd: int, p: list[float], src: tuple[int, int],
                        frame: int | None = None) -> int:
        """One COMMAND_LONG/INT (p = param1..7, NaN = unset; `frame` of a COMMAND_INT, None
        for a COMMAND_LONG) → MAV_RESULT. The commands every personality answers alike are
        sitl.vehicle.commands.common_command's."""
        return commands.execute(self, cmd, p, frame)

    def handle_set_mode(self, custom_mode: int) -> None:
        """SET_MODE with a PX4 custom_mode word."""
        _request, mode = decode_custom_mode(custom_mode)
        if mode is not None and not self.mode_refusal(mode):
            self.set_mode(mode)

    def handle_local_ned_target(self, msg: Any) -> None:
        """SET_POSITION_TARGET_LOCAL_NED as PX4 takes it (offboard proof of life in any mode)."""
        target, reason = decode_local_ned(
            msg.coordinate_frame, msg.type_mask, (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz),
            (msg.afx, msg.afy, msg.afz), msg.yaw, msg.yaw_rate, self.state.attitude_wxyz)
        self._offboard(target, reason)

    def handle_global_target(self, msg: Any) -> None:
        """SET_POSITION_TARGET_GLOBAL_INT as PX4 takes it."""
        if msg.coordinate_frame not in (5, 6, 11) or msg.type_mask & 7 == 7:
            self._offboard(None, "unsupported")
            return
        alt = msg.alt if msg.coordinate_frame == 5 else self.home.alt_m + msg.alt
        if not (abs(msg.lat_int) <= 900_000_000 and abs(msg.lon_int) <= 1_800_000_000 and math.isfinite(alt)):
            self._offboard(None, "out of range")
            return
        n, e, d = self.home.to_ned(msg.lat_int * 1e-7, msg.lon_int * 1e-7, alt)
        target, reason = decode_local_ned(1, msg.type_mask, (n, e, d), (msg.vx, msg.vy, msg.vz),
                                          (msg.afx, msg.afy, msg.afz), msg.yaw, msg.yaw_rate,
                                          self.state.attitude_wxyz)
        self._offboard(target, reason)

    def handle_attitude_target(self, msg: Any) -> None:
        """SET_ATTITUDE_TARGET as PX4's offboard takes it."""
        target, reason = decode_attitude_target(msg.type_mask, tuple(msg.q), msg.thrust,
                                                self.sim.hover_thrust)
        self._offboard(target, reason)

    def _offboard(self, target: OffboardTarget | None, reason: str) -> None:
        if target is None:  # PX4 drops it: no proof of life, no new setpoint
            self.rejected_setpoints += 1
            self.last_setpoint_rejection = reason
            return
        self.offboard_target = target
        self.offboard_time_s = self.now_s

    @property
    def mission_cursor(self) -> MissionRunner:
        """What DO_SET_MISSION_CURRENT moves."""
        return self.runner

    def param_was_set(self, index: int, name: str, value: float) -> None:
        """A PARAM_SET stored `value` in parameter `index` called `name`."""
        if name == "BAT1_CAPACITY" and value > 0:
            self.battery.capacity_mah = value
        self.announce_param_later(index)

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
        """Answer a PARAM_SET / PARAM_REQUEST_READ of a name or index the table lacks as PX4
        does (mavlink_parameters.cpp, since PX4 v1.16: PARAM_ERROR
        MAV_PARAM_ERROR_DOES_NOT_EXIST to the asker; up to v1.15 it stayed silent, which left a
        client such as MAVSDK retrying until its timeout)."""
        self.send("param_error", target_system=src[0], target_component=src[1],
                  param_id=name[:16].encode("ascii", "replace"), param_index=index,
                  error=PARAM_ERROR_DOES_NOT_EXIST)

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
        self.land_detector.armed()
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
    # -- failsafes -------------------------------------------------------------------------------
    def _carry_out(self, fired: failsafe.Failsafe | None) -> None:
        if fired is None:
            return
        self.record_failsafe(fired.kind)
        self.statustext(2, fired.text)
        if fired.mode is None:
            self.disarm(fired.disarm_reason)
        else:
            self.set_mode(fired.mode)

    def _auto_disarm(self) -> None:
        """The land detector's texts and automatic disarming, while armed."""
        if not self.armed:
            return
        event = self.land_detector.update(self.params, self.now_s, self.state.landed)
        if event.took_off and self.TAKEOFF_TEXT:
            self.statustext(6, self.TAKEOFF_TEXT)
        if event.landed and self.LANDING_TEXT:
            self.statustext(6, self.LANDING_TEXT)
        if event.disarm_reason:
            self.disarm(event.disarm_reason)

    # -- control period --------------------------------------------------------------------------
    def tick(self, dt_s: float, steps: int) -> None:
        """One control period of `dt_s` simulated seconds made of `steps` physics steps."""
        self._carry_out(failsafe.offboard_loss(self.params, self.mode, self.armed, self.offboard_signal))
        self._carry_out(failsafe.manual_control_loss(self.params, self.mode, self.armed,
                                                     self.manual_signal, self.state.landed))
        self._apply(self._guidance())
        self.sim.step(steps)
        self.battery.step(dt_s)
        self.geofence.update(self)
        self._auto_disarm()
        self._send_param_burst()
        self._send_telemetry()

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

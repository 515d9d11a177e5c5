"""The PX4 personality: PX4's modes, commands, failsafes, parameters and words on the shared
multicopter (sitl.vehicle.flight.multicopter.Multicopter) over a sitl.core Simulator.

`Autopilot.tick(dt)` runs one control period on simulated time (PX4 failsafes → guidance →
setpoint → physics steps → geofence → land detector → telemetry); `Autopilot.handle(msg)`
processes one decoded message.
"""

from __future__ import annotations

import logging
import math
from typing import Any

from sitl.core.sim import Simulator
from sitl.vehicle.flight.behaviour import STICK_BEHAVIOURS, Behaviour
from sitl.vehicle.flight.guidance import Guidance
from sitl.vehicle.flight.land_detector import LANDED, PREFLIGHT
from sitl.vehicle.flight.multicopter import Multicopter
from sitl.vehicle.flight.target import TargetNed
from sitl.vehicle.geo import Home
from sitl.vehicle.params import ParamStore

from . import commands, failsafe
from .geofence import PX4_WORDING
from .manual import ManualFlight, Sticks, sticks_from_manual_control
from .mission import PX4_MISSION_WORDING
from .modes import MODE_OF, STICK_MODES, Mode, decode_custom_mode
from .offboard import FRAME_BODY_NED, LEVEL_NORTH, decode_attitude_target, decode_local_ned
from .orbit import Orbit
from .params import Px4Params
from .telemetry import PX4_RATES_HZ
from .tuning import PX4_TUNING

_log = logging.getLogger(__name__)   # `mavplan sitl -v` shows it; nothing is configured here

PARAM_ERROR_DOES_NOT_EXIST = 1


class Autopilot(Multicopter):
    """A simulated PX4 multicopter: its modes are (main, sub) pairs (sitl.px4.modes), each
    flying one shared behaviour; `mode` is the one flown now."""

    MAV_AUTOPILOT = 12   # personality: HEARTBEAT.autopilot (MAV_AUTOPILOT_PX4)
    LABEL = "PX4 quadrotor"
    FLIGHT_SW_VERSION = (1 << 24) | (15 << 16) | 0xFF   # AUTOPILOT_VERSION: 1.15, official
    FENCE_WORDING = PX4_WORDING   # what the geofence says on a breach
    MISSION_WORDING = PX4_MISSION_WORDING
    TUNING = PX4_TUNING           # MPC_*, NAV_*, COM_*, GF_* behind the shared tuning
    TELEMETRY_RATES_HZ = PX4_RATES_HZ   # PX4's "normal" GCS link profile (sitl.px4.telemetry)
    # what the land detector announces (PX4 Commander). PX4 ends a text that also goes out as
    # an event with a tab (ground stations that read events drop it)
    TAKEOFF_TEXT, LANDING_TEXT = "Takeoff detected\t", "Landing detected\t"
    # Commander's wording: "Disarmed by %s\t" with arm_disarm_reason_str
    DISARM_TEXTS = {LANDED: "Disarmed by landing\t",
                    PREFLIGHT: "Disarmed by auto preflight disarming\t"}

    def __init__(self, sim: Simulator, writer: Any, *, home: Home, sysid: int = 1,
                 params: ParamStore | None = None, signing_key: bytes | None = None,
                 signing_state: Any = None) -> None:
        super().__init__(sim, writer, home=home, sysid=sysid, params=params or Px4Params(),
                         signing_key=signing_key, signing_state=signing_state)
        self.params.set("MAV_SYS_ID", sysid)
        self.sticks: Sticks | None = None          # the last MANUAL_CONTROL
        self.manual = ManualFlight(self.params, self.tuning)
        self.orbit: Orbit | None = None
        self.failed_units: set[int] = set()        # FAILURE_UNITs turned off by INJECT_FAILURE
        self._gps_lost_at_s: float | None = None   # when the GPS was turned off

    @property
    def mode(self) -> Mode:
        """The PX4 mode flown now."""
        return MODE_OF[self.behaviour]

    @property
    def mode_name(self) -> str:
        return self.mode.label

    @property
    def gps_failed(self) -> bool:
        return commands.FAILURE_UNIT_GPS in self.failed_units

    @property
    def global_position_valid(self) -> bool:
        """EKF2's global position: valid with a GPS fix, and for EKF2_NOAID_TOUT after the GPS
        is lost while it dead-reckons (ekf2 control.cpp, inertial dead reckoning)."""
        if self.gps_fix:
            return True
        lost = self._gps_lost_at_s
        return lost is not None and self.now_s - lost < self.params["EKF2_NOAID_TOUT"] * 1e-6

    @property
    def manual_signal(self) -> bool:
        """MANUAL_CONTROL heard within COM_RC_LOSS_T (vehicle time)."""
        return self.sticks is not None and \
            self.sim.time_s - self.sticks.time_s <= self.params["COM_RC_LOSS_T"]

    @property
    def offboard_signal(self) -> bool:
        """An offboard setpoint heard within COM_OF_LOSS_T (vehicle time)."""
        return self.sim.time_s - self.follow_time_s <= self.params["COM_OF_LOSS_T"]

    # -- personality hooks ----------------------------------------------------------------
    @property
    def custom_mode(self) -> int:
        """HEARTBEAT.custom_mode of the current mode."""
        return self.mode.custom_mode

    @property
    def mode_flags(self) -> int:
        """MAV_MODE_FLAG bits of the current mode besides CUSTOM and ARMED."""
        return 16 | 8 | (4 if self.mode.value[0] in (4, 6) else 64)  # stabilize|guided|auto/manual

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
        frame = msg.coordinate_frame
        # the attitude matters in the body frame alone (no snapshot for the others)
        attitude = self.state.attitude_wxyz if frame == FRAME_BODY_NED else LEVEL_NORTH
        target, reason = decode_local_ned(
            frame, msg.type_mask, (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz),
            (msg.afx, msg.afy, msg.afz), msg.yaw, msg.yaw_rate, attitude)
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

    def _offboard(self, target: TargetNed | None, reason: str) -> None:
        if target is None:  # PX4 drops it: no proof of life, no new setpoint
            self.rejected_setpoints += 1
            self.last_setpoint_rejection = reason
            return
        self.follow(target)

    def handle_manual_control(self, msg: Any) -> None:
        """MANUAL_CONTROL for this system (PX4 takes it from a joystick ground station)."""
        if msg.target in (0, self.sysid) and commands.FAILURE_UNIT_RC_SIGNAL not in self.failed_units:
            self.sticks = sticks_from_manual_control(msg.x, msg.y, msg.z, msg.r, self.now_s)

    def inject_failure(self, unit: int, off: bool, instance: int = 0) -> None:
        """INJECT_FAILURE (SYS_FAILURE_EN = 1): turn a FAILURE_UNIT off, or back on. A motor
        (instance 1..4, 0 = all; PX4 motor order) stops making thrust and the physics decides
        what the vehicle does; instances beyond the quad's four change nothing."""
        if unit == commands.FAILURE_UNIT_SYSTEM_MOTOR:
            for index in range(4) if instance == 0 else [instance - 1] if instance <= 4 else []:
                self.sim.set_motor_failed(index, off)
            if any(self.sim.failed_motors):
                self.failed_units.add(unit)
            else:
                self.failed_units.discard(unit)
        elif off:
            if unit == commands.FAILURE_UNIT_GPS and unit not in self.failed_units:
                self._gps_lost_at_s = self.now_s
            self.failed_units.add(unit)
        else:
            self.failed_units.discard(unit)
        _log.info("t %.1f s: failure unit %d (instance %d) %s", self.now_s, unit, instance,
                  "off" if off else "ok")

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
        """Switch to PX4 mode `mode` (the checks are mode_refusal's)."""
        self.enter(mode.behaviour, takeoff_alt_m=takeoff_alt_m)

    def _entered(self, behaviour: Behaviour) -> None:
        if behaviour in STICK_BEHAVIOURS:
            self.manual.reset()
        elif behaviour is Behaviour.ORBIT:
            self.orbit = Orbit(self.params, self.state.position_ned_m, self.yaw_rad)

    def _behaviour_after_disarm(self, behaviour: Behaviour) -> Behaviour:
        """Modes that forbid arming (Land, Return, Takeoff) hand over to Hold on the ground."""
        if behaviour in (Behaviour.LAND, Behaviour.RTL, Behaviour.TAKEOFF):
            return Behaviour.HOLD
        return behaviour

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

    # -- control period --------------------------------------------------------------------------
    def _failsafes(self) -> None:
        # Each check fires only while armed, in its own modes (failsafe.*_MODES): the others
        # are not asked. Each sees the mode (and arming) the one before it left.
        for modes, check in self._FAILSAFE_CHECKS:
            if not self.armed:
                return
            mode = self.mode
            if mode in modes:
                self._carry_out(check(self, mode))

    def _offboard_loss(self, mode: Mode) -> failsafe.Failsafe | None:
        return failsafe.offboard_loss(self.params, mode, True, self.offboard_signal)

    def _manual_control_loss(self, mode: Mode) -> failsafe.Failsafe | None:
        return failsafe.manual_control_loss(self.params, mode, True, self.manual_signal,
                                            self.sim.landed)

    def _position_loss(self, mode: Mode) -> failsafe.Failsafe | None:
        return failsafe.position_loss(mode, True, self.sim.landed, self.global_position_valid)

    _FAILSAFE_CHECKS = ((failsafe.OFFBOARD_LOSS_MODES, _offboard_loss),
                        (failsafe.MANUAL_CONTROL_LOSS_MODES, _manual_control_loss),
                        (failsafe.POSITION_MODES, _position_loss))

    def _guidance(self) -> Guidance | TargetNed | None:
        """PX4's own behaviours (sticks, orbit); the shared ones are Multicopter's."""
        if not self.armed:
            return None
        if self.behaviour is Behaviour.FOLLOW:   # offboard (the shared behaviour)
            return super()._guidance()
        s = self.state
        if self.behaviour in STICK_BEHAVIOURS and self.sticks is not None:
            return self.manual.guidance(self.mode is Mode.POSCTL, self.sticks, s.position_ned_m,
                                        s.velocity_ned_m_s, self.yaw_rad, s.landed)
        if self.behaviour is Behaviour.ORBIT and self.orbit is not None:
            return None if s.landed else self.orbit.guidance(s.position_ned_m, self.yaw_rad)
        if self.behaviour is Behaviour.LAND and not self.global_position_valid:
            return failsafe.descend_blind(self.params, s.landed)
        return super()._guidance()

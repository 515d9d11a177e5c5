"""The ArduCopter 4.x personality: Copter's modes and HEARTBEAT, GUIDED, commands, failsafes.

Sources (github.com/ArduPilot/ardupilot): ArduCopter/mode.h (mode numbers, requires_GPS,
allows_arming), ArduCopter/mode.cpp `Copter::set_mode` ("Mode change to %s failed: %s"),
ArduCopter/GCS_MAVLink_Copter.cpp (NAV_TAKEOFF: p7 metres above home, GUIDED only, armed and
landed, else MAV_RESULT_FAILED; MISSION_START needs p1 = p2 = 0; base_mode flags;
SET_POSITION_TARGET_* only in GUIDED), ArduCopter/mode_guided.cpp (velocity and acceleration
targets stop after GUID_TIMEOUT, position targets persist), ArduCopter/mode_auto.cpp
("Auto: Missing Takeoff Cmd"), ArduCopter/events.cpp (FS_GCS_ENABLE actions),
libraries/AP_Arming/AP_Arming.cpp ("PreArm: " / "Arm: " prefixes, MAV_RESULT_FAILED).
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega

from sitl.core.sim import Simulator
from sitl.vehicle.commands import state_finite
from sitl.vehicle.flight.behaviour import Behaviour
from sitl.vehicle.flight.geofence import FENCE_NONE, FenceWording
from sitl.vehicle.flight.guidance import Guidance, climb
from sitl.vehicle.flight.multicopter import Multicopter
from sitl.vehicle.flight.target import TargetNed
from sitl.vehicle.geo import Home
from sitl.vehicle.mission import MISSION, MissionItem

from . import guided, telemetry
from .mission import COPTER_MISSION_WORDING, FLOWN_AS_PASS, copter_validate, home_item
from .modes import (ARMABLE, AUTO, BEHAVIOUR, BRAKE, GUIDED, LAND, LOITER, NAMES, NUMBER_OF,
                    REQUIRES_POSITION, RTL, STABILIZE)
from .params import CopterParams
from .tuning import COPTER_TUNING

ACCEPTED, DENIED, UNSUPPORTED, FAILED = 0, 2, 3, 4
FORCE_MAGIC = 21196
GCS_TYPE = 6
TAKEOFF_DONE_M = 0.1   # GUIDED take-off is complete this close below its altitude
# FS_GCS_ENABLE → mode: 1 RTL, 2 continue AUTO (else RTL), 3 SmartRTL→RTL, 4 SmartRTL or
# Land → LAND, 5 LAND, 6 DO_LAND_START→RTL, 7 BRAKE
_GCS_FS_MODES = {1: RTL, 2: RTL, 3: RTL, 4: LAND, 5: LAND, 6: RTL, 7: BRAKE}
# ArduCopter/fence.cpp: a new breach while not landed says "Fence Breached" (MAV_SEVERITY_NOTICE);
# the action (RTL, brake, land) says nothing more.
# Arming with a breach: AP_Arming fence_checks "PreArm: Fence: " + AC_Fence::pre_arm_check's
# reason (the circle and altitude breaches read "vehicle outside fence").
FENCE_WORDING = FenceWording(
    breach_lines=lambda triggers, landed: [] if landed else [(5, "Fence Breached")],
    arming_text=lambda triggers: "vehicle outside fence")


class Copter(Multicopter):
    """A simulated ArduCopter on the shared multicopter behaviours; `copter_mode` is the
    Copter mode number flown now (sitl.ardupilot.modes)."""

    MAV_AUTOPILOT = 3      # MAV_AUTOPILOT_ARDUPILOTMEGA
    LABEL = "ArduPilot Copter"
    FENCE_WORDING = FENCE_WORDING
    FLIGHT_SW_VERSION = (4 << 24) | (5 << 16) | (7 << 8) | 0xFF   # 4.5.7, official
    TUNING = COPTER_TUNING                 # WPNAV_*, ANGLE_MAX, RTL_ALT… behind the shared tuning
    TELEMETRY_BUILDERS = telemetry.BUILDERS  # its stream groups: sitl.ardupilot.telemetry
    MAVLINK_DIALECT = ardupilotmega        # MEMINFO, EKF_STATUS_REPORT are ArduPilot's messages
    MISSION_FIRST_ITEM = 1                 # item 0 is home
    MISSION_PASS_COMMANDS = FLOWN_AS_PASS
    MISSION_WORDING = COPTER_MISSION_WORDING
    MISSION_VALIDATE = staticmethod(copter_validate)

    def __init__(self, sim: Simulator, writer: Any, *, home: Home, sysid: int = 1,
                 params: CopterParams | None = None, signing_key: bytes | None = None,
                 signing_state: Any = None) -> None:
        self.copter_mode = STABILIZE        # ArduCopter boots in STABILIZE
        super().__init__(sim, writer, home=home, sysid=sysid, params=params or CopterParams(),
                         signing_key=signing_key, signing_state=signing_state)
        self.params.set("SYSID_THISMAV", sysid)
        self.protocol.store(MISSION, [home_item(self.home)])
        self.last_gcs_heartbeat_s: float | None = None
        self.gcs_failsafe = False

    # -- identity --------------------------------------------------------------------------
    @property
    def custom_mode(self) -> int:
        return self.copter_mode

    @property
    def mode_name(self) -> str:
        return NAMES.get(self.copter_mode, str(self.copter_mode))

    @property
    def mode_flags(self) -> int:
        # GCS_MAVLink_Copter.cpp base_mode(): STABILIZE_ENABLED | MANUAL_INPUT_ENABLED, and
        # GUIDED_ENABLED for modes that need a position
        return 16 | 64 | (8 if self.copter_mode in REQUIRES_POSITION else 0)

    @property
    def in_mission_mode(self) -> bool:
        return self.copter_mode == AUTO

    @property
    def in_guided_mode(self) -> bool:
        """GUIDED flying (or taking off to) a target (Mode::in_guided_mode)."""
        return self.copter_mode == GUIDED and self.behaviour in (Behaviour.FOLLOW, Behaviour.TAKEOFF)

    # -- telemetry ---------------------------------------------------------------------------
    def telemetry_rates_hz(self) -> dict[int, float]:
        """Each stream group at its SR0_* rate, read at boot as ArduPilot does."""
        return telemetry.rates_from_params(self.params)

    def handle_request_data_stream(self, stream_id: int, rate_hz: int, start: bool) -> None:
        telemetry.request_data_stream(self.scheduler, stream_id, rate_hz, start, self.now_s)

    # -- modes -----------------------------------------------------------------------------
    def copter_mode_refusal(self, number: int) -> str:
        """Why Copter::set_mode would refuse `number` now ("" = allowed)."""
        if number not in BEHAVIOUR:
            return "unknown mode" if number not in NAMES else "not simulated"
        if number in REQUIRES_POSITION and not self.gps_fix:
            return "requires position"
        if number == AUTO:
            if not self.runner.valid:
                return self.runner.invalid_reason or "no mission"
            if self.armed and self.state.landed and not self._starts_with_takeoff():
                return "Missing Takeoff Cmd"
        return ""

    def _starts_with_takeoff(self) -> bool:
        for item in self.runner.items[max(self.runner.current, 1):]:
            if item.command in (16, 17, 18, 19, 20, 21, 22, 82, 93):
                return item.command == 22
        return False

    def switch(self, number: int) -> int:
        """Copter::set_mode: MAV_RESULT_ACCEPTED, or FAILED with ArduPilot's STATUSTEXT."""
        if number == self.copter_mode and self.behaviour in (BEHAVIOUR.get(number), Behaviour.TAKEOFF):
            return ACCEPTED
        why = self.copter_mode_refusal(number)
        if why:
            name = NAMES.get(number, str(number))
            self.statustext(2 if why == "Missing Takeoff Cmd" else 4,
                            "Auto: Missing Takeoff Cmd" if why == "Missing Takeoff Cmd"
                            else f"Mode change to {name} failed: {why}")
            return FAILED
        self.enter(BEHAVIOUR[number], number=number)
        return ACCEPTED

    def enter(self, behaviour: Behaviour, *, takeoff_alt_m: float | None = None,
              number: int | None = None) -> None:
        # the autopilot's own switches (fence, failsafe) report the Copter mode that flies them
        self.copter_mode = number if number is not None else NUMBER_OF.get(behaviour, LOITER)
        if behaviour is Behaviour.FOLLOW:
            self.follow_target = None
        super().enter(behaviour, takeoff_alt_m=takeoff_alt_m)

    def hold_at(self, position: tuple[float, float, float], yaw: float,
                speed_m_s: float | None = None) -> None:
        """The fence's "brake" (FENCE_ACTION 4) holds in BRAKE."""
        self.enter(Behaviour.HOLD, number=BRAKE)
        self._set_hold(position, yaw, speed_m_s)

    def handle_set_mode(self, custom_mode: int) -> None:
        self.switch(int(custom_mode))

    # -- arming ----------------------------------------------------------------------------
    def _arm_refusal(self, force: bool) -> str:
        if self.copter_mode not in ARMABLE:
            return "Arm: Mode not armable"
        if force or self.params["ARMING_CHECK"] == 0:
            return ""
        if not self.gps_fix and (self.copter_mode in REQUIRES_POSITION
                                 or self.tuning.fence_action != FENCE_NONE):
            return "PreArm: Need Position Estimate"
        if not self.prearm_ok:
            return "PreArm: Battery 1 below minimum arming capacity"
        fence = self.geofence.arming_refusal(self.geodetic, self.home)
        return f"PreArm: Fence: {fence}" if fence else ""

    def disarm(self, reason: str = "") -> None:
        """ArduPilot keeps its mode when disarmed (a GUIDED take-off becomes plain GUIDED)."""
        self.follow_target = None
        super().disarm(reason)

    def _behaviour_after_disarm(self, behaviour: Behaviour) -> Behaviour:
        return Behaviour.FOLLOW if behaviour is Behaviour.TAKEOFF else behaviour

    # -- inbound ---------------------------------------------------------------------------
    def handle(self, msg: Any, src: tuple[int, int]) -> None:
        if msg.get_type() == "HEARTBEAT" and msg.type == GCS_TYPE \
                and src[0] == int(self.params["SYSID_MYGCS"]):
            self.last_gcs_heartbeat_s = self.now_s
        super().handle(msg, src)

    def announce_param_later(self, index: int) -> None:
        """ArduPilot answers a PARAM_SET with one PARAM_VALUE and says no more."""

    def unknown_param(self, name: str, index: int, src: tuple[int, int]) -> None:
        """ArduPilot answers no parameter reply for a name it lacks (no PARAM_ERROR)."""
        if index < 0 and name:
            self.statustext(4, f"Unknown parameter {name[:16]}")

    def handle_local_ned_target(self, msg: Any) -> None:
        if self.copter_mode != GUIDED:
            self.rejected_setpoints += 1          # dropped silently outside GUIDED
            self.last_setpoint_rejection = "not in GUIDED"
            return
        frame = msg.coordinate_frame
        # where and how the vehicle is matter in the offset and body frames alone
        here, yaw = (guided.UNUSED_HERE, 0.0) if frame == guided.LOCAL_NED else \
            (self.state.position_ned_m, self.yaw_rad)
        target, why = guided.decode(frame, msg.type_mask, (msg.x, msg.y, msg.z),
                                    (msg.vx, msg.vy, msg.vz), (msg.afx, msg.afy, msg.afz),
                                    msg.yaw, msg.yaw_rate, here, yaw)
        self._guided_target(target, why)

    def handle_global_target(self, msg: Any) -> None:
        if self.copter_mode != GUIDED:
            self.rejected_setpoints += 1
            self.last_setpoint_rejection = "not in GUIDED"
            return
        position = (math.nan, math.nan, math.nan)
        if not msg.type_mask & guided.POS_IGNORE:
            if msg.coordinate_frame not in (5, 6, 11):
                self._guided_target(None, f"frame {msg.coordinate_frame} unsupported")
                return
            alt = msg.alt if msg.coordinate_frame == 5 else self.home.alt_m + msg.alt
            position = self.home.to_ned(msg.lat_int * 1e-7, msg.lon_int * 1e-7, alt)
        target, why = guided.decode(1, msg.type_mask, position, (msg.vx, msg.vy, msg.vz),
                                    (msg.afx, msg.afy, msg.afz), msg.yaw, msg.yaw_rate,
                                    self.state.position_ned_m, self.yaw_rad)
        self._guided_target(target, why)

    def _guided_target(self, target: Any, why: str) -> None:
        if target is None:                       # mode_guided.init(true): stop where it is
            self.rejected_setpoints += 1
            self.last_setpoint_rejection = why
            if self.behaviour is Behaviour.FOLLOW:
                self.stop_following()
            return
        self.follow(target)
        if self.behaviour is Behaviour.TAKEOFF:  # a new destination ends the take-off
            self.behaviour = Behaviour.FOLLOW

    # -- commands --------------------------------------------------------------------------
    def execute_command(self, cmd: int, p: list[float], src: tuple[int, int],
                        frame: int | None = None) -> int:
        given = [v if math.isfinite(v) else 0.0 for v in p]   # ArduPilot reads unset as 0
        if cmd == 400:
            return self._arm_command(given)
        if cmd == 176:        # DO_SET_MODE: p2 = Copter mode number
            return self.switch(int(given[1]))
        if cmd == 22:
            return self._takeoff(p[6], frame)
        if cmd == 21:
            return self.switch(LAND)
        if cmd == 20:
            return self.switch(RTL)
        if cmd == 17:
            return self.switch(LOITER)
        if cmd == 300:        # MISSION_START: p1 = p2 = 0 only
            if given[0] != 0 or given[1] != 0:
                return DENIED
            result = self.switch(AUTO)
            if result == ACCEPTED:
                self.runner.start()
            return result
        if cmd == 178:        # DO_CHANGE_SPEED: p2 m/s
            if 0.0 < given[1] <= 100.0:
                self.runner.change_speed(given[1])
                return ACCEPTED
            return FAILED
        if cmd == 192:        # DO_REPOSITION: GUIDED, or p2 bit 0 (CHANGE_MODE)
            return self._reposition(p)
        return UNSUPPORTED

    def set_home(self, home: Home) -> None:
        """DO_SET_HOME also moves mission item 0, which is home on ArduPilot."""
        super().set_home(home)
        items = self.protocol.plans[MISSION]
        if items:
            self.protocol.store(MISSION, [home_item(self.home)] + items[1:])

    def _arm_command(self, p: list[float]) -> int:
        force = int(p[1]) == FORCE_MAGIC
        if p[0] == 1.0:
            if self.armed:
                return ACCEPTED
            if not state_finite(self.state):
                return FAILED
            why = self._arm_refusal(force)
            if why:
                self.statustext(2, why)
                return FAILED
            self.arm()
            return ACCEPTED
        if not self.armed:
            return ACCEPTED
        if not self.state.landed and not force:
            return FAILED
        self.disarm()
        return ACCEPTED

    def _takeoff(self, p7: float, frame: int | None) -> int:
        """GCS_MAVLink_Copter.cpp: p7 metres above home (COMMAND_INT: frame 3 only; `frame`
        None for a COMMAND_LONG)."""
        if frame is None:
            alt = p7 if math.isfinite(p7) else 0.0
        elif frame in (3, 6):
            alt = p7 - self.home.alt_m
        else:
            return DENIED
        if self.copter_mode != GUIDED or not self.armed or not self.state.landed or not alt > 0.0:
            return FAILED
        pos = self.state.position_ned_m
        self.behaviour = Behaviour.TAKEOFF
        self._takeoff_alt_m = alt
        self._hold = pos
        self.follow_target = None
        return ACCEPTED

    def _reposition(self, p: list[float]) -> int:
        change_mode = math.isfinite(p[1]) and int(p[1]) & 1
        if self.copter_mode != GUIDED and not change_mode:
            return DENIED
        if not (math.isfinite(p[4]) and math.isfinite(p[5])) or abs(p[4]) > 90 or abs(p[5]) > 180:
            return DENIED
        if not self.armed or self.state.landed:
            return FAILED
        if self.copter_mode != GUIDED and self.switch(GUIDED) != ACCEPTED:
            return FAILED
        alt = p[6] if math.isfinite(p[6]) else self.geodetic[2]
        target = self.home.to_ned(p[4], p[5], alt)
        self._guided_target(TargetNed(position_ned_m=target), "")
        return ACCEPTED

    # -- missions ----------------------------------------------------------------------------
    def _load_mission(self, items: list[MissionItem]) -> None:
        """Item 0 is served back as the current home; a plan of home alone is no mission."""
        items = [home_item(self.home)] + list(items[1:])
        self.protocol.store(MISSION, items)
        super()._load_mission(items if len(items) > 1 else [])

    # -- control period ------------------------------------------------------------------------
    def _failsafes(self) -> None:
        """The GCS failsafe (ArduCopter/events.cpp failsafe_gcs_check / failsafe_gcs_on_event)."""
        seen = self.last_gcs_heartbeat_s
        lost = seen is not None and self.now_s - seen > self.params["FS_GCS_TIMEOUT"]
        if not lost:
            if self.gcs_failsafe:
                self.gcs_failsafe = False
                self.statustext(2, "GCS Failsafe Cleared")
            return
        action = int(self.params["FS_GCS_ENABLE"])
        if self.gcs_failsafe or action == 0 or not self.armed:
            return
        self.gcs_failsafe = True
        self.record_failsafe("gcs")
        self.statustext(2, "GCS Failsafe")
        if self.state.landed:
            self.disarm()
        elif not (action == 2 and self.copter_mode == AUTO):
            number = _GCS_FS_MODES.get(action, RTL)
            if self.switch(number) != ACCEPTED:
                self.switch(LAND)

    def _guidance(self) -> Any:
        if not self.armed:
            return None
        if self.behaviour is Behaviour.TAKEOFF:
            pos = self.state.position_ned_m
            if -pos[2] >= self._takeoff_alt_m - TAKEOFF_DONE_M:
                self.behaviour = Behaviour.FOLLOW
                hold = self._hold or pos
                self._hold = (hold[0], hold[1], -self._takeoff_alt_m)
            else:
                return climb(self.tuning, self._hold or pos, self._takeoff_alt_m, self._hold_yaw)
        if self.behaviour is Behaviour.FOLLOW:
            return self._guided()
        return super()._guidance()

    def _guided(self) -> Any:
        target = self.follow_target
        if target is not None:
            n, e, d = target.position_ned_m
            if n != n and e != e and d != d \
                    and self.now_s - self.follow_time_s > self.params["GUID_TIMEOUT"]:
                self.stop_following()                    # velocity/accel timed out: stop
                target = None
        if self.sim.landed:
            here = self.state.position_ned_m
            if (self._hold or here)[2] >= here[2] - 0.3:
                return None                              # on the ground: idle until a take-off
        if target is not None:
            return target
        t = self.tuning
        return Guidance(self._hold or self.state.position_ned_m, self._hold_yaw,
                        t.cruise_speed_m_s, t.up_speed_m_s, t.down_speed_m_s)

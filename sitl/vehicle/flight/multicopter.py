"""A multicopter flying the shared behaviours (hold, take-off, mission, follow, RTL, land) on
the vehicle every personality is (sitl.vehicle.vehicle.Vehicle), over a sitl.core Simulator.

`Multicopter.tick(dt)` runs one control period on simulated time (personality failsafes →
guidance → setpoint → physics steps → geofence → land detector → telemetry).

A personality (sitl.px4.autopilot.Autopilot, sitl.ardupilot.copter.Copter) subclasses it and
declares, besides Vehicle's hooks: its tuning table (TUNING), its words (FENCE_WORDING,
TAKEOFF_TEXT, LANDING_TEXT, DISARM_TEXTS), its mission semantics (MISSION_*), and the hooks
marked "personality" below. Its modes are its own; each names the Behaviour it flies.
"""

from __future__ import annotations

import logging
import math
from typing import Any, NamedTuple

from sitl.core.sim import Setpoint, SimStatus, Simulator
from sitl.vehicle import telemetry
from sitl.vehicle.battery import Battery
from sitl.vehicle.geo import Home
from sitl.vehicle.mission import FENCE, MISSION, MissionItem, MissionProtocol, validate
from sitl.vehicle.params import ParamStore
from sitl.vehicle.vehicle import Vehicle

from .behaviour import Behaviour
from .geofence import FenceWording, Geofence
from .guidance import Guidance, climb, descend, stopping_point, to_setpoint
from .land_detector import NO_LAND_EVENT, LandDetector
from .mission_runner import MissionRunner, MissionWording
from .rtl import Rtl, RtlPhase
from .target import TargetNed
from .tuning import Tuning, TuningSources

_log = logging.getLogger(__name__)   # `mavplan sitl -v` shows it; nothing is configured here

ON_GROUND, IN_AIR, TAKEOFF, LANDING = 1, 2, 3, 4   # MAV_LANDED_STATE
GPS_FIX_AFTER_S = 0.5      # simulated GPS needs a moment after boot before its first 3-D fix
Vec3 = tuple[float, float, float]


class Multicopter(Vehicle):
    """The flight state every multicopter personality shares, and everything that changes it."""

    TUNING: TuningSources          # personality: its parameters → the shared SI tuning
    FENCE_WORDING: FenceWording    # personality: what its geofence says
    # personality: what the land detector announces, "" = nothing
    TAKEOFF_TEXT, LANDING_TEXT = "", ""
    # personality: what an automatic disarm says, by LandEvent.disarm (absent = nothing)
    DISARM_TEXTS: dict[str, str] = {}
    # personality: mission semantics (the first item flown, commands flown as a pass, what
    # the store accepts)
    MISSION_FIRST_ITEM = 0
    MISSION_PASS_COMMANDS: frozenset[int] = frozenset()
    MISSION_WORDING = MissionWording()          # what the mission says as it runs
    MISSION_VALIDATE = staticmethod(validate)

    def __init__(self, sim: Simulator, writer: Any, *, home: Home, sysid: int, params: ParamStore,
                 signing_key: bytes | None = None, signing_state: Any = None) -> None:
        super().__init__(sim, writer, home=home, sysid=sysid, params=params,
                         signing_key=signing_key, signing_state=signing_state)
        self.tuning = Tuning(self.params, self.TUNING)
        self.battery = Battery(capacity_mah=self.tuning.battery_capacity_mah)
        self.behaviour = Behaviour.HOLD
        self.runner = MissionRunner(self.tuning, lambda: self.home, self.statustext,
                                    self._on_reached, self._on_current,
                                    first_item=self.MISSION_FIRST_ITEM,
                                    pass_commands=self.MISSION_PASS_COMMANDS,
                                    wording=self.MISSION_WORDING)
        self.protocol = MissionProtocol(self.send, self._on_plan_changed, self.runner.set_current,
                                        self.statustext, validate=self.MISSION_VALIDATE)
        self.geofence = Geofence(self.tuning, self.FENCE_WORDING)
        self.follow_target: TargetNed | None = None   # the ground station's last setpoint
        self.follow_time_s = -math.inf                # when it came (vehicle time)
        self.active_target: TargetNed | None = None   # what POSITION_TARGET_LOCAL_NED reports
        self._hold: Vec3 | None = None
        self._hold_yaw = math.nan
        self._hold_speed_m_s: float | None = None
        self._takeoff_alt_m = self.tuning.takeoff_alt_m
        self._rtl: Rtl | None = None
        self._land_xy: Vec3 | None = None
        self.land_detector = LandDetector()
        self._limits: tuple[float, float, float, float] | None = None
        # the last period's guidance and what it made (_apply): a period that flies the same
        # guidance on the same tuning reuses it, and gives the simulator nothing new
        self._applied: _Applied | None = None
        self._last_current_sent: tuple[int, int] = (-1, -1)

    # -- state as telemetry reads it ----------------------------------------------------------
    @property
    def gps_failed(self) -> bool:
        """personality: whether the GPS was made to fail (PX4 failure injection)."""
        return False

    @property
    def gps_fix(self) -> bool:
        return self.sim.time_s >= GPS_FIX_AFTER_S and not self.gps_failed

    @property
    def prearm_ok(self) -> bool:
        return self.gps_fix and self.battery.remaining_fraction > 0.05

    @property
    def landed_state(self) -> int:
        s = self.state
        if s.landed:
            return ON_GROUND
        if self.behaviour is Behaviour.TAKEOFF or \
                (self.behaviour is Behaviour.MISSION and self.runner.taking_off):
            return TAKEOFF
        if self._landing_now:
            return LANDING
        return IN_AIR

    @property
    def _landing_now(self) -> bool:
        b = self.behaviour
        return b is Behaviour.LAND or (b is Behaviour.RTL and self._rtl is not None
                                       and self._rtl.phase is RtlPhase.LAND) or \
            (b is Behaviour.MISSION and self.runner.landing)

    @property
    def in_mission_mode(self) -> bool:
        return self.behaviour is Behaviour.MISSION

    @property
    def mode_name(self) -> str:
        """personality: the current mode's name, for the log."""
        return self.behaviour.value

    @property
    def mission_cursor(self) -> MissionRunner:
        """What DO_SET_MISSION_CURRENT moves."""
        return self.runner

    # -- parameters and plans ---------------------------------------------------------------
    def param_was_set(self, index: int, name: str, value: float) -> None:
        """A PARAM_SET stored `value` in parameter `index` called `name`."""
        capacity = self.tuning.battery_capacity_mah
        if capacity > 0:
            self.battery.capacity_mah = capacity
        self.announce_param_later(index)

    def _on_current(self, seq: int) -> None:
        key = (seq, self.runner.state if hasattr(self, "runner") else 0)
        if key != self._last_current_sent:  # MISSION_CURRENT goes out on every change
            self._last_current_sent = key
            telemetry.mission_current(self)

    def _on_plan_changed(self, mission_type: int) -> None:
        if mission_type == MISSION:
            self._load_mission(self.protocol.plans[MISSION])
        elif mission_type == FENCE:
            flying_at = self.geodetic if self.armed and not self.state.landed else None
            self.geofence.load(self.protocol.plans[FENCE], self.home, flying_at, self.statustext)

    def _load_mission(self, items: list[MissionItem]) -> None:
        self.runner.load(items)
        if self.behaviour is Behaviour.MISSION and self.armed:
            self.runner.start()

    # -- behaviours ------------------------------------------------------------------------------
    def enter(self, behaviour: Behaviour, *, takeoff_alt_m: float | None = None) -> None:
        """Fly `behaviour` from now on (a personality's mode switch, a failsafe, the fence)."""
        pos = self.state.position_ned_m
        if self.behaviour is Behaviour.MISSION and behaviour is not Behaviour.MISSION:
            self.runner.pause()
        changed = behaviour is not self.behaviour
        self.behaviour = behaviour
        if changed:
            _log.info("t %.1f s: mode %s", self.now_s, self.mode_name)
        self._hold, self._hold_yaw, self._hold_speed_m_s = self._stopping_point(), self.yaw_rad, None
        if behaviour is Behaviour.TAKEOFF:
            self._takeoff_alt_m = max(takeoff_alt_m if takeoff_alt_m is not None
                                      else self.tuning.takeoff_alt_m, -pos[2])
        elif behaviour is Behaviour.RTL:
            self._rtl = Rtl(self.tuning, pos, landed=self.state.landed)
        elif behaviour is Behaviour.LAND:
            self._land_xy = pos
        elif behaviour is Behaviour.MISSION and self.armed:
            self.runner.start()
        self._entered(behaviour)
        telemetry.heartbeat(self)

    def _entered(self, behaviour: Behaviour) -> None:
        """personality: a behaviour was just entered (its own state to reset)."""

    def _stopping_point(self) -> Vec3:
        """Where a hold entered now ends up: braking at the tuning's deceleration rather than
        snapping back."""
        s = self.state
        return s.position_ned_m if s.landed else stopping_point(self.tuning, s.position_ned_m,
                                                                  s.velocity_ned_m_s)

    def hold_at(self, position: Vec3, yaw: float, speed_m_s: float | None = None) -> None:
        """Hold at `position` (NED m), facing `yaw` (rad, NaN = keep), reached at `speed_m_s`."""
        self.enter(Behaviour.HOLD)
        self._set_hold(position, yaw, speed_m_s)

    def _set_hold(self, position: Vec3, yaw: float, speed_m_s: float | None) -> None:
        self._hold, self._hold_speed_m_s = position, speed_m_s
        if math.isfinite(yaw):
            self._hold_yaw = yaw

    def follow(self, target: TargetNed) -> None:
        """A ground-station setpoint to follow (in FOLLOW) from now on."""
        self.follow_target = target
        self.follow_time_s = self.now_s

    def stop_following(self) -> None:
        """Drop the ground station's setpoint and hold where braking ends."""
        self.follow_target = None
        self._hold = self._stopping_point()

    # -- arming --------------------------------------------------------------------------------
    def arm(self) -> None:
        _log.info("t %.1f s: armed", self.now_s)
        self.armed = True
        self.land_detector.armed()
        self.battery.armed = True
        self.sim.arm()
        self._applied = None   # arming resets the controller: it takes the next setpoint anew
        self._hold = self.state.position_ned_m
        if self.behaviour is Behaviour.MISSION:
            self.runner.start()
        telemetry.heartbeat(self)

    def disarm(self, reason: str = "") -> None:
        """Stop the motors; say `reason` ("" = nothing)."""
        _log.info("t %.1f s: disarmed", self.now_s)
        self.armed = False
        self.battery.armed = False
        self.sim.disarm()
        self._applied = None   # as arm()
        self.behaviour = self._behaviour_after_disarm(self.behaviour)
        if self.behaviour is Behaviour.MISSION:
            self.runner.pause()
        if reason:
            self.statustext(6, reason)
        telemetry.heartbeat(self)

    def _behaviour_after_disarm(self, behaviour: Behaviour) -> Behaviour:
        """personality: the behaviour a disarm leaves the vehicle in."""
        return behaviour

    def _auto_disarm(self) -> None:
        """The land detector's texts and automatic disarming, while armed."""
        if not self.armed:
            return
        event = self.land_detector.update(self.tuning, self.sim.time_s, self.sim.landed)
        if event is NO_LAND_EVENT:
            return
        if event.took_off and self.TAKEOFF_TEXT:
            self.statustext(6, self.TAKEOFF_TEXT)
        if event.landed and self.LANDING_TEXT:
            self.statustext(6, self.LANDING_TEXT)
        if event.disarm:
            self.disarm(self.DISARM_TEXTS.get(event.disarm, ""))

    # -- control period --------------------------------------------------------------------------
    def tick(self, dt_s: float, steps: int) -> None:
        """One control period of `dt_s` simulated seconds made of `steps` physics steps."""
        self._failsafes()
        self._apply(self._guidance())
        self.sim.step(steps)
        self.battery.step(dt_s)
        self.geofence.update(self)
        if self.armed:
            self._auto_disarm()
        if self._param_changed or self._param_list_next is not None:
            self._send_param_burst()
        self._send_telemetry()

    def _failsafes(self) -> None:
        """personality: its failsafe timers (offboard loss, GCS loss…), before guidance."""

    def _guidance(self) -> Guidance | TargetNed | None:
        """What the shared behaviours fly this period (None = idle on the ground). A
        personality flies its own behaviours first and hands the rest to this."""
        if not self.armed:
            return None
        if self.behaviour is Behaviour.FOLLOW:
            return self.follow_target
        s = self.state
        pos, yaw = s.position_ned_m, self._hold_yaw
        if self.behaviour is Behaviour.TAKEOFF:
            if abs(pos[2] + self._takeoff_alt_m) <= self.tuning.altitude_acceptance_m * 0.5:
                self.enter(Behaviour.HOLD)
                self._hold = (self._hold[0], self._hold[1], -self._takeoff_alt_m)  # type: ignore[index]
            else:
                return climb(self.tuning, self._hold or pos, self._takeoff_alt_m, yaw)
        if self.behaviour is Behaviour.MISSION:
            g = self.runner.guidance(pos, self.yaw_rad, s.landed, self.now_s)
            if g is not None:
                self._hold = g.position_ned_m if not g.landing else pos
                return g
            if s.landed:
                return None
        if self.behaviour is Behaviour.RTL and self._rtl is not None:
            return self._rtl.guidance(pos, yaw)
        if self.behaviour is Behaviour.LAND:
            return descend(self.tuning, self._land_xy or pos, pos, yaw)
        return self._hold_guidance()

    def _hold_guidance(self) -> Guidance | None:
        s = self.state
        pos = s.position_ned_m
        hold = self._hold or pos
        if s.landed and hold[2] >= pos[2] - 0.3:
            return None  # hold on the ground = stay landed with motors at idle
        t = self.tuning
        return Guidance(hold, self._hold_yaw, self._hold_speed_m_s or t.cruise_speed_m_s,
                        t.up_speed_m_s, t.down_speed_m_s)

    def _apply(self, g: Guidance | TargetNed | None) -> None:
        """Give the simulator this period's setpoint and limits (to_setpoint).

        Guidance of the very values of the last period's (to the bit: equal floats may still
        differ in the sign of a zero), on unchanged tuning (and, idle on the ground, at the
        same position), makes the same setpoint, limits and target: they are reused. The
        simulator is then not given the setpoint again, as taking an identical setpoint
        changes nothing in its controller (sitl.core Controller.set_setpoint), unless
        something else set one since, the controller was reset by an arm or disarm, or the
        physics stopped.
        """
        sim = self.sim
        version = self.tuning.version
        position = self.state.position_ned_m if g is None else None
        last = self._applied
        if last is not None and last.version == version and \
                (last.guidance is g or (type(g) is Guidance and _same_guidance(last.guidance, g))) \
                and (position is None and last.position is None or
                     _same_position(last.position, position)):
            self.active_target = last.target
            if sim.setpoint is not last.setpoint or sim.status is not SimStatus.RUNNING:
                sim.set_setpoint(last.setpoint)
            return
        setpoint, limits, self.active_target = to_setpoint(
            g, self.tuning, position if position is not None else _NO_POSITION)
        if limits != self._limits:
            self._limits = limits
            sim.set_limits(horizontal_speed_m_s=limits[0], up_speed_m_s=limits[1],
                           down_speed_m_s=limits[2], tilt_max_deg=limits[3])
        sim.set_setpoint(setpoint)
        self._applied = _Applied(g, version, position, setpoint, self.active_target) \
            if version is not None else None


_NO_POSITION: Vec3 = (math.nan, math.nan, math.nan)   # to_setpoint reads it only for None


def _same_bits(x: object, y: object) -> bool:
    """The same object, or equal floats with the same sign (0.0 and -0.0 differ; NaN is
    never the same: a new NaN is taken as a change)."""
    return x is y or (type(x) is float and type(y) is float and x == y and
                      (x != 0.0 or math.copysign(1.0, x) == math.copysign(1.0, y)))


def _same_guidance(a: Guidance | TargetNed | None, b: Guidance | TargetNed | None) -> bool:
    """Whether `b` is `a`, or a Guidance of the same values to the bit, field by field. Another
    target object is taken as new (a decoded setpoint's values are fresh each time)."""
    if a is b:
        return True
    if type(a) is not Guidance or type(b) is not Guidance:
        return False
    fields_b = b.__dict__
    for name, x in a.__dict__.items():
        y = fields_b[name]
        if x is y:
            continue
        if type(x) is tuple and type(y) is tuple:
            if len(x) != len(y) or not all(_same_bits(u, v) for u, v in zip(x, y)):
                return False
        elif not _same_bits(x, y):
            return False
    return True


def _same_position(a: Vec3 | None, b: Vec3 | None) -> bool:
    """Whether `a` and `b` are both None, or the same floats to the bit."""
    return a is b or (a is not None and b is not None and _same_bits(a[0], b[0]) and
                      _same_bits(a[1], b[1]) and _same_bits(a[2], b[2]))


class _Applied(NamedTuple):
    """What one period's guidance made (Multicopter._apply): the guidance, the tuning version
    and (idle) the position it was made at, the setpoint given and the target reported."""

    guidance: Guidance | TargetNed | None
    version: int
    position: Vec3 | None
    setpoint: Setpoint
    target: TargetNed | None

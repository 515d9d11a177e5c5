"""Mission execution: the stored plan flown item by item, as PX4's navigator and ArduCopter's
AUTO mode (mode_auto.cpp) both do it; a personality declares its first item and the commands
it flies as a pass (`first_item`, `pass_commands`).

Flown: NAV_TAKEOFF (and VTOL_TAKEOFF), NAV_WAYPOINT (hold time p1, acceptance radius p2, yaw
p4), NAV_LOITER_TIME, NAV_LOITER_UNLIM, NAV_LOITER_TO_ALT, NAV_DELAY, NAV_LAND (and VTOL_LAND),
NAV_RETURN_TO_LAUNCH, DO_CHANGE_SPEED, DO_JUMP, DO_SET_HOME. Payload items (camera, gimbal,
ROI, servo, gripper, winch) pass as PX4's navigator passes them on to a payload the simulator
does not have: silently, the mission goes on. Any other item is skipped with a short STATUSTEXT.
Frames 3/6 are heights above home, 0/5 altitudes AMSL. Lat/lon 0,0 on a take-off, land or loiter
item means "here" (the Mission Planner convention the test missions use).

Started on the ground with a first item that is not a take-off, PX4 (navigator mission.cpp,
do_need_vertical_takeoff / calculate_takeoff_altitude) climbs vertically to the item's altitude,
at least MIS_TAKEOFF_ALT, before it moves; so does the runner.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

from sitl.vehicle.geo import Home
from sitl.vehicle.mission import MissionItem
from .guidance import Guidance, climb, descend, goto, heading_to, horizontal_distance, reached
from .rtl import Rtl
from .tuning import Tuning

NO_MISSION, NOT_STARTED, ACTIVE, PAUSED, COMPLETE = 1, 2, 3, 4, 5
MAX_DISTANCE_FROM_HOME_M = 50_000.0
_HERE_COMMANDS = {17, 18, 19, 21, 22, 31, 84, 85}
_POSITION_COMMANDS = {16, 17, 18, 19, 21, 22, 31, 84, 85}
_TAKEOFF, _LAND = {22, 84}, {21, 85}
_NAV_FLOWN = frozenset({16, 17, 19, 20, 21, 22, 31, 84, 85, 93})
# DO items PX4 hands to a camera, gimbal or other payload (vehicle_command) and moves past:
# ROI 195-197/201, servo/relay/actuator 181-187, camera 200/203/206/214/2000-2004/2500/2501/530-532,
# mount and gimbal manager 204/205/1000/1001, gripper 211, winch 42600, VTOL transition 3000.
PAYLOAD_COMMANDS = frozenset({181, 182, 183, 184, 187, 195, 196, 197, 200, 201, 203, 204, 205, 206,
                              211, 214, 530, 531, 532, 1000, 1001, 2000, 2001, 2003, 2004, 2500,
                              2501, 3000, 42600})
Vec3 = tuple[float, float, float]
Text = tuple[int, str]          # (MAV_SEVERITY, STATUSTEXT text)


def _silent(_item: MissionItem) -> Text | None:
    return None


@dataclass(frozen=True)
class MissionWording:
    """What a personality says while its mission runs (each personality declares its own);
    None, and the defaults: nothing."""

    started: Callable[[MissionItem], Text | None] = _silent      # an item begins
    reached: Callable[[MissionItem], Text | None] = _silent      # a position item is reached
    unsupported: Callable[[MissionItem], Text | None] = _silent  # an item skipped
    finished: Text | None = None                                 # the last item done


class MissionRunner:
    """Walks the plan; `guidance()` is called every control tick while flying the mission."""

    def __init__(self, tuning: Tuning, home: Callable[[], Home],
                 statustext: Callable[[int, str], None], on_reached: Callable[[int], None],
                 on_current: Callable[[int], None], *, first_item: int = 0,
                 pass_commands: frozenset[int] = frozenset(),
                 wording: MissionWording = MissionWording()) -> None:
        self.tuning = tuning
        self._home = home
        self._statustext = statustext
        self._on_reached = on_reached
        self._on_current = on_current
        self.items: list[MissionItem] = []
        self.current = 0
        self.state = NO_MISSION
        self.invalid_reason = ""
        self.speed_m_s: float | None = None
        self._jumps: dict[int, int] = {}
        self._target: Vec3 | None = None
        self._arrived_s: float | None = None
        self._rtl: Rtl | None = None
        self._yaw = math.nan
        self._ground_takeoff: Vec3 | None = None   # the vertical climb before a ground start
        # personality: the first item flown (ArduPilot: 1, item 0 is home) and commands flown
        # as a waypoint passed without a stop (ArduPilot's NAV_SPLINE_WAYPOINT)
        self.first_item = first_item
        self.pass_commands = pass_commands
        self.wording = wording
        self._announced: int | None = None        # the item whose start was said

    # -- plan management -------------------------------------------------------------------
    def change_speed(self, speed_m_s: float) -> None:
        """DO_CHANGE_SPEED from a command: the speed of the legs flown from now on [m/s]."""
        self.speed_m_s = speed_m_s

    def load(self, items: list[MissionItem]) -> None:
        self.items = list(items)
        self._jumps.clear()
        self.speed_m_s = None
        flagged = [i for i, it in enumerate(self.items) if it.current]
        first = flagged[0] if flagged else 0
        self._set_index(max(first, self.first_item) if len(self.items) > self.first_item else 0)
        self.state = NOT_STARTED if self.items else NO_MISSION
        self.invalid_reason = self._check()
        if self.invalid_reason:
            self._statustext(3, self.invalid_reason)

    def _check(self) -> str:
        """PX4-style feasibility check: position items within reach of home and not below it."""
        home = self._home()
        for it in self.items:
            if it.frame not in (0, 3, 5, 6) or it.command not in _POSITION_COMMANDS:
                continue
            if (it.x, it.y) != (0, 0) or it.command not in _HERE_COMMANDS:
                n, e, _ = home.to_ned(it.lat_deg, it.lon_deg, home.alt_m)
                dist = math.hypot(n, e)
                if dist > MAX_DISTANCE_FROM_HOME_M:
                    return f"Mission rejected: item {it.seq} is {dist / 1000:.0f} km from home"
            height = it.z if it.frame in (3, 6) else it.z - home.alt_m
            if it.command not in _LAND | _TAKEOFF and math.isfinite(height) and height < -0.5:
                return f"Mission rejected: item {it.seq} is {-height:.0f} m below home"
        return ""

    @property
    def valid(self) -> bool:
        return bool(self.items) and not self.invalid_reason

    def set_current(self, seq: int) -> bool:
        if not 0 <= seq < len(self.items):
            return False
        self._set_index(seq)
        if self.state == COMPLETE:
            self.state = NOT_STARTED
        return True

    def _set_index(self, seq: int) -> None:
        self.current = seq
        self._announced = None
        self._target = None
        self._arrived_s = None
        self._rtl = None
        self._ground_takeoff = None
        self._on_current(seq)

    def start(self) -> None:
        if self.state in (NOT_STARTED, PAUSED):
            self.state = ACTIVE
            self._on_current(self.current)
        elif self.state == COMPLETE:  # PX4 restarts a finished mission from the top
            self._set_index(self.first_item if len(self.items) > self.first_item else 0)
            self._jumps.clear()
            self.state = ACTIVE

    def pause(self) -> None:
        if self.state == ACTIVE:
            self.state = PAUSED

    # -- execution -------------------------------------------------------------------------
    def guidance(self, position: Vec3, yaw: float, landed: bool, now_s: float) -> Guidance | None:
        """Guidance for this tick, or None when the mission is complete (hold)."""
        if self.state != ACTIVE:
            return None
        if math.isnan(self._yaw):
            self._yaw = yaw
        for _ in range(64):  # bounded: DO_JUMP loops without NAV items cannot hang the loop
            if self.current >= len(self.items):
                self.state = COMPLETE
                self._say(self.wording.finished)
                self._on_current(self.current)
                return None
            item = self.items[self.current]
            if self._announced != self.current:
                self._announced = self.current
                self._say(self.wording.started(item))
            result = self._nav(item, position, landed, now_s)
            if result is not None:
                return result
        return None

    def _say(self, text: Text | None) -> None:
        if text is not None:
            self._statustext(*text)

    def _reached(self, seq: int) -> None:
        if 0 <= seq < len(self.items):
            self._say(self.wording.reached(self.items[seq]))
        self._on_reached(seq)

    def _advance(self, reached_seq: int | None) -> None:
        if reached_seq is not None:
            self._reached(reached_seq)
        if self.current + 1 >= len(self.items):
            self.current = len(self.items)
            self._target = None
            return
        self._set_index(self.current + 1)

    def _item_position(self, item: MissionItem, position: Vec3) -> Vec3:
        home = self._home()
        if (item.x, item.y) == (0, 0) and item.command in _HERE_COMMANDS:
            n, e = position[0], position[1]
        else:
            n, e, _ = home.to_ned(item.lat_deg, item.lon_deg, home.alt_m)
        height = item.z if item.frame in (3, 6) else item.z - home.alt_m
        if not math.isfinite(height):
            height = -position[2]
        return (n, e, -height)

    def _nav(self, item: MissionItem, position: Vec3, landed: bool, now_s: float) -> Guidance | None:
        p = self.tuning
        if item.command in self.pass_commands:
            item = replace(item, command=16)
        cmd = item.command
        if cmd == 178:  # DO_CHANGE_SPEED: p2 speed, -1 = no change
            if math.isfinite(item.param2) and item.param2 > 0:
                self.speed_m_s = item.param2
            self._advance(None)
            return None
        if cmd == 177:  # DO_JUMP: p1 target seq, p2 repeat count (negative = forever)
            done = self._jumps.get(item.seq, 0)
            repeat = int(item.param2) if math.isfinite(item.param2) else 0
            target = int(item.param1) if math.isfinite(item.param1) else -1
            if 0 <= target < len(self.items) and (repeat < 0 or done < repeat):
                self._jumps[item.seq] = done + 1
                self._set_index(target)
            else:
                self._advance(None)
            return None
        if cmd == 179:  # DO_SET_HOME is applied by the autopilot; nothing to fly
            self._advance(None)
            return None
        if cmd in PAYLOAD_COMMANDS:
            self._advance(None)
            return None
        if cmd not in _NAV_FLOWN:
            self._say(self.wording.unsupported(item))
            self._advance(None)
            return None
        if self._ground_takeoff is None and landed and cmd not in _TAKEOFF | _LAND \
                and self.current == self._first_nav():
            height = max(-self._item_position(item, position)[2], p.takeoff_alt_m, 1.0)
            self._ground_takeoff = (position[0], position[1], -height)
        if self._ground_takeoff is not None and not landed and \
                abs(position[2] - self._ground_takeoff[2]) <= p.altitude_acceptance_m:
            self._ground_takeoff = (math.nan, math.nan, math.nan)   # climbed: fly the item
        if self._ground_takeoff is not None and math.isfinite(self._ground_takeoff[2]):
            return climb(p, self._ground_takeoff, -self._ground_takeoff[2], self._yaw)
        if self._target is None:
            self._target = self._item_position(item, position)
            if cmd in _TAKEOFF:
                height = max(-self._target[2], p.takeoff_alt_m)
                self._target = (position[0], position[1], -height)
        target = self._target
        if cmd in _TAKEOFF:
            if reached(p, position, target, 1.0e9):
                self._advance(item.seq)
                return None
            return climb(p, position, -target[2], self._yaw)
        if cmd in _LAND:
            if landed and self._arrived_s is not None:
                self._advance(item.seq)
                return descend(p, target, position, self._yaw)
            if horizontal_distance(position, target) > 1.0 and self._arrived_s is None:
                return goto(p, (target[0], target[1], position[2]), self._heading(position, target),
                            self.speed_m_s)
            self._arrived_s = self._arrived_s if self._arrived_s is not None else now_s
            return descend(p, target, position, self._yaw)
        if cmd == 20:
            if self._rtl is None:
                self._rtl = Rtl(p, position, landed=landed)
            if landed and self._rtl.phase.name == "LAND":
                self._advance(item.seq)
            return self._rtl.guidance(position, self._yaw)
        if cmd == 93:  # NAV_DELAY: hold here p1 seconds
            self._target = self._target if self._arrived_s is not None else position
            target = self._target
        hold_s = item.param1 if cmd in (16, 19, 93) and math.isfinite(item.param1) else 0.0
        radius = item.param2 if cmd == 16 and math.isfinite(item.param2) else None
        if self._arrived_s is None and (cmd == 93 or reached(p, position, target, radius)):
            self._arrived_s = now_s
            if cmd == 17:
                self._reached(item.seq)  # loiter forever: reached, but never complete
        if self._arrived_s is not None and cmd != 17 and now_s - self._arrived_s >= max(0.0, hold_s):
            self._advance(item.seq)
            return None
        if cmd in (16, 17, 19, 31) and math.isfinite(item.param4):
            self._yaw = math.radians(item.param4)  # the item's yaw (p4, degrees); NaN = face the leg
            return goto(p, target, self._yaw, self.speed_m_s)
        return goto(p, target, self._heading(position, target), self.speed_m_s)

    def _heading(self, position: Vec3, target: Vec3) -> float:
        self._yaw = heading_to(position, target, self._yaw)
        return self._yaw

    def _first_nav(self) -> int:
        for i, it in enumerate(self.items):
            if it.command in _NAV_FLOWN:
                return i
        return -1

    @property
    def landing(self) -> bool:
        if self.state != ACTIVE or self.current >= len(self.items):
            return False
        cmd = self.items[self.current].command
        return (cmd in _LAND and self._arrived_s is not None) or \
            (cmd == 20 and self._rtl is not None and self._rtl.phase.name == "LAND")

    @property
    def taking_off(self) -> bool:
        climbing = self._ground_takeoff is not None and math.isfinite(self._ground_takeoff[2])
        return self.state == ACTIVE and self.current < len(self.items) and \
            (self.items[self.current].command in _TAKEOFF or climbing)

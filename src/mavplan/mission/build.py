"""Mission items -> Mission: the semantics shared by the .plan and WPL readers.

Rules (the README repeats them):

- ``Mission.waypoints[0]`` is the take-off point, directly above home (north = east = 0)
  at the NAV_TAKEOFF altitude, or, without a NAV_TAKEOFF, at the first waypoint's altitude.
  A take-off altitude must be at least 1 m above home (a frame-0 take-off below home is
  refused). A waypoint within 1 cm of the take-off point is merged into it.
- Altitudes: frames GLOBAL (0) and GLOBAL_INT (5) are AMSL (minus the home altitude);
  GLOBAL_RELATIVE_ALT (3) and GLOBAL_RELATIVE_ALT_INT (6) are relative to home; terrain
  frames (10, 11) are refused (no terrain data); local and body frames are refused (their
  origin is the vehicle's EKF origin, unknown to a file).
- Latitude = longitude = 0 means "the current position" (the previous waypoint), and an
  altitude of exactly 0 on a waypoint-like item means "keep the current altitude", as
  ArduPilot does.
- Consecutive waypoints at the same point (within 1 cm): an item that means "stay here"
  (0,0 position or altitude 0, a hold, NAV_DELAY) is merged into the previous waypoint
  (holds add up, a given yaw replaces); two explicit identical positions without a hold
  are an error. Items after NAV_LAND / NAV_RETURN_TO_LAUNCH / NAV_LOITER_UNLIM are kept,
  not flown, whatever they are.
- Every item is checked: its fields fit MISSION_ITEM_INT (the readers check that with
  `mavplan.mission.ranges.check_item`), positions finite, latitude/longitude in range,
  within `MAX_DISTANCE_FROM_HOME_M` of home, altitude within +-10 km of home; home within
  the globe at -500 to 10 000 m AMSL; holds at most a day, yaws within +-360 deg,
  acceptance radii at most 1 000 m (`mavplan.mission.ranges`).
- Command treatment is in `mavplan.mission.commands`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from itertools import repeat
from pathlib import Path

import numpy as np

from mavplan.errors import InputError
from mavplan.mission import commands as C
from mavplan.mission import ranges as R
from mavplan.mission.commands import Support, command_name, frame_name, rule_for
from mavplan.mission.geodesy import geodetic_to_ned, ground_distance_m
from mavplan.mission.model import (EndAction, GeodeticPoint, Limits, Mission, MissionItem,
                                   NotFlown, PositionNed, Waypoint, Weights, many)
from mavplan.mission.ranges import (AMSL_FRAMES, GLOBAL_FRAMES, MISSION_FRAME,
                                    RELATIVE_FRAMES, TERRAIN_FRAMES)

MAX_DISTANCE_FROM_HOME_M = float(R.OFFSET_FROM_HOME_M.high)     # 100 km
MAX_HEIGHT_ABOVE_HOME_M = float(R.HEIGHT_ABOVE_HOME_M.high)     # 10 km
MIN_TAKEOFF_ALT_M = float(R.TAKEOFF_ALT_M.low)                  # 1 m
SAME_POINT_M = 0.01
TAKEOFF_POSITION_TOLERANCE_M = 1.0
SPEED_CAP_FRACTION = 0.9  # of the horizontal speed limit: room for the curve between
_PLAIN_COMMANDS = frozenset({C.NAV_WAYPOINT, C.NAV_SPLINE_WAYPOINT})
_PLAIN_FRAMES = AMSL_FRAMES | RELATIVE_FRAMES
_PLAIN_RUN = 8   # shorter runs of plain waypoints are added item by item


def validate_home(source: str | Path, home: GeodeticPoint, item: str = "home") -> None:
    """Raise InputError unless home is finite, on the globe and within
    `ranges.HOME_ALT_AMSL_M` (-500 to 10 000 m AMSL)."""
    values = (home.lat_deg, home.lon_deg, home.alt_m)
    if not all(math.isfinite(v) for v in values):
        raise InputError(source, f"position must be finite, got {values}", item=item)
    if home.lat_deg not in R.LAT_DEG or home.lon_deg not in R.LON_DEG:
        raise InputError(source, f"latitude/longitude out of range: {home.lat_deg}, "
                         f"{home.lon_deg}", item=item)
    if home.alt_m not in R.HOME_ALT_AMSL_M:
        raise InputError(source, f"altitude must be within {R.HOME_ALT_AMSL_M}, got "
                         f"{home.alt_m:g}", item=item)


@dataclass
class _Builder:
    source: str | Path
    home: GeodeticPoint
    home_alt_known: bool
    limits: Limits
    waypoints: list[Waypoint] = field(default_factory=list)
    not_flown: list[NotFlown] = field(default_factory=list)
    end_action: EndAction = EndAction.HOLD
    ended_by: MissionItem | None = None
    speed_m_s: float | None = None
    takeoff_seq: int | None = None
    # id(item) -> (ground distance from home, north, east), for every item with a position
    # on the globe, projected in one vectorised pass (`project_items`)
    projected: dict[int, tuple[float, float, float]] = field(default_factory=dict)

    def error(self, item: MissionItem, problem: str) -> InputError:
        return InputError(self.source, problem, item=f"item {item.seq}")

    def keep(self, item: MissionItem, reason: str) -> None:
        self.not_flown.append(NotFlown(item, f"{command_name(item.command)}: {reason}"))

    @property
    def current(self) -> PositionNed:
        return self.waypoints[-1].position

    # -- positions -------------------------------------------------------------------
    def height_above_home(self, item: MissionItem) -> float:
        if item.frame in TERRAIN_FRAMES:
            raise self.error(item, f"{frame_name(item.frame)}: altitude above terrain "
                             "needs terrain data, which mavplan does not have")
        if item.frame not in AMSL_FRAMES | RELATIVE_FRAMES:
            raise self.error(item, f"{frame_name(item.frame)} is not supported for "
                             f"{command_name(item.command)} (use frame 0, 3, 5 or 6)")
        if math.isnan(item.z):
            raise self.error(item, "altitude is missing (null/NaN; QGC writes null for "
                             "altitudes it computes from terrain data at upload)")
        if not math.isfinite(item.z):
            raise self.error(item, f"altitude must be finite, got {item.z}")
        if item.frame in AMSL_FRAMES:
            if not self.home_alt_known:
                raise self.error(item, f"{frame_name(item.frame)} altitude is AMSL but the "
                                 "file gives no home altitude (give the home with "
                                 "mavplan compile --home LAT,LON,ALT)")
            up = item.z - self.home.alt_m
        else:
            up = item.z
        if abs(up) > MAX_HEIGHT_ABOVE_HOME_M:
            raise self.error(item, f"altitude {up:.0f} m relative to home is beyond "
                             f"+-{MAX_HEIGHT_ABOVE_HOME_M:.0f} m")
        return up

    def horizontal(self, item: MissionItem) -> tuple[float, float] | None:
        """(north, east) of the item, None for 0,0 = the current position."""
        if item.frame not in GLOBAL_FRAMES:
            if item.frame == MISSION_FRAME and item.x == 0.0 and item.y == 0.0:
                return None
            raise self.error(item, f"{frame_name(item.frame)} is not supported for "
                             f"{command_name(item.command)} (use frame 0, 3, 5 or 6)")
        if not (math.isfinite(item.x) and math.isfinite(item.y)):
            raise self.error(item, f"latitude/longitude must be finite, got {item.x}, "
                             f"{item.y}")
        if item.x == 0.0 and item.y == 0.0:
            return None
        if abs(item.x) > 90 or abs(item.y) > 180:
            raise self.error(item, f"latitude/longitude out of range: {item.x}, {item.y}")
        cached = self.projected.get(id(item))
        if cached is not None:
            distance, north, east = cached
        else:
            distance = ground_distance_m(item.x, item.y, self.home)
            north, east, _ = geodetic_to_ned(item.x, item.y, self.home.alt_m, self.home)
        if distance > MAX_DISTANCE_FROM_HOME_M:
            raise self.error(item, f"{distance / 1000:.0f} km from home (limit "
                             f"{MAX_DISTANCE_FROM_HOME_M / 1000:.0f} km)")
        return float(north), float(east)

    def position(self, item: MissionItem) -> tuple[PositionNed, bool]:
        """The item's position and whether it is implicit (0,0 and/or altitude 0)."""
        horizontal = self.horizontal(item)
        up = self.height_above_home(item)
        implicit = horizontal is None or item.z == 0.0
        north, east = horizontal if horizontal is not None else (
            self.current.north_m, self.current.east_m)
        down = self.current.down_m if item.z == 0.0 else -up
        return PositionNed(north, east, down), implicit

    # -- parameters ------------------------------------------------------------------
    def seconds(self, item: MissionItem, value: float, what: str) -> float:
        if math.isnan(value):
            return 0.0
        return R.hold(value, self.source, f"item {item.seq} {what}")

    def yaw(self, item: MissionItem, value: float) -> float | None:
        if math.isnan(value) or value == 0.0:  # 0 is what ArduPilot tools write for unset
            return None
        if value not in R.YAW_DEG:
            raise self.error(item, f"yaw must be within {R.YAW_DEG}, got {value:g}")
        return value % 360.0

    def acceptance_radius(self, item: MissionItem) -> float | None:
        value = item.param2
        if math.isnan(value) or value == 0.0:   # not given
            return None
        if value not in R.ACCEPTANCE_RADIUS_M:
            raise self.error(item, f"acceptance radius (param2) must be within "
                             f"{R.ACCEPTANCE_RADIUS_M} (0 or NaN: not given), got {value:g}")
        return value

    # -- waypoints -------------------------------------------------------------------
    def add(self, item: MissionItem, position: PositionNed, implicit: bool, *,
            hold_s: float = 0.0, yaw_deg: float | None = None,
            acceptance_radius_m: float | None = None, stop: bool = False,
            note_merge: bool = True) -> None:
        last = self.waypoints[-1]
        gap = math.dist(position.as_tuple(), last.position.as_tuple())
        if gap <= SAME_POINT_M and last.source_seq is None:
            # the synthesised take-off point: this waypoint is it
            self.waypoints[-1] = Waypoint(last.position, speed_m_s=None, hold_s=hold_s,
                                          yaw_deg=yaw_deg,
                                          acceptance_radius_m=acceptance_radius_m,
                                          source_seq=item.seq)
            return
        if gap <= SAME_POINT_M:
            at_takeoff = last.source_seq == self.takeoff_seq
            if not (implicit or hold_s > 0 or at_takeoff):
                raise self.error(item, f"same position as the previous waypoint "
                                 f"(item {last.source_seq}): duplicate consecutive waypoint")
            self.waypoints[-1] = replace(
                last, hold_s=last.hold_s + hold_s,
                yaw_deg=yaw_deg if yaw_deg is not None else last.yaw_deg,
                speed_m_s=0.0 if stop else last.speed_m_s)
            if hold_s == 0 and yaw_deg is None and note_merge:
                self.keep(item, f"no movement (already at the position of item "
                          f"{last.source_seq}): merged into it")
            return
        speed = 0.0 if stop else self.speed_m_s
        self.waypoints.append(Waypoint(position, speed_m_s=speed, hold_s=hold_s,
                                       yaw_deg=yaw_deg,
                                       acceptance_radius_m=acceptance_radius_m,
                                       source_seq=item.seq))

    def takeoff(self, item: MissionItem) -> None:
        up = self.height_above_home(item)
        if up < MIN_TAKEOFF_ALT_M:
            where = (f"{item.z:g} m AMSL is {self.home.alt_m - item.z:.0f} m below home "
                     f"({self.home.alt_m:g} m AMSL)" if item.frame in AMSL_FRAMES and
                     up < 0 else f"{up:g} m above home")
            raise self.error(item, f"take-off altitude {where}; it must be at least "
                             f"{MIN_TAKEOFF_ALT_M:g} m above home")
        horizontal = self.horizontal(item)
        yaw = self.yaw(item, item.param4)
        self.takeoff_seq = item.seq
        self.waypoints.append(Waypoint(PositionNed(0.0, 0.0, -up), yaw_deg=yaw,
                                       source_seq=item.seq))
        if horizontal is not None and math.hypot(*horizontal) > TAKEOFF_POSITION_TOLERANCE_M:
            self.waypoints.append(Waypoint(PositionNed(horizontal[0], horizontal[1], -up),
                                           speed_m_s=self.speed_m_s, source_seq=item.seq))

    def first_waypoint(self, item: MissionItem) -> None:
        """No NAV_TAKEOFF: synthesise the take-off point at this waypoint's altitude."""
        self.horizontal(item)  # validates the position
        up = self.height_above_home(item)
        if up < MIN_TAKEOFF_ALT_M:
            raise self.error(item, f"first waypoint at {up:g} m above home: without a "
                             f"NAV_TAKEOFF it sets the take-off altitude, which must be at "
                             f"least {MIN_TAKEOFF_ALT_M:g} m")
        self.waypoints.append(Waypoint(PositionNed(0.0, 0.0, -up), source_seq=None))

    # -- items -----------------------------------------------------------------------
    def item(self, item: MissionItem) -> None:
        rule = rule_for(item.command)
        if self.ended_by is not None:
            self.keep(item, f"after {command_name(self.ended_by.command)} (item "
                      f"{self.ended_by.seq}), which ends the flown path")
            return
        if rule.support is Support.REFUSE:
            raise self.error(item, f"{command_name(item.command)} cannot be flown: "
                             f"{rule.note}")
        if rule.support is Support.KEEP:
            self.keep(item, rule.note)
            return
        cmd = item.command
        if cmd == C.DO_CHANGE_SPEED:
            return self.change_speed(item)
        if not self.waypoints:
            if cmd == C.NAV_TAKEOFF:
                return self.takeoff(item)
            if cmd in (C.NAV_WAYPOINT, C.NAV_SPLINE_WAYPOINT, C.NAV_LOITER_TIME,
                       C.NAV_LOITER_TO_ALT, C.NAV_LOITER_UNLIM):
                self.first_waypoint(item)
            else:
                return self.keep(item, "before the take-off: not part of the trajectory")
        elif cmd == C.NAV_TAKEOFF:
            raise self.error(item, "NAV_TAKEOFF (22) after the mission has started")
        if cmd in (C.NAV_WAYPOINT, C.NAV_SPLINE_WAYPOINT):
            position, implicit = self.position(item)
            self.add(item, position, implicit, hold_s=self.seconds(item, item.param1, "hold"),
                     yaw_deg=self.yaw(item, item.param4),
                     acceptance_radius_m=self.acceptance_radius(item))
        elif cmd == C.NAV_LOITER_TIME:
            position, implicit = self.position(item)
            self.add(item, position, implicit,  # param4 is the exit track, not a yaw
                     hold_s=self.seconds(item, item.param1, "loiter time"))
        elif cmd == C.NAV_DELAY:
            if item.param1 == -1:
                raise self.error(item, "NAV_DELAY (93) until a time of day cannot be planned")
            self.add(item, self.current, True, hold_s=self.seconds(item, item.param1, "delay"))
        elif cmd == C.NAV_LOITER_TO_ALT:
            position, implicit = self.position(item)
            self.add(item, position, implicit, stop=True)
            self.keep(item, rule.note)
        elif cmd == C.NAV_LOITER_UNLIM:
            position, implicit = self.position(item)
            self.add(item, position, True, note_merge=False)
            self.keep(item, rule.note)
            self.finish(item, EndAction.HOLD)
        elif cmd == C.NAV_LAND:
            horizontal = self.horizontal(item)
            if horizontal is not None:
                target = PositionNed(horizontal[0], horizontal[1], self.current.down_m)
                self.add(item, target, True, note_merge=False)
            self.finish(item, EndAction.LAND)
        elif cmd == C.NAV_RETURN_TO_LAUNCH:
            self.finish(item, EndAction.RTL)

    def items(self, items: Sequence[MissionItem]) -> None:
        """`item` for each of `items`, in order; runs of plain waypoints at once."""
        index = 0
        while index < len(items):
            added, run = self.plain_waypoints(items, index)   # a run at once, or nothing
            if added:
                index += added
                continue
            end = index + max(1, run)   # a refused run: item by item (item names the problem)
            for item in items[index:end]:
                self.item(item)
            index = end

    def plain_waypoints(self, items: Sequence[MissionItem], start: int) -> tuple[int, int]:
        """Add the run of plain waypoints that starts at `items[start]` in one pass over
        arrays: (how many were added, the run's length); (0, length) when the run is
        shorter than `_PLAIN_RUN` or refused. Plain: once the mission has started and
        before it ends, a NAV_WAYPOINT or NAV_SPLINE_WAYPOINT in a global frame whose
        altitude is known, with a projected position (`project_items`) and an altitude
        other than 0. The run is added exactly as `item` would add each of them when every
        value is within its range and every waypoint is clear of the one before (more than
        2 cm: none merged); otherwise nothing is added, and the run is left to `item`,
        which names the problem."""
        if not self.waypoints or self.ended_by is not None:
            return 0, 0
        frames = _PLAIN_FRAMES if self.home_alt_known else RELATIVE_FRAMES
        projected, stop = self.projected, start
        while stop < len(items):
            item = items[stop]
            if not (item.command in _PLAIN_COMMANDS and item.frame in frames
                    and id(item) in projected and math.isfinite(item.z) and item.z != 0.0):
                break
            stop += 1
        run = items[start:stop]
        if len(run) < _PLAIN_RUN:
            return 0, len(run)
        distance, north, east = np.array([projected[id(i)] for i in run]).T
        z, hold, radius, yaw = np.array([(i.z, i.param1, i.param2, i.param4)
                                         for i in run], dtype=np.float64).T
        amsl = np.array([i.frame in AMSL_FRAMES for i in run], dtype=bool)
        up = np.where(amsl, z - self.home.alt_m, z)
        hold = np.where(np.isnan(hold), 0.0, hold)
        given_yaw = ~(np.isnan(yaw) | (yaw == 0.0))
        given_radius = ~(np.isnan(radius) | (radius == 0.0))
        points = np.stack([north, east, -up], axis=1)
        gaps = np.linalg.norm(np.diff(np.vstack([self.current.as_tuple(), points]), axis=0),
                              axis=1)
        if not ((distance <= MAX_DISTANCE_FROM_HOME_M).all()
                and (np.abs(up) <= MAX_HEIGHT_ABOVE_HOME_M).all()
                and ((hold == 0.0) | ((hold >= R.MIN_HOLD_S) & (hold <= R.HOLD_S.high))).all()
                and ((np.abs(yaw) <= R.YAW_DEG.high) | ~given_yaw).all()
                and (((radius > 0) & (radius <= R.ACCEPTANCE_RADIUS_M.high))
                     | ~given_radius).all()
                and (gaps > 2 * SAME_POINT_M).all()):
            return 0, len(run)
        yaws = [None if w != w else w  # NaN: not given
                for w in np.where(given_yaw, yaw % 360.0, np.nan).tolist()]
        radii = [None if r != r else r for r in np.where(given_radius, radius, np.nan).tolist()]
        # Waypoint's field order: position, speed, hold, yaw, acceptance radius, source_seq,
        # corridor_m, corridor_vertical_m
        self.waypoints.extend(many(Waypoint, zip(
            many(PositionNed, points.tolist()), repeat(self.speed_m_s), hold.tolist(), yaws,
            radii, [i.seq for i in run], repeat(None), repeat(None))))
        return len(run), len(run)

    def change_speed(self, item: MissionItem) -> None:
        speed, kind = item.param2, item.param1
        if not math.isfinite(speed) or kind not in (0.0, 1.0) or speed <= 0:
            return self.keep(item, "no horizontal speed given (param1 type "
                             f"{kind:g}, param2 {speed:g}): no change")
        limit = self.limits.horizontal_speed_m_s
        cap = SPEED_CAP_FRACTION * limit
        if speed > cap:
            self.keep(item, f"approximated: {speed:g} m/s capped at {cap:g} m/s, "
                      f"{SPEED_CAP_FRACTION:.0%} of the horizontal speed limit {limit:g} m/s")
        self.speed_m_s = min(speed, cap)

    def finish(self, item: MissionItem, action: EndAction) -> None:
        self.end_action = action
        self.ended_by = item


def project_items(items: Sequence[MissionItem], home: GeodeticPoint
                  ) -> dict[int, tuple[float, float, float]]:
    """(ground distance, north, east) of every item whose position is on the globe (global
    frame, finite, not 0/0, latitude/longitude in range), keyed by id(item): the projection
    `_Builder.horizontal` would do item by item, in one pass over arrays."""
    chosen = [item for item in items if item.frame in GLOBAL_FRAMES
              and math.isfinite(item.x) and math.isfinite(item.y)
              and not (item.x == 0.0 and item.y == 0.0)
              and abs(item.x) <= 90 and abs(item.y) <= 180]
    if not chosen:
        return {}
    lat = np.array([item.x for item in chosen], dtype=np.float64)
    lon = np.array([item.y for item in chosen], dtype=np.float64)
    distance = np.atleast_1d(ground_distance_m(lat, lon, home))
    north, east, _ = geodetic_to_ned(lat, lon, home.alt_m, home)
    return {id(item): values for item, values in zip(
        chosen, zip(distance.tolist(), np.atleast_1d(north).tolist(),
                    np.atleast_1d(east).tolist()))}


def build_mission(source: str | Path, home: GeodeticPoint, items: Sequence[MissionItem], *,
                  home_alt_known: bool = True, limits: Limits | None = None,
                  weights: Weights | None = None, name: str = "mission",
                  stream_rate_hz: float = 50.0, fence: Sequence[MissionItem] = (),
                  rally: Sequence[MissionItem] = (),
                  autopilot: int | None = None) -> Mission:
    """Apply the shared semantics to `items` (mission type 0, in order) around `home`."""
    validate_home(source, home)
    builder = _Builder(source, home, home_alt_known, limits or Limits(),
                       projected=project_items(items, home))
    builder.items(items)
    if not builder.waypoints:
        found = ", ".join(sorted({command_name(i.command) for i in items})) or "no items"
        raise InputError(source, f"no waypoints to fly ({found})", item="mission")
    waypoints = builder.waypoints
    # The trajectory ends at rest and a hold is a stop: no fixed speed there.
    waypoints = [replace(w, speed_m_s=0.0) if w.hold_s > 0 and w.speed_m_s else w
                 for w in waypoints]
    waypoints[-1] = replace(waypoints[-1], speed_m_s=None)
    waypoints[0] = replace(waypoints[0], speed_m_s=None)
    return Mission(home=home, waypoints=tuple(waypoints), limits=builder.limits,
                   weights=weights or Weights(), stream_rate_hz=stream_rate_hz,
                   end_action=builder.end_action, name=name,
                   source_path=Path(source), items=tuple(items),
                   not_flown=tuple(builder.not_flown), fence=tuple(fence),
                   rally=tuple(rally), autopilot=autopilot)

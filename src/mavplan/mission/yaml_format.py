"""The native mission format (YAML, ``.yaml``/``.yml``).

```yaml
name: campus-loop          # optional; default: the file name without extension
home:                      # required: where the vehicle starts, WGS-84
  lat_deg: 47.397742
  lon_deg: 8.545594
  alt_m: 488.0             # metres above mean sea level (AMSL)
frame: local               # optional: local (default) or global
takeoff_alt_m: 10          # optional: take-off height above home (default: the first
                           #   waypoint's height)
waypoints:                 # required, at least one
  - {north_m: 0, east_m: 0, alt_m: 10}                # frame local: metres from home
  - {north_m: 40, east_m: 25, down_m: -15, speed_m_s: 3}
  - north_m: 60
    east_m: -10
    alt_m: 15
    hold_s: 5              # optional: stop and wait (s, >= 0)
    yaw_deg: 90            # optional: heading, 0 = north, clockwise (default: along path)
    acceptance_radius_m: 1 # optional: kept for upload (> 0)
    corridor_m: 3          # optional: corridor half-width (m) of the leg arriving here
    corridor_vertical_m: 2 # optional: its half-height (m)
# frame global instead: - {lat_deg: 47.3981, lon_deg: 8.5461, alt_m: 20}  (alt_m above home)
limits:                    # optional, each key optional (defaults shown)
  horizontal_speed_m_s: 8.0
  vertical_speed_m_s: 2.0
  horizontal_acceleration_m_s2: 4.0   # further capped at g*tan(tilt_max_deg)
  vertical_acceleration_m_s2: 3.0
  tilt_max_deg: 30.0
weights: {c1: 10.0, c2: 100.0, c3: 1.0}   # optional: the optimal law's weights
stream_rate_hz: 50.0       # optional: setpoint rate when flying
end: hold                  # optional: hold (default) | land | rtl
corridor_m: 10             # optional: every leg's corridor half-width, m (default 10)
corridor_vertical_m: 5     # optional: every leg's corridor half-height, m (default 5)
fence:                     # optional: where the plan may go (mavplan.mission.airspace)
  max_alt_m: 120           # optional: ceiling, metres above home (not uploaded)
  margin_m: 1.0            # optional: clearance kept from every fence (default 1)
  circles:                 # optional; center [lat, lon] degrees, radius metres
    - {center: [47.3972, 8.5472], radius_m: 25, inclusion: false, name: tower}
  polygons:                # optional; points [[lat, lon], ...], open (no repeated first)
    - {points: [[47.3968, 8.5448], [47.3968, 8.5485], [47.3995, 8.5485],
                [47.3995, 8.5448]], inclusion: true, name: field}
```

Rules:

- Every key is checked; an unknown key is an error naming it (with the closest known key),
  so a typo is never ignored. Every number has a range (`mavplan.mission.ranges`, e.g.
  limits within [0.1, 100], ``stream_rate_hz`` within (2, 500] Hz, ``hold_s`` at most a
  day); numbers must be finite (``.nan``/``.inf`` are errors).
- The file is read strictly (`mavplan.mission.yaml_strict`): anchors, aliases, duplicate
  keys and a second document are errors; at most 100 000 waypoints, 64 MiB.
- ``frame: local``: each waypoint has ``north_m``, ``east_m`` and exactly one of ``alt_m``
  (height above home, up positive) or ``down_m`` (NED, down positive).
  ``frame: global``: ``lat_deg``, ``lon_deg`` and ``alt_m`` (height above home).
- ``speed_m_s`` fixes the speed through the waypoint (0 = stop; at most
  ``limits.horizontal_speed_m_s``); it is ignored at the first and last waypoint, where
  the trajectory is at rest.
- The take-off point (``Mission.waypoints[0]``) is directly above home: a first waypoint
  at north = east = 0 (within 1 cm) is it; otherwise one is added at ``takeoff_alt_m`` or
  the first waypoint's height. It must be at least 1 m above home.
- Two consecutive waypoints at the same point are an error, unless the second has
  ``hold_s`` > 0 (it is then merged into the first: the holds add up).
- Waypoints must lie within 100 km of home and within +-10 km of its altitude.
- ``Mission.items`` holds MAVLink items for upload, derived from the waypoints: a
  NAV_TAKEOFF, one NAV_WAYPOINT (frame 3) per waypoint (a DO_CHANGE_SPEED before each one
  with ``speed_m_s`` > 0), then NAV_LAND or NAV_RETURN_TO_LAUNCH for ``end: land|rtl``.
- ``fence``: each circle and polygon needs ``inclusion`` (true: stay inside, false: stay
  outside); ``name`` (optional, unique) names it in messages ("fence circle 'tower'",
  otherwise "fence circle 0"). The shapes become FENCE items for upload exactly as a
  .plan's geoFence does (`qgc_plan.geofence_items`) and ``Mission.airspace`` is read back
  from those items; the rules (at least 3 distinct vertices, no crossing edges, home
  inside every inclusion fence and outside every exclusion fence...) are
  `mavplan.mission.airspace`'s.
- Corridors: a waypoint's ``corridor_m`` / ``corridor_vertical_m`` apply to the leg
  arriving at it (on the first waypoint: the leg from the take-off point, if any);
  otherwise the mission-wide values. All corridors are finite and > 0.
"""

from __future__ import annotations

import math
from dataclasses import replace
from itertools import repeat
from pathlib import Path
from typing import Any

import numpy as np

from mavplan.errors import InputError
from mavplan.mission.yaml_strict import DocumentReader
from mavplan.mission import commands as C
from mavplan.mission.airspace import (DEFAULT_CORRIDOR_M, DEFAULT_CORRIDOR_VERTICAL_M,
                                      DEFAULT_FENCE_MARGIN_M, Airspace, check_corridor,
                                      polygon_problem, radius_problem)
from mavplan.mission import ranges as R
from mavplan.mission.build import (MAX_DISTANCE_FROM_HOME_M, MAX_HEIGHT_ABOVE_HOME_M,
                                   MIN_TAKEOFF_ALT_M, SAME_POINT_M, validate_home)
from mavplan.mission.fences import airspace_from_fence
from mavplan.mission.geodesy import geodetic_to_ned, ground_distance_m, ned_to_geodetic
from mavplan.mission.model import (EndAction, GeodeticPoint, Limits, Mission, MissionItem,
                                   PositionNed, Waypoint, Weights, many)
from mavplan.mission.qgc_plan import geofence_items

TOP_KEYS = {"name", "home", "frame", "takeoff_alt_m", "waypoints", "limits", "weights",
            "stream_rate_hz", "end", "fence", "corridor_m", "corridor_vertical_m"}
HOME_KEYS = {"lat_deg", "lon_deg", "alt_m"}
OPTIONAL_WAYPOINT_KEYS = {"speed_m_s", "hold_s", "yaw_deg", "acceptance_radius_m",
                          "corridor_m", "corridor_vertical_m"}
FENCE_KEYS = {"max_alt_m", "margin_m", "circles", "polygons"}
CIRCLE_KEYS = {"center", "radius_m", "inclusion", "name"}
POLYGON_KEYS = {"points", "inclusion", "name"}
LOCAL_KEYS = {"north_m", "east_m", "alt_m", "down_m"}
GLOBAL_KEYS = {"lat_deg", "lon_deg", "alt_m"}
LIMIT_KEYS = {"horizontal_speed_m_s", "vertical_speed_m_s", "horizontal_acceleration_m_s2",
              "vertical_acceleration_m_s2", "tilt_max_deg"}
WEIGHT_KEYS = {"c1", "c2", "c3"}


def _looks_like_exponent(text: str) -> bool:
    """'1e-3', '1.0e3': numbers to Python, strings to YAML 1.1 (which wants 1.0e-3, 1.0e+3)."""
    try:
        return "e" in text.lower() and math.isfinite(float(text))
    except ValueError:
        return False


class _Reader(DocumentReader):

    def number(self, value: Any, where: str, *, low: float | None = None,
               positive: bool = False, allowed: R.Range = R.ANY_FINITE) -> float:
        if isinstance(value, str) and _looks_like_exponent(value):
            raise self.fail(where, f"expected a number, got the string {value!r} (YAML 1.1 "
                            "reads an exponent as a number only with a dot and a sign, e.g. "
                            "1.0e-3 or 1.0e+3)")
        number = R.number(value, allowed, self.source, where)
        if positive and number <= 0:
            raise self.fail(where, f"must be > 0, got {number:g}")
        if low is not None and number < low:
            raise self.fail(where, f"must be >= {low:g}, got {number:g}")
        return number

    def position(self, raw: dict[str, Any], where: str, frame: str,
                 home: GeodeticPoint) -> PositionNed:
        if frame == "local":
            keys = self.mapping(raw, where, LOCAL_KEYS | OPTIONAL_WAYPOINT_KEYS,
                                {"north_m", "east_m"})
            if ("alt_m" in keys) == ("down_m" in keys):
                raise self.fail(where, "give exactly one of 'alt_m' (up) or 'down_m'")
            north = self.number(keys["north_m"], f"{where}.north_m",
                                allowed=R.OFFSET_FROM_HOME_M)
            east = self.number(keys["east_m"], f"{where}.east_m", allowed=R.OFFSET_FROM_HOME_M)
            down = (self.number(keys["down_m"], f"{where}.down_m",
                                allowed=R.HEIGHT_ABOVE_HOME_M) if "down_m" in keys
                    else -self.number(keys["alt_m"], f"{where}.alt_m",
                                      allowed=R.HEIGHT_ABOVE_HOME_M))
        else:
            keys = self.mapping(raw, where, GLOBAL_KEYS | OPTIONAL_WAYPOINT_KEYS,
                                GLOBAL_KEYS)
            lat = self.number(keys["lat_deg"], f"{where}.lat_deg", allowed=R.LAT_DEG)
            lon = self.number(keys["lon_deg"], f"{where}.lon_deg", allowed=R.LON_DEG)
            up = self.number(keys["alt_m"], f"{where}.alt_m", allowed=R.HEIGHT_ABOVE_HOME_M)
            north, east, _ = geodetic_to_ned(lat, lon, home.alt_m, home)
            down = -up
        distance = (math.hypot(north, east) if frame == "local"
                    else ground_distance_m(lat, lon, home))  # an antipode has n = e = 0
        if distance > MAX_DISTANCE_FROM_HOME_M:
            raise self.fail(where, f"{distance / 1000:.0f} km from home (limit "
                            f"{MAX_DISTANCE_FROM_HOME_M / 1000:.0f} km)")
        if abs(down) > MAX_HEIGHT_ABOVE_HOME_M:
            raise self.fail(where, f"{-down:.0f} m from the home altitude (limit "
                            f"+-{MAX_HEIGHT_ABOVE_HOME_M:.0f} m)")
        return PositionNed(float(north), float(east), float(down))

    def waypoint(self, raw: Any, where: str, frame: str, home: GeodeticPoint,
                 source_seq: int | None = None) -> Waypoint:
        if not isinstance(raw, dict):
            raise self.fail(where, f"expected a mapping, got {type(raw).__name__}")
        position = self.position(raw, where, frame, home)
        get = raw.get
        speed = (self.number(get("speed_m_s"), f"{where}.speed_m_s",
                             allowed=R.WAYPOINT_SPEED_M_S) if "speed_m_s" in raw else None)
        hold = R.hold(get("hold_s"), self.source, f"{where}.hold_s") if "hold_s" in raw else 0.0
        yaw = (self.number(get("yaw_deg"), f"{where}.yaw_deg", allowed=R.YAW_DEG) % 360.0
               if "yaw_deg" in raw else None)
        radius = (self.number(get("acceptance_radius_m"), f"{where}.acceptance_radius_m",
                              allowed=R.ACCEPTANCE_RADIUS_M)
                  if "acceptance_radius_m" in raw else None)
        corridor, vertical = (self.corridor(raw, key, f"{where}.{key}", None)
                              for key in ("corridor_m", "corridor_vertical_m"))
        return Waypoint(position, speed_m_s=speed, hold_s=hold, yaw_deg=yaw,
                        acceptance_radius_m=radius, corridor_m=corridor,
                        corridor_vertical_m=vertical, source_seq=source_seq)

    def corridor(self, raw: dict[str, Any], key: str, where: str,
                 default: float | None) -> float | None:
        if key not in raw:
            return default
        return check_corridor(self.source, self.number(raw[key], where, allowed=R.CORRIDOR_M),
                              where)

    def latlon(self, value: Any, where: str) -> list[float]:
        if not isinstance(value, list) or len(value) != 2:
            raise self.fail(where, f"expected [lat, lon] in degrees, got {value!r:.60}")
        return [self.number(value[0], f"{where} latitude", allowed=R.LAT_DEG),
                self.number(value[1], f"{where} longitude", allowed=R.LON_DEG)]

    def shape(self, raw: Any, where: str, kind: str, index: int, allowed: set[str],
              required: set[str], names: set[str]) -> tuple[dict[str, Any], bool, str]:
        """A fence shape's mapping, its inclusion flag and label."""
        keys = self.mapping(raw, where, allowed, required)
        inclusion = keys["inclusion"]
        if not isinstance(inclusion, bool):
            raise self.fail(f"{where}.inclusion", f"must be true (stay inside) or false "
                            f"(stay outside), got {inclusion!r}")
        if "name" not in keys:
            return keys, inclusion, f"fence {kind} {index}"
        name = keys["name"]
        if not isinstance(name, str) or not name.strip():
            raise self.fail(f"{where}.name", f"must be a non-empty string, got {name!r}")
        if name in names:
            raise self.fail(f"{where}.name", f"'{name}' names another fence too")
        names.add(name)
        return keys, inclusion, f"fence {kind} '{name}'"

    def fence(self, raw: Any, home: GeodeticPoint) -> tuple[list[MissionItem], Airspace]:
        """FENCE items (the .plan reader's conversion) and the Airspace of ``fence:``."""
        if raw is None:
            return [], Airspace()
        keys = self.mapping(raw, "fence", FENCE_KEYS)
        names: set[str] = set()
        polygons, polygon_labels = [], []
        for index, entry in enumerate(self.entries(keys, "polygons")):
            where = f"fence.polygons[{index}]"
            shape, inclusion, label = self.shape(entry, where, "polygon", index,
                                                 POLYGON_KEYS, {"points", "inclusion"}, names)
            points = shape["points"]
            if not isinstance(points, list):
                raise self.fail(f"{where}.points", "expected a list of [lat, lon]")
            if not points:
                raise self.fail(label, str(polygon_problem(())))
            polygons.append({"inclusion": inclusion, "version": 1, "polygon": [
                self.latlon(p, f"{where}.points[{k}]") for k, p in enumerate(points)]})
            polygon_labels.append(label)
        circles, circle_labels = [], []
        for index, entry in enumerate(self.entries(keys, "circles")):
            where = f"fence.circles[{index}]"
            shape, inclusion, label = self.shape(entry, where, "circle", index, CIRCLE_KEYS,
                                                 {"center", "radius_m", "inclusion"}, names)
            center = self.latlon(shape["center"], f"{where}.center")
            radius = self.number(shape["radius_m"], f"{where}.radius_m")
            circles.append({"circle": {"center": center, "radius": radius},
                            "inclusion": inclusion, "version": 1})
            circle_labels.append(label)
        ceiling = (self.number(keys["max_alt_m"], "fence.max_alt_m")
                   if "max_alt_m" in keys else None)
        margin = (self.number(keys["margin_m"], "fence.margin_m") if "margin_m" in keys
                  else DEFAULT_FENCE_MARGIN_M)
        for label, circle in zip(circle_labels, circles):
            # before the conversion, which would name the shape "geoFence circle N"
            problem = radius_problem(circle["circle"]["radius"])
            if problem:
                raise self.fail(label, problem)
        items = geofence_items(self.source, {"polygons": polygons, "circles": circles,
                                             "version": 2})
        airspace = airspace_from_fence(self.source, items, home,
                                       polygon_labels=polygon_labels,
                                       circle_labels=circle_labels, max_alt_m=ceiling,
                                       margin_m=margin, max_alt_item="fence.max_alt_m",
                                       margin_item="fence.margin_m")
        return items, airspace

    def entries(self, keys: dict[str, Any], name: str) -> list[Any]:
        value = keys.get(name, [])
        if not isinstance(value, list):
            raise self.fail(f"fence.{name}", f"must be a list, got {type(value).__name__}")
        return value

    def section(self, raw: Any, where: str, ranges: dict[str, R.Range]) -> dict[str, float]:
        if raw is None:
            return {}
        values = self.mapping(raw, where, set(ranges))
        return {k: self.number(v, f"{where}.{k}", allowed=ranges[k]) for k, v in values.items()}


_PLAIN_KEYS = {"local": ({"north_m", "east_m", "alt_m"}, {"north_m", "east_m", "down_m"}),
               "global": ({"lat_deg", "lon_deg", "alt_m"},) * 2}
# A gap this much above SAME_POINT_M is a gap whatever the rounding of its computation.
_CLEAR_GAP_M = 2 * SAME_POINT_M


def _plain_column(raws: list[dict[str, Any]], key: str, allowed: R.Range) -> np.ndarray | None:
    """`raw[key]` of every waypoint as floats, if each is a number (int or float, not bool)
    within `allowed`; None otherwise."""
    values = [raw[key] for raw in raws]
    if not all(type(v) is float or type(v) is int for v in values):
        return None
    try:
        column = np.array(values, dtype=np.float64)
    except OverflowError:   # an integer beyond any float
        return None
    if not ((column >= allowed.low) & (column <= allowed.high)).all():   # NaN fails too
        return None
    return column


def _plain_waypoints(raws: Any, frame: str, home: GeodeticPoint) -> list[Waypoint] | None:
    """The waypoints the waypoint-by-waypoint loop of `load_yaml_mission` gives, column by
    column, when every waypoint is plain: a mapping with the position keys only (local:
    north_m, east_m and alt_m or down_m; global: lat_deg, lon_deg, alt_m), every number
    within its range, within 100 km of home, and no two consecutive ones near the same
    point (those are merged or refused there). None otherwise, and that loop names the
    problem."""
    first_keys, second_keys = _PLAIN_KEYS[frame]
    for raw in raws:
        if type(raw) is not dict or (raw.keys() != first_keys and raw.keys() != second_keys):
            return None
    if frame == "local":
        north = _plain_column(raws, "north_m", R.OFFSET_FROM_HOME_M)
        east = _plain_column(raws, "east_m", R.OFFSET_FROM_HOME_M)
        up_raws = [raw for raw in raws if "alt_m" in raw]
        down_raws = [raw for raw in raws if "down_m" in raw]
        up = _plain_column(up_raws, "alt_m", R.HEIGHT_ABOVE_HOME_M)
        down_given = _plain_column(down_raws, "down_m", R.HEIGHT_ABOVE_HOME_M)
        if north is None or east is None or up is None or down_given is None:
            return None
        down = np.empty(len(raws))
        has_up = np.array(["alt_m" in raw for raw in raws], dtype=bool)
        down[has_up], down[~has_up] = -up, down_given
        distance = np.hypot(north, east)
    else:
        lat = _plain_column(raws, "lat_deg", R.LAT_DEG)
        lon = _plain_column(raws, "lon_deg", R.LON_DEG)
        up = _plain_column(raws, "alt_m", R.HEIGHT_ABOVE_HOME_M)
        if lat is None or lon is None or up is None:
            return None
        north, east, _ = (np.atleast_1d(v) for v in geodetic_to_ned(lat, lon, home.alt_m, home))
        distance = np.atleast_1d(ground_distance_m(lat, lon, home))
        down = -up
    if not (distance < MAX_DISTANCE_FROM_HOME_M * (1 - 1e-9)).all():   # clear of the limit
        return None
    points = np.stack([north, east, down], axis=1)
    if len(points) > 1 and not (np.linalg.norm(np.diff(points, axis=0), axis=1)
                                > _CLEAR_GAP_M).all():
        return None
    # Waypoint's field order: position, speed, hold, yaw, acceptance radius, source_seq,
    # corridor_m, corridor_vertical_m
    return many(Waypoint, zip(many(PositionNed, points.tolist()), repeat(None), repeat(0.0),
                              repeat(None), repeat(None), range(len(points)), repeat(None),
                              repeat(None)))


def _items(waypoints: list[Waypoint], home: GeodeticPoint, end: EndAction) -> list[MissionItem]:
    """MAVLink items for upload (frame 3, heights above home)."""
    items: list[MissionItem] = []

    def add(command: int, **fields: float) -> None:
        items.append(MissionItem(seq=len(items), frame=3, command=command, **fields))

    first = waypoints[0]
    add(C.NAV_TAKEOFF, param4=math.nan if first.yaw_deg is None else first.yaw_deg,
        x=home.lat_deg, y=home.lon_deg, z=-first.position.down_m)
    # one vectorised conversion: per waypoint it costs ~2 ms (100 000 waypoints: minutes)
    ned = np.array([w.position.as_tuple() for w in waypoints[1:]], dtype=float).reshape(-1, 3)
    lats, lons, alts = (np.atleast_1d(v).tolist()
                        for v in ned_to_geodetic(ned[:, 0], ned[:, 1], ned[:, 2], home))
    # MissionItem's fields in order: seq, frame, command, param1..4, x, y, z, autocontinue,
    # current, mission_type (`model.many`: this runs for every waypoint)
    rows: list[tuple] = []
    home_alt, nan = home.alt_m, math.nan
    for waypoint, lat, lon, alt in zip(waypoints[1:], lats, lons, alts):
        if waypoint.speed_m_s:
            rows.append((len(items) + len(rows), 3, C.DO_CHANGE_SPEED, 1.0,
                         waypoint.speed_m_s, -1.0, 0.0, 0.0, 0.0, 0.0, 1, 0, 0))
        yaw = waypoint.yaw_deg
        rows.append((len(items) + len(rows), 3, C.NAV_WAYPOINT, waypoint.hold_s,
                     waypoint.acceptance_radius_m or 0.0, 0.0, nan if yaw is None else yaw,
                     lat, lon, alt - home_alt, 1, 0, 0))
    items.extend(many(MissionItem, rows))
    if end is EndAction.LAND:
        add(C.NAV_LAND)
    elif end is EndAction.RTL:
        add(C.NAV_RETURN_TO_LAUNCH)
    return items


def load_yaml_mission(path: str | Path, text: str | None = None) -> Mission:
    """Read a native YAML mission (format in the module docstring)."""
    from mavplan.mission.yaml_strict import parse_yaml

    source = Path(path)
    if text is None:
        from mavplan.mission.loader import read_mission_text
        text = read_mission_text(source)
    root = parse_yaml(source, text)
    r = _Reader(source)
    if root is None:
        raise InputError(source, "empty mission", item="file")
    root = r.mapping(root, "mission", TOP_KEYS, {"home", "waypoints"})
    home_raw = r.mapping(root["home"], "home", HOME_KEYS, HOME_KEYS)
    home = GeodeticPoint(*(r.number(home_raw[k], f"home.{k}", allowed=allowed)
                           for k, allowed in (("lat_deg", R.LAT_DEG), ("lon_deg", R.LON_DEG),
                                              ("alt_m", R.HOME_ALT_AMSL_M))))
    validate_home(source, home)
    frame = root.get("frame", "local")
    if frame not in ("local", "global"):
        raise r.fail("frame", f"must be 'local' or 'global', got {frame!r}")
    raw_waypoints = root["waypoints"]
    if not isinstance(raw_waypoints, list) or not raw_waypoints:
        raise r.fail("waypoints", "must be a non-empty list")
    plain = _plain_waypoints(raw_waypoints, frame, home)
    waypoints: list[Waypoint] = plain if plain is not None else []
    for index, raw in enumerate(raw_waypoints if plain is None else ()):
        where = f"waypoints[{index}]"
        waypoint = r.waypoint(raw, where, frame, home, source_seq=index)
        if waypoints and math.dist(waypoint.position.as_tuple(),
                                   waypoints[-1].position.as_tuple()) <= SAME_POINT_M:
            if waypoint.hold_s <= 0:
                raise r.fail(where, f"same position as waypoints[{index - 1}]: duplicate "
                             "consecutive waypoint (give hold_s to wait there)")
            last = waypoints[-1]
            waypoints[-1] = replace(last, speed_m_s=0.0, hold_s=last.hold_s + waypoint.hold_s,
                                    yaw_deg=waypoint.yaw_deg if waypoint.yaw_deg is not None
                                    else last.yaw_deg)
            continue
        waypoints.append(waypoint)
    first = waypoints[0]
    takeoff_up = (r.number(root["takeoff_alt_m"], "takeoff_alt_m",
                           allowed=R.HEIGHT_ABOVE_HOME_M)
                  if "takeoff_alt_m" in root else -first.position.down_m)
    if takeoff_up < MIN_TAKEOFF_ALT_M:
        raise r.fail("takeoff_alt_m" if "takeoff_alt_m" in root else "waypoints[0]",
                     f"take-off height {takeoff_up:g} m above home; it must be at least "
                     f"{MIN_TAKEOFF_ALT_M:g} m")
    takeoff = PositionNed(0.0, 0.0, -takeoff_up)
    if math.dist(takeoff.as_tuple(), first.position.as_tuple()) <= SAME_POINT_M:
        waypoints[0] = replace(first, position=takeoff, speed_m_s=None)
    else:
        waypoints.insert(0, Waypoint(takeoff))
    waypoints[-1] = replace(waypoints[-1], speed_m_s=None)  # the trajectory ends at rest
    end_raw = root.get("end", "hold")
    try:
        end = EndAction(end_raw)
    except ValueError:
        raise r.fail("end", f"must be hold, land or rtl, got {end_raw!r}") from None
    limits = Limits(**r.section(root.get("limits"), "limits", R.LIMIT_RANGES))
    for waypoint in waypoints:
        if waypoint.speed_m_s is not None and waypoint.speed_m_s > limits.horizontal_speed_m_s:
            raise r.fail(f"waypoints[{waypoint.source_seq}].speed_m_s",
                         f"{waypoint.speed_m_s:g} m/s is above the horizontal speed limit "
                         f"{limits.horizontal_speed_m_s:g} m/s")
    weights = Weights(**r.section(root.get("weights"), "weights", R.WEIGHT_RANGES))
    rate = (r.number(root["stream_rate_hz"], "stream_rate_hz", allowed=R.STREAM_RATE_HZ)
            if "stream_rate_hz" in root else 50.0)
    name = R.check_name(root.get("name", source.stem[:R.MAX_NAME_CHARACTERS] or "mission"),
                        source, "name")
    corridor = r.corridor(root, "corridor_m", "corridor_m", DEFAULT_CORRIDOR_M)
    vertical = r.corridor(root, "corridor_vertical_m", "corridor_vertical_m",
                          DEFAULT_CORRIDOR_VERTICAL_M)
    fence, airspace = r.fence(root.get("fence"), home)
    return Mission(home=home, waypoints=tuple(waypoints), limits=limits, weights=weights,
                   stream_rate_hz=rate, end_action=end, name=name, source_path=source,
                   items=tuple(_items(waypoints, home, end)), autopilot=None,
                   fence=tuple(fence), airspace=airspace, corridor_m=corridor,
                   corridor_vertical_m=vertical)

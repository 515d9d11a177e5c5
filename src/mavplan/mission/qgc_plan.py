"""QGroundControl .plan files (JSON), read and written the way MAVSDK's MissionRaw does.

Reading:

- Version checks as MAVSDK's importer: top-level ``version`` 1 and ``fileType`` "Plan";
  ``mission`` must be present with ``version`` 2; ``geoFence`` and ``rallyPoints`` may be
  absent (MAVSDK refuses that; an absent section is simply empty here); ``rallyPoints``
  must be ``version`` 2 and ``geoFence`` version 2 or 1 (below).
- ``plannedHomePosition`` [lat, lon, alt AMSL] is ``Mission.home`` (required). A null
  altitude (QGC writes one when it had no elevation data) is kept as 0 m AMSL and makes
  AMSL-frame items (0, 5) an error, since their height above home is unknown; a home at
  lat = lon = 0 takes the first positioned item's latitude/longitude.
- SimpleItems: ``command``, ``frame``, ``params`` (7 values: p1..p4, lat, lon, alt;
  null = NaN as in MAVSDK, except a null latitude/longitude, which is 0 as on the wire),
  ``autoContinue``. ``Mission.items`` is the flattened list in order, numbered from 1 as
  QGroundControl shows them (its sequence numbers: 0 is the planned home, a complex item's
  generated items take consecutive numbers), so an error's "item 6" is the item QGC shows
  as 6; upload renumbers for the wire. Shared semantics: `mavplan.mission.build`.
- ComplexItems: "survey" (version 5, like MAVSDK) and "CorridorScan" are flattened into
  their pre-computed ``TransectStyleComplexItem.Items``. Other types (StructureScan,
  landing patterns) are refused naming the item: QGC computes their path only when it
  uploads, so the file holds no waypoints to fly.
- ``hoverSpeed`` (the multicopter speed QGC plans with) caps the horizontal speed limit:
  ``min(default limit, hoverSpeed)`` for multirotor ``vehicleType``s (2, 3, 4, 13-15).
  ``cruiseSpeed`` is the fixed-wing speed and is not used (mavplan plans multicopters).
- Geofence -> FENCE items (mission type 1) as MAVSDK converts them: each polygon vertex a
  NAV_FENCE_POLYGON_VERTEX_INCLUSION (5001) / _EXCLUSION (5002) item with param1 = vertex
  count (polygons without "inclusion" are inclusion), each circle a
  NAV_FENCE_CIRCLE_INCLUSION (5003) / _EXCLUSION (5004) with param1 = radius m; frame
  GLOBAL (0). Rally points -> NAV_RALLY_POINT (5100) items, frame GLOBAL_RELATIVE_ALT (3),
  mission type 2. Fence items: polygons first, then circles; fence and rally items are
  each numbered from 0 with the first marked current, as MAVSDK does.
- geoFence version 2 (QGC since 3.4): ``polygons`` [{polygon: [[lat, lon], ...],
  inclusion, version}] and ``circles`` [{circle: {center: [lat, lon], radius}, inclusion,
  version}]. Version 1 (QGC 3.2/3.3, GeoFenceController saving ``_mapPolygon``): one
  ``polygon`` [[lat, lon], ...], an inclusion (keep-in) fence, empty when there is none;
  the circle radius was then a vehicle parameter, not in the file. ``breachReturn`` (both
  versions) is the autopilot's return point, not a shape, and is not used.
- ``Mission.airspace`` is built from the FENCE items (`mavplan.mission.fences`): the same
  shapes in local metres, named "geoFence polygon N" / "geoFence circle N". A polygon with
  no vertices is an error (it would vanish from the upload). Upstream QGC stores no
  ceiling in a .plan (PX4 GF_MAX_VER_DIST / ArduPilot FENCE_ALT_MAX are parameters); a
  polygon ``maxAltitude`` (written by the aviant-tech QGC fork; 0 = none) on an inclusion
  polygon is read as metres above home, the lowest one the ceiling (on an exclusion
  polygon the whole column is excluded anyway).
- Survey / CorridorScan: the legs between two waypoints of the same complex item get
  ``corridor_m`` = half the transect spacing, ``TransectStyleComplexItem.CameraCalc.
  AdjustedFootprintSide`` (what QGC lays the transects out with). The leg into the first
  one keeps the mission's corridor. Without a spacing of at least 0.5 m (below that QGC
  flies a single transect) the legs keep the mission's corridor.
- Every value is checked against its range (`mavplan.mission.ranges`), items against
  MISSION_ITEM_INT: ``command`` and ``frame`` are JSON integers (a whole-valued number
  such as 16.0 is read as 16, as QGC's ``QJsonValue::toInt`` does; ``true``, 16.5, "16"
  and 1e30 are refused), ``autoContinue`` is true/false (or 0/1), params are numbers or
  null within float32; ``hoverSpeed`` within [0.1, 100] m/s; ``vehicleType`` and
  ``firmwareType`` integers 0-255. At most 64 MiB, 4 million JSON values and 100 000
  items per file.

Writing (`write_qgc_plan`): a v1 plan (mission v2, geoFence v2, rallyPoints v2) of
SimpleItems, NaN written as null; fence items grouped back into polygons and circles;
``firmwareType`` and ``vehicleType`` as given (`download`: what the vehicle's HEARTBEAT
says), ``hoverSpeed`` the mission's horizontal speed limit (by default the one a file
without hoverSpeed is planned with, so the .plan and the WPL file of the same items compile
to the same plan).
Values a vehicle supplies are not trusted: a fence or rally item that makes no polygon,
circle or point on the globe is left out, and `unwritable_items` names each one. Atomic.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from itertools import chain, repeat
from pathlib import Path
from typing import Any

import numpy as np

from mavplan.errors import InputError
from mavplan.fileio import parse_json, write_atomic
from mavplan.mission import commands as C
from mavplan.mission.airspace import polygon_problem
from mavplan.mission import ranges as R
from mavplan.mission.build import build_mission
from mavplan.mission.fences import airspace_from_fence
from mavplan.mission.model import (GeodeticPoint, Limits, Mission, MissionItem, Waypoint,
                                   many)

FLATTENED_COMPLEX_TYPES = {"survey": 5, "CorridorScan": None}  # type -> required version
MIN_TRANSECT_SPACING_M = 0.5  # QGC TransectStyleComplexItem: below it, a single transect
_MULTIROTOR_VEHICLE_TYPES = {2, 3, 4, 13, 14, 15}
FIRST_ITEM_NUMBER = 1  # QGC's sequence number of the first mission item (0 is the home)


_PARAM_NAMES = ("param1", "param2", "param3", "param4", "latitude", "longitude", "altitude")


def _param(source: Path, value: Any, where: str) -> float:
    """A params entry: null is NaN (as MAVSDK reads it), else a float32 number."""
    if value is None:
        return math.nan
    return R.number(value, R.FLOAT32, source, where, nan=True, infinite=True)


def _flag(source: Path, value: Any, where: str) -> int:
    """autoContinue: true/false as QGC writes it (0/1 accepted too)."""
    if isinstance(value, bool):
        return int(value)
    return R.integer(value, R.FLAG, source, where)


def _plain_simple_item(raw: Any, seq: int) -> MissionItem | None:
    """The item `_simple_item` gives, in plain comparisons (it runs for every item), when
    every field is the usual kind: None otherwise, and `_simple_item` names the problem."""
    if type(raw) is not dict:
        return None
    command, frame = raw.get("command"), raw.get("frame")
    params, auto = raw.get("params"), raw.get("autoContinue")
    if not (type(command) is int and type(frame) is int and type(params) is list
            and len(params) == 7):
        return None
    if type(auto) is bool:
        auto = int(auto)
    elif not (type(auto) is int and 0 <= auto <= 1):
        return None
    values = []
    for v in params:
        if v is None:
            values.append(math.nan)
        elif type(v) is float and (abs(v) < R.FLOAT32_OVERFLOW or not math.isfinite(v)):
            values.append(v)
        elif type(v) is int and abs(v) < R.FLOAT32_OVERFLOW:
            values.append(float(v))
        else:
            return None
    p1, p2, p3, p4, x, y, z = values
    # MAVSDK sends a null latitude/longitude as 0 (MISSION_ITEM_INT has no NaN)
    item = MissionItem(seq=seq, frame=frame, command=command, param1=p1, param2=p2,
                       param3=p3, param4=p4, x=0.0 if math.isnan(x) else x,
                       y=0.0 if math.isnan(y) else y, z=z, autocontinue=auto)
    return item if R.item_fits(item) else None


def _simple_item(source: Path, raw: Any, seq: int) -> MissionItem:
    plain = _plain_simple_item(raw, seq)
    return plain if plain is not None else _checked_simple_item(source, raw, seq)


def _checked_simple_item(source: Path, raw: Any, seq: int) -> MissionItem:
    """A SimpleItem checked field by field: InputError names the first problem."""
    where = f"item {seq}"
    if not isinstance(raw, dict):
        raise InputError(source, f"not a JSON object: {raw!r:.60}", item=where)
    missing = [k for k in ("command", "frame", "params", "autoContinue") if k not in raw]
    if missing:
        raise InputError(source, f"SimpleItem lacks {', '.join(missing)}", item=where)
    params = raw["params"]
    if not isinstance(params, list) or len(params) != 7:
        raise InputError(source, "params must be a list of 7 values", item=where)
    command = R.integer(raw["command"], R.COMMAND, source, f"{where} command")
    frame = R.integer(raw["frame"], R.Range(0, 255), source, f"{where} frame")
    p1, p2, p3, p4, x, y, z = (_param(source, v, f"{where} {name}")
                               for v, name in zip(params, _PARAM_NAMES))
    # MAVSDK sends a null latitude/longitude as 0 (MISSION_ITEM_INT has no NaN)
    x, y = (0.0 if math.isnan(v) else v for v in (x, y))
    item = MissionItem(seq=seq, frame=frame, command=command, param1=p1, param2=p2,
                       param3=p3, param4=p4, x=x, y=y, z=z,
                       autocontinue=_flag(source, raw["autoContinue"], f"{where} autoContinue"))
    return R.check_item(item, source, where)


_NUMBER_TYPES = {float, int, type(None)}


def _plain_simple_items(raws: list[Any], first_seq: int) -> list[MissionItem] | None:
    """The items `_plain_simple_item` gives for a list of SimpleItems numbered from
    `first_seq`, column by column: None unless every one is plain there (then the
    item-by-item reader names the problem)."""
    for raw in raws:
        if type(raw) is not dict or raw.get("type") != "SimpleItem":
            return None
    command = [raw.get("command") for raw in raws]
    frame = [raw.get("frame") for raw in raws]
    auto = [raw.get("autoContinue") for raw in raws]
    params = [raw.get("params") for raw in raws]
    if not (set(map(type, command)) == {int} and set(map(type, frame)) == {int}
            and set(map(type, params)) == {list} and set(map(len, params)) == {7}
            and set(map(type, auto)) <= {bool, int}):
        return None
    flat = list(chain.from_iterable(params))
    if not set(map(type, flat)) <= _NUMBER_TYPES:   # bool, strings, lists: not plain
        return None
    try:
        values = np.array([math.nan if v is None else v for v in flat],
                          dtype=np.float64).reshape(-1, 7)
    except OverflowError:   # an integer beyond any float
        return None
    values[:, 4:6][np.isnan(values[:, 4:6])] = 0.0   # MAVSDK's null latitude/longitude
    auto = [int(a) for a in auto]
    seq = list(range(first_seq, first_seq + len(raws)))
    p1, p2, p3, p4, x, y, z = values.T.tolist()
    # every field against MISSION_ITEM_INT (an integer's magnitude too: ints are never inf)
    if not R.items_fit(seq, command, frame, auto, [0] * len(raws), (p1, p2, p3, p4, z), x, y):
        return None
    return many(MissionItem, zip(seq, frame, command, p1, p2, p3, p4, x, y, z, auto,
                                 repeat(0), repeat(0)))   # MissionItem's field order


def _mission_items(source: Path, raw_items: Any) -> list[MissionItem]:
    if not isinstance(raw_items, list):
        raise InputError(source, "mission.items must be a list", item="mission")
    R.check_count(len(raw_items), "mission items", source, "mission")
    plain = _plain_simple_items(raw_items, FIRST_ITEM_NUMBER) if raw_items else None
    if plain is not None:   # the usual file: SimpleItems only, each plain
        return plain
    items: list[MissionItem] = []
    for index, raw in enumerate(raw_items):
        kind = raw.get("type") if isinstance(raw, dict) else None
        seq = FIRST_ITEM_NUMBER + len(items)
        if kind == "SimpleItem":
            items.append(_simple_item(source, raw, seq))
        elif kind == "ComplexItem":
            items.extend(_complex_items(source, raw, index, seq))
            R.check_count(len(items), "mission items", source, f"item {seq}")
        else:
            raise InputError(source, f"unknown item type {kind!r:.60}", item=f"item {seq}")
    return items


def _complex_items(source: Path, raw: dict, index: int, seq: int) -> list[MissionItem]:
    kind = raw.get("complexItemType")
    where = f"item {seq}"
    if not isinstance(kind, str) or kind not in FLATTENED_COMPLEX_TYPES:
        raise InputError(source, f"ComplexItem {kind!r} (mission.items[{index}]) cannot be "
                         "flown: QGC computes its path only at upload, the file holds no "
                         f"waypoints (supported: {', '.join(FLATTENED_COMPLEX_TYPES)})",
                         item=where)
    version = FLATTENED_COMPLEX_TYPES[kind]
    if version is not None and raw.get("version") != version:
        raise InputError(source, f"ComplexItem {kind} version {raw.get('version')!r} not "
                         f"supported (expected {version})", item=where)
    transect = raw.get("TransectStyleComplexItem")
    sub = transect.get("Items") if isinstance(transect, dict) else None
    if not isinstance(sub, list) or not sub:
        raise InputError(source, f"ComplexItem {kind} has no TransectStyleComplexItem.Items",
                         item=where)
    R.check_count(seq + len(sub), "mission items", source, where)
    return [_simple_item(source, s, seq + i) for i, s in enumerate(sub)]


def _check_version(source: Path, section: Any, name: str, expected: int) -> None:
    version = section.get("version") if isinstance(section, dict) else None
    if version != expected or isinstance(version, bool):
        raise InputError(source, f"{name} version {version!r:.40} not supported (expected "
                         f"{expected})", item=name)


def _list(source: Path, value: Any, where: str) -> list:
    if not isinstance(value, list):
        raise InputError(source, f"expected a list, got {type(value).__name__}", item=where)
    return value


def _dict(source: Path, value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise InputError(source, f"expected an object, got {type(value).__name__}",
                         item=where)
    return value


def _latlon(source: Path, point: Any, where: str, size: int = 2) -> list[float]:
    """[lat, lon] (size 2) or [lat, lon, height above home] (size 3), each checked against
    its range (`mavplan.mission.ranges`)."""
    if not isinstance(point, list) or len(point) < size:
        raise InputError(source, f"expected [lat, lon{', alt' * (size == 3)}], got "
                         f"{point!r:.60}", item=where)
    ranges = (R.LAT_DEG, R.LON_DEG, R.HEIGHT_ABOVE_HOME_M)[:size]
    return [R.number(v, allowed, source, f"{where} {name}")
            for v, allowed, name in zip(point, ranges, ("latitude", "longitude", "altitude"))]


def _fence_items(source: Path, fence: dict) -> list[MissionItem]:
    items: list[MissionItem] = []
    for p_index, polygon in enumerate(_list(source, fence.get("polygons", []),
                                            "geoFence polygons")):
        where = f"geoFence polygon {p_index}"
        polygon = _dict(source, polygon, where)
        inclusion = polygon.get("inclusion", True) is not False
        vertices = _list(source, polygon.get("polygon", []), where)
        R.check_count(len(items) + len(vertices), "fence items", source, where)
        command = (C.NAV_FENCE_POLYGON_VERTEX_INCLUSION if inclusion
                   else C.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
        for vertex in vertices:
            lat, lon = _latlon(source, vertex, where)
            items.append(MissionItem(seq=len(items), frame=0, command=command,
                                     param1=float(len(vertices)), x=lat, y=lon,
                                     mission_type=1))
    for c_index, circle in enumerate(_list(source, fence.get("circles", []),
                                           "geoFence circles")):
        where = f"geoFence circle {c_index}"
        circle = _dict(source, circle, where)
        body = _dict(source, circle.get("circle"), where)
        lat, lon = _latlon(source, body.get("center"), where)
        radius = R.number(body.get("radius"), R.FENCE_RADIUS_M, source, f"{where} radius")
        command = (C.NAV_FENCE_CIRCLE_INCLUSION if circle.get("inclusion")
                   else C.NAV_FENCE_CIRCLE_EXCLUSION)
        items.append(MissionItem(seq=len(items), frame=0, command=command,
                                 param1=float(radius), x=lat, y=lon, mission_type=1))
    return [replace(items[0], current=1)] + items[1:] if items else items


def geofence_items(source: str | Path, geofence: dict) -> list[MissionItem]:
    """FENCE items of a geoFence section in the version-2 layout: the conversion the
    .plan reader uses (the YAML reader builds this layout from its ``fence:`` section)."""
    return _fence_items(Path(source), geofence)


def _geofence_v2(source: Path, fence: Any) -> dict:
    """The geoFence section in the version-2 layout (a version-1 one converted)."""
    version = fence.get("version") if isinstance(fence, dict) else None
    if version == 2:
        return fence
    if version == 1:
        polygon = _list(source, fence.get("polygon", []), "geoFence polygon")
        polygons = [{"inclusion": True, "polygon": polygon, "version": 1}] if polygon else []
        return {"circles": [], "polygons": polygons, "version": 2}
    raise InputError(source, f"geoFence version {version!r} not supported (expected 2, "
                     "or QGC's older 1)", item="geoFence")


def _fence_ceiling(source: Path, fence: dict) -> float | None:
    """What the FENCE items cannot carry, checked: a polygon without vertices, and the
    ceiling (lowest positive ``maxAltitude`` of an inclusion polygon). Call after
    `_fence_items` has checked the structure."""
    ceiling: float | None = None
    for index, polygon in enumerate(fence.get("polygons", [])):
        where = f"geoFence polygon {index}"
        if not polygon.get("polygon"):
            raise InputError(source, str(polygon_problem(())), item=where)
        value = polygon.get("maxAltitude", 0)
        if (isinstance(value, bool) or not isinstance(value, (int, float))
                or not math.isfinite(value) or value < 0):
            raise InputError(source, f"maxAltitude must be a number of metres >= 0 (0: no "
                             f"ceiling), got {value!r}", item=where)
        if value > 0 and polygon.get("inclusion", True) is not False:
            ceiling = float(value) if ceiling is None else min(ceiling, float(value))
    return ceiling


def _rally_items(source: Path, rally: dict) -> list[MissionItem]:
    items = []
    points = _list(source, rally.get("points", []), "rallyPoints")
    R.check_count(len(points), "rally points", source, "rallyPoints")
    for index, point in enumerate(points):
        lat, lon, alt = _latlon(source, point, f"rally point {index}", size=3)
        items.append(MissionItem(seq=index, frame=3, command=C.NAV_RALLY_POINT, x=lat,
                                 y=lon, z=alt, mission_type=2, current=int(index == 0)))
    return items


@dataclass(frozen=True)
class PlanContents:
    """What a .plan holds, before the mission semantics are applied."""

    home: GeodeticPoint
    home_alt_known: bool
    items: tuple[MissionItem, ...]
    fence: tuple[MissionItem, ...]
    rally: tuple[MissionItem, ...]
    limits: Limits
    autopilot: int | None
    fence_max_alt_m: float | None = None
    survey_corridors: tuple[tuple[int, int, float], ...] = ()  # (first seq, end seq, m)
    home_complete: bool = True   # plannedHomePosition gave a position and an altitude


@dataclass(frozen=True)
class PlanFence:
    """The geofence and rally points of a .plan (its mission is not read)."""

    fence: tuple[MissionItem, ...]
    rally: tuple[MissionItem, ...]
    max_alt_m: float | None


def _plan_root(source: Path, text: str | None) -> dict:
    """The top-level JSON object of a .plan, its file type and version checked."""
    if text is None:
        from mavplan.mission.loader import read_mission_text
        text = read_mission_text(source)
    root = parse_json(source, text, R.MAX_JSON_VALUES["mission"], "mission file")
    if not isinstance(root, dict) or root.get("fileType") != "Plan":
        raise InputError(source, "not a QGroundControl plan (fileType is not 'Plan')",
                         item="file")
    _check_version(source, root, "plan", 1)
    return root


def _plan_fence(source: Path, root: dict) -> PlanFence:
    fence = _geofence_v2(source, root.get("geoFence", {"version": 2}))
    rally = root.get("rallyPoints", {"version": 2})
    _check_version(source, rally, "rallyPoints", 2)
    items = tuple(_fence_items(source, fence))
    return PlanFence(items, tuple(_rally_items(source, rally)), _fence_ceiling(source, fence))


def read_plan_fence(path: str | Path, text: str | None = None) -> PlanFence:
    """The geoFence (version 1 or 2) and rallyPoints of a .plan file; it need not have a
    mission. Raises InputError."""
    source = Path(path)
    return _plan_fence(source, _plan_root(source, text))


def read_qgc_plan(path: str | Path, text: str | None = None) -> PlanContents:
    """Parse and version-check a .plan file. Raises InputError."""
    source = Path(path)
    root = _plan_root(source, text)
    mission = root.get("mission")
    if mission is None:
        raise InputError(source, "no 'mission' section: nothing to fly", item="mission")
    _check_version(source, mission, "mission", 2)
    fence = _plan_fence(source, root)
    items = _mission_items(source, mission.get("items", []))
    raw_home = mission.get("plannedHomePosition")
    lat, lon = _latlon(source, raw_home, "plannedHomePosition")
    raw_alt = raw_home[2] if len(raw_home) > 2 else None
    # null (or NaN) is QGC's "no elevation data": the altitude is unknown
    home_alt_known = not (raw_alt is None or (isinstance(raw_alt, float) and math.isnan(raw_alt)))
    alt = (R.number(raw_alt, R.HOME_ALT_AMSL_M, source, "plannedHomePosition altitude")
           if home_alt_known else 0.0)
    home = GeodeticPoint(lat, lon, alt)
    if (lat, lon) == (0.0, 0.0):
        first = next((i for i in items if i.frame != 2 and (i.x, i.y) != (0.0, 0.0)), None)
        if first is not None:
            home = GeodeticPoint(first.x, first.y, alt)
    limits = Limits()
    hover = mission.get("hoverSpeed")
    vehicle = mission.get("vehicleType", 2)
    vehicle = 2 if vehicle is None else R.integer(vehicle, R.MAV_TYPE, source, "vehicleType")
    if hover is not None:
        hover = R.number(hover, R.SPEED_LIMIT_M_S, source, "hoverSpeed")
        if vehicle in _MULTIROTOR_VEHICLE_TYPES:
            limits = replace(limits, horizontal_speed_m_s=min(limits.horizontal_speed_m_s,
                                                               hover))
    firmware = mission.get("firmwareType")
    if firmware is not None:
        firmware = R.integer(firmware, R.MAV_AUTOPILOT, source, "firmwareType")
    return PlanContents(home, home_alt_known, tuple(items), fence.fence, fence.rally,
                        limits, firmware,
                        fence_max_alt_m=fence.max_alt_m,
                        survey_corridors=_survey_corridors(mission.get("items", [])),
                        home_complete=home_alt_known and (lat, lon) != (0.0, 0.0))


def _survey_corridors(raw_items: list) -> tuple[tuple[int, int, float], ...]:
    """(first seq, end seq, half the transect spacing m) of each flattened complex item
    with a spacing; numbered as `_mission_items` numbers them (call after it)."""
    corridors = []
    seq = FIRST_ITEM_NUMBER
    for raw in raw_items:
        if raw.get("type") != "ComplexItem":
            seq += 1
            continue
        transect = raw["TransectStyleComplexItem"]
        count = len(transect["Items"])
        camera = transect.get("CameraCalc")
        spacing = camera.get("AdjustedFootprintSide") if isinstance(camera, dict) else None
        if (isinstance(spacing, (int, float)) and not isinstance(spacing, bool)
                and math.isfinite(spacing) and spacing >= MIN_TRANSECT_SPACING_M):
            corridors.append((seq, seq + count, spacing / 2.0))
        seq += count
    return tuple(corridors)


def _with_survey_corridors(waypoints: tuple[Waypoint, ...],
                           corridors: tuple[tuple[int, int, float], ...]) -> tuple[Waypoint, ...]:
    """Waypoints whose arriving leg joins two waypoints of the same complex item get
    that item's corridor."""
    def survey(waypoint: Waypoint) -> int | None:
        seq = waypoint.source_seq
        return None if seq is None else next(
            (k for k, (first, end, _) in enumerate(corridors) if first <= seq < end), None)

    result = list(waypoints)
    for index in range(1, len(result)):
        here = survey(result[index])
        if here is not None and here == survey(result[index - 1]):
            result[index] = replace(result[index], corridor_m=corridors[here][2])
    return tuple(result)


def load_qgc_plan(path: str | Path, text: str | None = None,
                  home: GeodeticPoint | None = None) -> Mission:
    """Read a QGroundControl .plan file into a Mission (see the module docstring). `home`
    replaces a plannedHomePosition at 0, 0 or without an altitude (refused otherwise)."""
    source = Path(path)
    plan = read_qgc_plan(source, text)
    if home is not None:
        if plan.home_complete:
            raise InputError(source, f"the file has a home ({plan.home.lat_deg:g}, "
                             f"{plan.home.lon_deg:g}, {plan.home.alt_m:g} m): --home is for "
                             "files without one", item="--home")
        plan = replace(plan, home=home, home_alt_known=True)
    mission = build_mission(source, plan.home, plan.items, home_alt_known=plan.home_alt_known,
                            limits=plan.limits, name=source.stem, fence=plan.fence,
                            rally=plan.rally, autopilot=plan.autopilot)
    airspace = airspace_from_fence(source, mission.fence, mission.home,
                                   max_alt_m=plan.fence_max_alt_m,
                                   max_alt_item="geoFence maxAltitude")
    return replace(mission, airspace=airspace,
                   waypoints=_with_survey_corridors(mission.waypoints, plan.survey_corridors))


def _json_number(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


_CIRCLES = (C.NAV_FENCE_CIRCLE_INCLUSION, C.NAV_FENCE_CIRCLE_EXCLUSION)
_VERTICES = (C.NAV_FENCE_POLYGON_VERTEX_INCLUSION, C.NAV_FENCE_POLYGON_VERTEX_EXCLUSION)


def _on_globe(item: MissionItem) -> bool:
    return item.x in R.LAT_DEG and item.y in R.LON_DEG   # NaN is in no range


def _fence_groups(fence: Sequence[MissionItem]) -> tuple[list[dict], list[dict], list[str]]:
    """(polygons, circles, problems): the fence as QGC's geoFence lists, and one line for
    each item that cannot be written (a vehicle may store anything: NaN vertex counts,
    polygons cut short, radii that are not positive, positions off the globe)."""
    polygons: list[dict] = []
    circles: list[dict] = []
    problems: list[str] = []
    index = 0
    while index < len(fence):
        item = fence[index]
        where = f"fence item {item.seq}"
        index += 1
        if item.command in _CIRCLES:
            if not _on_globe(item) or item.param1 not in R.FENCE_RADIUS_M:
                problems.append(f"{where}: circle at {item.x}, {item.y} with radius "
                                f"{item.param1} m")
                continue
            circles.append({"circle": {"center": [item.x, item.y], "radius": item.param1},
                            "inclusion": item.command == C.NAV_FENCE_CIRCLE_INCLUSION,
                            "version": 1})
        elif item.command in _VERTICES:
            count = item.param1
            vertices = (fence[index - 1:index - 1 + int(count)]
                        if count in R.Range(3, len(fence) - index + 1) and float(count).is_integer()
                        else ())
            if not vertices or not all(v.command == item.command and v.param1 == count
                                       and _on_globe(v) for v in vertices):
                problems.append(f"{where}: polygon vertex (vertex count {count}) without "
                                "a complete polygon on the globe")
                continue
            polygons.append({"inclusion": item.command == C.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                             "polygon": [[v.x, v.y] for v in vertices], "version": 1})
            index += len(vertices) - 1
        else:
            problems.append(f"{where}: {C.command_name(item.command)} is not a fence item")
    return polygons, circles, problems


def _rally_points(rally: Sequence[MissionItem]) -> tuple[list[list[float]], list[str]]:
    points, problems = [], []
    for item in rally:
        if _on_globe(item) and math.isfinite(item.z):
            points.append([item.x, item.y, item.z])
        else:
            problems.append(f"rally item {item.seq}: position {item.x}, {item.y}, {item.z}")
    return points, problems


def unwritable_items(fence: Sequence[MissionItem] = (),
                     rally: Sequence[MissionItem] = ()) -> list[str]:
    """One line per fence or rally item that `format_qgc_plan` leaves out, and why."""
    return _fence_groups(fence)[2] + _rally_points(rally)[1]


def format_qgc_plan(home: GeodeticPoint, items: Iterable[MissionItem],
                    fence: Sequence[MissionItem] = (), rally: Sequence[MissionItem] = (), *,
                    autopilot: int = 0, vehicle_type: int = 2,
                    hover_speed_m_s: float | None = None,
                    cruise_speed_m_s: float = 15.0) -> str:
    """The .plan JSON text for a mission (items in order, no home item). Fence and rally
    items that cannot be written are left out (`unwritable_items` says which); NaN and
    infinite numbers are written as null.

    `autopilot` (MAV_AUTOPILOT) and `vehicle_type` (MAV_TYPE) are what the vehicle's
    HEARTBEAT says (firmwareType, vehicleType). `hover_speed_m_s` defaults to the horizontal
    speed limit a mission without one is planned with (`Limits`), so that reading the file
    back plans the mission at the same speeds as the QGC WPL file of the same items: the
    reader caps the speed limit at hoverSpeed. `cruise_speed_m_s` is QGC's fixed-wing
    default (not used for multicopters)."""
    if hover_speed_m_s is None:
        hover_speed_m_s = Limits().horizontal_speed_m_s
    simple = [{"autoContinue": bool(item.autocontinue), "command": int(item.command),
               "doJumpId": number, "frame": int(item.frame),
               "params": [_json_number(v) for v in (item.param1, item.param2, item.param3,
                                                    item.param4, item.x, item.y, item.z)],
               "type": "SimpleItem"}
              for number, item in enumerate(items, start=1)]
    polygons, circles, _ = _fence_groups(list(fence))
    plan = {
        "fileType": "Plan", "groundStation": "mavplan", "version": 1,
        "geoFence": {"circles": circles, "polygons": polygons, "version": 2},
        "mission": {"cruiseSpeed": cruise_speed_m_s, "firmwareType": autopilot,
                    "globalPlanAltitudeMode": 1, "hoverSpeed": hover_speed_m_s,
                    "items": simple,
                    "plannedHomePosition": [_json_number(v) for v in
                                            (home.lat_deg, home.lon_deg, home.alt_m)],
                    "vehicleType": int(vehicle_type), "version": 2},
        "rallyPoints": {"points": _rally_points(rally)[0], "version": 2},
    }
    return json.dumps(plan, indent=4, allow_nan=False) + "\n"


def write_qgc_plan(path: str | Path, home: GeodeticPoint, items: Iterable[MissionItem],
                   fence: Sequence[MissionItem] = (), rally: Sequence[MissionItem] = (),
                   **options: Any) -> Path:
    """Write a downloaded mission as a QGroundControl .plan (atomic). `items` exclude any
    home item; `options` are `format_qgc_plan`'s keyword options."""
    return write_atomic(path, format_qgc_plan(home, items, fence, rally, **options))

"""`load_mission(path, fence_path=None)`: pick the reader from the file's content, then its
extension; optionally add the geofence and rally points of a QGC .plan."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

from mavplan.errors import InputError
from mavplan.file_kinds import is_mission_kind, kind_of_text
from mavplan.fileio import read_input
from mavplan.mission.model import GeodeticPoint, Mission, MissionItem
from mavplan.mission.ranges import MAX_MISSION_FILE_BYTES


def load_mission(path: str | Path, fence_path: str | Path | None = None,
                 home: GeodeticPoint | None = None) -> Mission:
    """Read a mission file: native YAML, QGroundControl .plan or QGC WPL 110.

    The content decides first (a 'QGC WPL' header, a JSON object), then the extension.
    `fence_path`: a QGC .plan whose geoFence (and rallyPoints) the mission takes (WPL
    files have none); `add_plan_fence`. `home`: the home of a .plan or WPL file that gives
    none, or no altitude (`compile --home`); refused for a file with a complete home and
    for YAML, which always gives one. Raises InputError (one line: file, item, problem)
    for anything unreadable or unflyable.
    """
    mission = _read_mission(Path(path), home)
    return mission if fence_path is None else add_plan_fence(mission, fence_path)


def add_plan_fence(mission: Mission, fence_path: str | Path) -> Mission:
    """`mission` with the geoFence (version 1 or 2) and rally points of the QGC .plan
    `fence_path` (its mission section is not read), projected about the mission's home.

    Refused when both have a fence (the mission's fence or ceiling) or both have rally
    points: one fence per mission, never a silent replacement.
    """
    from mavplan.mission.fences import airspace_from_fence
    from mavplan.mission.qgc_plan import read_plan_fence

    source = Path(fence_path)
    plan = read_plan_fence(source, read_mission_text(source))
    where = mission.source_path or "the mission"
    if plan.fence and not mission.airspace.empty:
        raise InputError(source, f"{where} already has a geofence or ceiling: give the "
                         "fence in one place", item="geoFence")
    if plan.rally and mission.rally:
        raise InputError(source, f"{where} already has rally points: give them in one "
                         "place", item="rallyPoints")
    changes: dict = {"rally": mission.rally or plan.rally}
    if plan.fence:
        changes["fence"] = plan.fence
        changes["airspace"] = airspace_from_fence(
            source, plan.fence, mission.home, max_alt_m=plan.max_alt_m,
            margin_m=mission.airspace.margin_m, max_alt_item="geoFence maxAltitude")
    return replace(mission, **changes)


def read_mission_text(source: Path) -> str:
    """The text of a mission file: a regular file of at most MAX_MISSION_FILE_BYTES (64 MiB),
    UTF-8 (a byte-order mark is dropped), not blank. InputError otherwise."""
    raw = read_input(source, MAX_MISSION_FILE_BYTES, "mission file")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(source, f"not UTF-8 text (byte {exc.start})", item="file") from None
    if not text.strip():
        raise InputError(source, "empty file", item="file")
    return text


def _file_kind(source: Path, text: str) -> str:
    """"wpl", "plan" or "yaml" (mavplan.file_kinds decides; a compiled file is JSON, so
    the .plan reader reports it)."""
    kind = kind_of_text(source, text)
    return kind if is_mission_kind(kind) else "plan"


def _read_mission(source: Path, home: GeodeticPoint | None = None) -> Mission:
    from mavplan.mission.qgc_plan import load_qgc_plan
    from mavplan.mission.wpl import load_wpl
    from mavplan.mission.yaml_format import load_yaml_mission

    text = read_mission_text(source)
    kind = _file_kind(source, text)
    if kind == "wpl":
        return load_wpl(source, text, home=home)
    if kind == "plan":
        return load_qgc_plan(source, text, home=home)
    if home is not None:
        raise InputError(source, "a YAML mission gives its home in the file: no --home",
                         item="--home")
    return load_yaml_mission(source, text)


@dataclass(frozen=True)
class MissionFileItems:
    """A mission file's items as written (mission, fence, rally), for upload."""

    home: GeodeticPoint
    items: tuple[MissionItem, ...]
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()


def read_mission_items(path: str | Path) -> MissionFileItems:
    """The items of a .plan or WPL file as they are, for `upload` (as MAVProxy's `wp load`
    and QGC send them): parsed and structure-checked, not checked for flight, so a
    NAV_LOITER_TURNS or terrain-frame item is sent, not refused. A YAML mission's items
    are made from its waypoints (`load_mission`). Home: the file's (a WPL file without one:
    the first positioned item at 0 m AMSL, as `load_wpl`). Raises InputError."""
    from mavplan.mission.qgc_plan import read_qgc_plan
    from mavplan.mission.wpl import read_wpl_items
    from mavplan.mission.yaml_format import load_yaml_mission

    source = Path(path)
    text = read_mission_text(source)
    kind = _file_kind(source, text)
    if kind == "plan":
        plan = read_qgc_plan(source, text)
        return MissionFileItems(plan.home, plan.items, plan.fence, plan.rally)
    if kind == "yaml":
        mission = load_yaml_mission(source, text)
        return MissionFileItems(mission.home, mission.items, mission.fence, mission.rally)
    home_row, items = read_wpl_items(source, text)
    rows = ([home_row] if home_row is not None else []) + list(items)
    located = next((r for r in rows if (r.x, r.y) != (0.0, 0.0)
                    and math.isfinite(r.x) and math.isfinite(r.y)), None)
    if located is None:
        raise InputError(source, "no home position: the home row is all zero and no item "
                         "has a position", item="item 0")
    home = GeodeticPoint(located.x, located.y, located.z if located is home_row else 0.0)
    return MissionFileItems(home, tuple(items))

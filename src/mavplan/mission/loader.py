"""`load_mission(path, fence_path=None)`: pick the reader from the file's content, then its
extension; optionally add the geofence and rally points of a QGC .plan."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from mavplan.errors import InputError
from mavplan.fileio import read_input
from mavplan.mission.model import Mission
from mavplan.mission.ranges import MAX_MISSION_FILE_BYTES

YAML_SUFFIXES = {".yaml", ".yml"}
PLAN_SUFFIXES = {".plan", ".json"}
WPL_SUFFIXES = {".waypoints", ".txt", ".mission"}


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


def load_mission(path: str | Path, fence_path: str | Path | None = None) -> Mission:
    """Read a mission file: native YAML, QGroundControl .plan or QGC WPL 110.

    The content decides first (a 'QGC WPL' header, a JSON object), then the extension.
    `fence_path`: a QGC .plan whose geoFence (and rallyPoints) the mission takes (WPL
    files have none); `add_plan_fence`. Raises InputError (one line: file, item, problem)
    for anything unreadable or unflyable.
    """
    mission = _read_mission(Path(path))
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


def _read_mission(source: Path) -> Mission:
    from mavplan.mission.qgc_plan import load_qgc_plan
    from mavplan.mission.wpl import is_wpl, load_wpl
    from mavplan.mission.yaml_format import load_yaml_mission

    text = read_mission_text(source)
    suffix = source.suffix.lower()
    if is_wpl(text):
        return load_wpl(source, text)
    if text.lstrip().startswith("{") and suffix not in YAML_SUFFIXES:
        return load_qgc_plan(source, text)
    if suffix in YAML_SUFFIXES:
        return load_yaml_mission(source, text)
    if suffix in PLAN_SUFFIXES:
        return load_qgc_plan(source, text)
    if suffix in WPL_SUFFIXES:
        return load_wpl(source, text)
    raise InputError(source, f"unknown mission format (extension '{suffix}'; expected "
                     ".yaml, .plan or .waypoints/.txt)", item="file")

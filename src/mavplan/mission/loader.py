"""`load_mission(path)`: pick the reader from the file's content, then its extension."""

from __future__ import annotations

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


def load_mission(path: str | Path) -> Mission:
    """Read a mission file: native YAML, QGroundControl .plan or QGC WPL 110.

    The content decides first (a 'QGC WPL' header, a JSON object), then the extension.
    Raises InputError (one line: file, item, problem) for anything unreadable or unflyable.
    """
    from mavplan.mission.qgc_plan import load_qgc_plan
    from mavplan.mission.wpl import is_wpl, load_wpl
    from mavplan.mission.yaml_format import load_yaml_mission

    source = Path(path)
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

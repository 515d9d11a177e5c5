"""`load_mission(path)`: pick the reader from the file's content, then its extension."""

from __future__ import annotations

from pathlib import Path

from mavplan.errors import InputError
from mavplan.mission.model import Mission

YAML_SUFFIXES = {".yaml", ".yml"}
PLAN_SUFFIXES = {".plan", ".json"}
WPL_SUFFIXES = {".waypoints", ".txt", ".mission"}


def load_mission(path: str | Path) -> Mission:
    """Read a mission file: native YAML, QGroundControl .plan or QGC WPL 110.

    The content decides first (a 'QGC WPL' header, a JSON object), then the extension.
    Raises InputError (one line: file, item, problem) for anything unreadable or unflyable.
    """
    from mavplan.mission.qgc_plan import load_qgc_plan
    from mavplan.mission.wpl import is_wpl, load_wpl
    from mavplan.mission.yaml_format import load_yaml_mission

    source = Path(path)
    try:
        raw = source.read_bytes()
    except OSError as exc:
        raise InputError(source, f"cannot read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(source, f"not UTF-8 text (byte {exc.start})", item="file") from None
    if not text.strip():
        raise InputError(source, "empty file", item="file")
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

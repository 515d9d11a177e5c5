"""QGC WPL 110 waypoint files (.waypoints, .txt), as written by Mission Planner, MAVProxy,
QGroundControl and pymavlink's ``mavwp``.

Reading: the header line ``QGC WPL 110``, then one item per line with 12 fields
``seq current frame command p1 p2 p3 p4 x y z autocontinue`` (x/y = latitude/longitude
in degrees for global frames). Fields are split on any run of tabs or spaces (as
``mavwp`` does); CRLF or LF line ends, with or without a final newline; blank lines and
lines starting with ``#`` are skipped; a UTF-8 byte-order mark is ignored.

- Line 0 is the home row when its command is NAV_WAYPOINT (16) or 0 (Mission Planner): it
  becomes ``Mission.home`` and is not in ``Mission.items``. If line 0 is any other command
  (e.g. a NAV_TAKEOFF, as in MAVSDK's sample), the file has no home row: every line is an
  item and home is taken from the first item with a position.
- An all-zero home row (lat = lon = 0), or no home row at all: home is placed at the first
  positioned item's latitude/longitude at 0 m AMSL. Its altitude is then unknown, so items
  in the AMSL frames (0, 5) are refused (their height above home is unknown); frames 3/6
  are heights above home and fly as usual. A home row with a position but altitude 0 is
  used as given (Mission Planner writes 0 when it had no elevation).
- A home row whose latitude/longitude is NaN or infinite is refused (it is not "no home":
  only an all-zero row is).
- ``seq`` numbers are kept as written (they need not be contiguous: 0,1,2,4,12); error
  messages name items by them.
- Every field is checked against MISSION_ITEM_INT (`mavplan.mission.ranges.check_item`):
  integers where the wire has integers, float32 params, a known frame, autocontinue and
  current 0/1. At most 100 000 items and 64 MiB per file; a field of more than 1 000
  characters is refused.

Writing (`write_wpl`): mavwp's layout (header, tab-separated, home row 0 as a frame-0
NAV_WAYPOINT, items renumbered 1..N), with every number written at full double precision
so that reading the file back gives the same items. Atomic.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from itertools import repeat
from pathlib import Path

from mavplan.errors import InputError
from mavplan.fileio import write_atomic
from mavplan.mission import ranges as R
from mavplan.mission.build import build_mission
from mavplan.mission.model import GeodeticPoint, Mission, MissionItem, many

HEADER = "QGC WPL 110"
_HOME_COMMANDS = (16, 0)


def _parse_line(source: Path, line_no: int, line: str) -> MissionItem:
    fields = line.split()
    where = f"line {line_no}"
    if len(fields) != 12:
        raise InputError(source, f"expected 12 fields, found {len(fields)}", item=where)
    longest = max(fields, key=len)
    if len(longest) > R.MAX_NUMBER_CHARACTERS:
        raise InputError(source, f"a field of {R.thousands(len(longest))} characters (the "
                         f"limit is {R.thousands(R.MAX_NUMBER_CHARACTERS)})", item=where)
    try:
        seq, current, frame, command = (int(f) for f in fields[:4])
        autocontinue = int(fields[11])
    except ValueError:
        raise InputError(source, "seq, current, frame, command and autocontinue must be "
                         f"integers: {' '.join(fields[:4])} ... {fields[11]}",
                         item=where) from None
    R.integer(seq, R.SEQ, source, f"{where} seq")
    try:
        p1, p2, p3, p4, x, y, z = (float(f) for f in fields[4:11])
    except ValueError as exc:
        raise InputError(source, f"not a number: {exc}", item=f"item {seq}") from None
    item = MissionItem(seq=seq, frame=frame, command=command, param1=p1, param2=p2,
                       param3=p3, param4=p4, x=x, y=y, z=z, autocontinue=autocontinue,
                       current=current)
    return R.check_item(item, source, f"item {seq}")


_INT_COLUMNS = (0, 1, 2, 3, 11)
_FLOAT_COLUMNS = (4, 5, 6, 7, 8, 9, 10)


def _parse_lines_at_once(lines: list[str]) -> list[MissionItem] | None:
    """Every item line at once, column by column, when all are plain (12 fields, integers
    where the wire has them, every field fitting MISSION_ITEM_INT: `ranges.items_fit`):
    the items `_parse_line` would give, in a few passes over arrays. None otherwise (and
    for more than MAX_MISSION_ITEMS items), so the line-by-line reader names the problem."""
    if not lines or len(lines) > R.MAX_MISSION_ITEMS + 1:
        return None
    fields = [line.split() for line in lines]
    if any(len(f) != 12 for f in fields):
        return None
    # no line longer than the limit: no field is (the usual case, checked without a loop
    # over the fields)
    if max(map(len, lines)) > R.MAX_NUMBER_CHARACTERS and max(
            len(token) for line in fields for token in line) > R.MAX_NUMBER_CHARACTERS:
        return None
    columns = list(zip(*fields))
    try:
        ints = {k: list(map(int, columns[k])) for k in _INT_COLUMNS}
        floats = {k: list(map(float, columns[k])) for k in _FLOAT_COLUMNS}
    except ValueError:
        return None
    seq, current, frame, command, autocontinue = (ints[k] for k in _INT_COLUMNS)
    p1, p2, p3, p4, x, y, z = (floats[k] for k in _FLOAT_COLUMNS)
    if not R.items_fit(seq, command, frame, autocontinue, current, (p1, p2, p3, p4, z), x, y):
        return None
    return many(MissionItem, zip(seq, frame, command, p1, p2, p3, p4, x, y, z, autocontinue,
                                 current, repeat(0)))   # MissionItem's field order


def read_wpl_items(path: str | Path,
                   text: str | None = None) -> tuple[MissionItem | None, list[MissionItem]]:
    """Parse a WPL file into (home row or None, items). Raises InputError."""
    source = Path(path)
    if text is None:
        from mavplan.mission.loader import read_mission_text
        text = read_mission_text(source)
    lines = text.lstrip("\ufeff").splitlines()
    if not lines or not lines[0].strip():
        raise InputError(source, "empty file (expected the header 'QGC WPL 110')",
                         item="line 1")
    header = " ".join(lines[0].split())
    if header != HEADER:
        raise InputError(source, f"unsupported header '{header}' (expected '{HEADER}')",
                         item="line 1")
    kept = [(line_no, stripped) for line_no, line in enumerate(lines[1:], start=2)
            if (stripped := line.strip()) and not stripped.startswith("#")]
    rows = _parse_lines_at_once([line for _, line in kept])
    if rows is None:   # some line is not plain: line by line, naming the first problem
        rows = []
        for line_no, stripped in kept:
            if len(rows) > R.MAX_MISSION_ITEMS:   # the home row and MAX_MISSION_ITEMS items
                R.check_count(len(rows), "items", source, f"line {line_no}")
            rows.append(_parse_line(source, line_no, stripped))
    if not rows:
        raise InputError(source, "no items after the header", item="line 2")
    if rows[0].command in _HOME_COMMANDS and rows[0].seq == 0:
        return rows[0], rows[1:]
    return None, rows


def load_wpl(path: str | Path, text: str | None = None,
             home: GeodeticPoint | None = None) -> Mission:
    """Read a QGC WPL 110 file into a Mission (see the module docstring). `home` is the
    home of a file without a home row or with an all-zero one (refused otherwise)."""
    source = Path(path)
    home_row, items = read_wpl_items(source, text)
    home_known = (home_row is not None and math.isfinite(home_row.x)
                  and math.isfinite(home_row.y) and (home_row.x, home_row.y) != (0.0, 0.0))
    if home is not None:
        if home_known:
            raise InputError(source, f"the file has a home (row 0: {home_row.x:g}, "
                             f"{home_row.y:g}, {home_row.z:g} m): --home is for files "
                             "without one", item="--home")
        home_known = True
    elif home_known:
        home = GeodeticPoint(home_row.x, home_row.y, home_row.z)
    else:
        first = next((i for i in items if (i.x, i.y) != (0.0, 0.0)
                      and math.isfinite(i.x) and math.isfinite(i.y)), None)
        if first is None:
            raise InputError(source, "no home position: the home row is all zero and no "
                             "item has a position (give one with --home LAT,LON,ALT)",
                             item="item 0")
        home = GeodeticPoint(first.x, first.y, 0.0)
    return build_mission(source, home, items, home_alt_known=home_known, name=source.stem,
                         autopilot=None)


def _number(value: float) -> str:
    return repr(float(value)) if math.isfinite(value) else str(float(value))


def format_wpl(home: GeodeticPoint, items: Iterable[MissionItem]) -> str:
    """The WPL text for `home` (row 0) and `items` (rows 1..N)."""
    rows = [HEADER]
    home_row = MissionItem(seq=0, frame=0, command=16, x=home.lat_deg, y=home.lon_deg,
                           z=home.alt_m, current=0, autocontinue=1)
    for seq, item in enumerate([home_row, *items]):
        rows.append("\t".join([
            str(seq), str(int(item.current)), str(int(item.frame)), str(int(item.command)),
            *(_number(v) for v in (item.param1, item.param2, item.param3, item.param4,
                                   item.x, item.y, item.z)),
            str(int(item.autocontinue))]))
    return "\n".join(rows) + "\n"


def write_wpl(path: str | Path, home: GeodeticPoint, items: Iterable[MissionItem]) -> Path:
    """Write a downloaded mission as QGC WPL 110 (atomic). `items` exclude any home item:
    an ArduPilot download's item 0 is the home and should be passed as `home` instead."""
    return write_atomic(path, format_wpl(home, items))

"""The documented range of every number a mission file or plan file holds, and its checks.

Every reader (native YAML, QGC .plan, QGC WPL 110, the mavplan plan file) checks each field
against this table as it reads it, before any maths, so that hostile input (1e308, 1e-300,
400-digit integers, NaN in any spelling) is refused with one line naming the file, the item
and the problem (`InputError`). Python integers of any size are compared with the bounds
before they are converted to float, which would overflow.

Mission items are checked against the types of MAVLink ``MISSION_ITEM_INT``, so that an item
that loads can always be sent: command uint16, frame a known MAV_FRAME (uint8),
autocontinue/current 0 or 1, params and z float32 (NaN = unset, as QGC and MAVSDK use it),
x/y int32 after scaling (degrees·1e7 in global frames, metres·1e4 in local frames, the
plain value in MAV_FRAME_MISSION), and in global frames a latitude/longitude on the globe.

`range_table_markdown()` renders the table the README shows.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as _dialect

from mavplan.errors import InputError
from mavplan.mission.model import MissionItem

# ----------------------------------------------------------------------- size limits
MAX_MISSION_FILE_BYTES = 64 * 2**20      # YAML, .plan, WPL: ~13x a 100 000-waypoint WPL
MAX_PLAN_FILE_BYTES = 256 * 2**20        # plan files: ~2.7x a 100 000-waypoint plan (96 MB)
MAX_MISSION_ITEMS = 100_000              # waypoints or items of one type in one file
MAX_PLAN_SEGMENTS = 4 * MAX_MISSION_ITEMS + 8   # plan file: a hold adds a segment to a leg
MAX_YAML_NODES = 4_000_000               # scalars + lists + mappings in one YAML document
MAX_YAML_DEPTH = 64                      # nesting of YAML lists and mappings
MAX_JSON_VALUES = {"mission": 4_000_000, "plan": 16_000_000}   # .plan, plan file
MAX_NUMBER_CHARACTERS = 1_000            # a number literal (a double needs at most 24)
MAX_NAME_CHARACTERS = 200                # a mission name

FLOAT32_MAX = 3.4028234663852886e38
# The smallest magnitude that rounds to float32 infinity (FLT_MAX plus half its last step):
# what struct.pack("<f", x), and so the wire, refuses.
FLOAT32_OVERFLOW = 2**128 - 2**103
INT32_MAX = 2**31 - 1


@dataclass(frozen=True)
class Range:
    """An interval of allowed values; `low_open`/`high_open` exclude the bound itself."""

    low: float
    high: float
    unit: str = ""
    low_open: bool = False
    high_open: bool = False

    def __contains__(self, value: float | int) -> bool:
        # int and float compare exactly in Python, so a huge int never overflows here
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return bool(above and below)

    def __str__(self) -> str:
        text = (f"{'(' if self.low_open else '['}{_bound(self.low)}, {_bound(self.high)}"
                f"{')' if self.high_open else ']'}")
        return f"{text} {self.unit}".rstrip()


def thousands(count: int) -> str:
    """100000 -> '100 000' (how messages and the README write counts)."""
    return f"{count:,}".replace(",", " ")


def _bound(value: float) -> str:
    if float(value).is_integer() and abs(value) < 1e7:
        return thousands(int(value))
    return f"{value:g}"


# --------------------------------------------------------------------------- the table
ANY_FINITE = Range(-sys.float_info.max, sys.float_info.max)   # a field with no tighter range
LAT_DEG = Range(-90, 90, "deg")
LON_DEG = Range(-180, 180, "deg")
HOME_ALT_AMSL_M = Range(-500, 10_000, "m AMSL")   # the Dead Sea shore is at -430 m
HEIGHT_ABOVE_HOME_M = Range(-10_000, 10_000, "m")
OFFSET_FROM_HOME_M = Range(-100_000, 100_000, "m")  # north/east; the distance is checked too
TAKEOFF_ALT_M = Range(1, 10_000, "m")
SPEED_LIMIT_M_S = Range(0.1, 100, "m/s")
ACCELERATION_LIMIT_M_S2 = Range(0.1, 100, "m/s²")
TILT_LIMIT_DEG = Range(1, 89, "deg")
WAYPOINT_SPEED_M_S = Range(0, 100, "m/s")
HOLD_S = Range(0, 86_400, "s")                    # a day: the longest plan
# A shorter hold than this is under one setpoint period at the highest stream rate (2 ms)
# and under the time resolution of a plan a day long; such a hold is refused, not rounded.
MIN_HOLD_S = 0.001
YAW_DEG = Range(-360, 360, "deg")
ACCEPTANCE_RADIUS_M = Range(0, 1_000, "m", low_open=True)
FENCE_RADIUS_M = Range(0, 100_000, "m", low_open=True)
CORRIDOR_M = Range(0, 10_000, "m", low_open=True)  # a leg's corridor half-width/-height
# PX4 leaves offboard mode when setpoints arrive at 2 Hz or less; 500 Hz is far above what
# any autopilot's position controller uses and bounds a day's stream to 43 million setpoints.
STREAM_RATE_HZ = Range(2, 500, "Hz", low_open=True)
# Only the ratios c1/c3 and c2/c3 matter; within these spans they stay within 1e-12..1e12.
# c1 = 0 or c2 = 0 drops that terminal cost; plan files may also hold "inf" (a hard terminal
# constraint) for c1 and c2.
TERMINAL_WEIGHT = Range(0, 1e6)
ENERGY_WEIGHT = Range(1e-6, 1e6)

LIMIT_RANGES = {"horizontal_speed_m_s": SPEED_LIMIT_M_S, "vertical_speed_m_s": SPEED_LIMIT_M_S,
                "horizontal_acceleration_m_s2": ACCELERATION_LIMIT_M_S2,
                "vertical_acceleration_m_s2": ACCELERATION_LIMIT_M_S2,
                "tilt_max_deg": TILT_LIMIT_DEG}          # the fields of mission.model.Limits
WEIGHT_RANGES = {"c1": TERMINAL_WEIGHT, "c2": TERMINAL_WEIGHT, "c3": ENERGY_WEIGHT}

COMMAND = Range(0, 65_535)                        # uint16
SEQ = Range(0, MAX_MISSION_ITEMS)
FLAG = Range(0, 1)                                # autocontinue, current
MISSION_TYPE = Range(0, 2)                        # mission, fence, rally
MAV_TYPE = Range(0, 255)                          # uint8 (QGC vehicleType)
MAV_AUTOPILOT = Range(0, 255)                     # uint8 (QGC firmwareType)
FLOAT32 = Range(-FLOAT32_OVERFLOW, FLOAT32_OVERFLOW, low_open=True, high_open=True)
# params, z: what a float32 carries (NaN and +-inf also travel)
SOURCE_SEQ = Range(0, 2 * MAX_MISSION_ITEMS)
PLAN_TIME_S = Range(0, 86_400, "s")

KNOWN_FRAMES = frozenset(value for value, entry in _dialect.enums["MAV_FRAME"].items()
                         if not entry.name.endswith("ENUM_END"))
AMSL_FRAMES = frozenset({0, 5})          # GLOBAL, GLOBAL_INT: altitude above mean sea level
RELATIVE_FRAMES = frozenset({3, 6})      # GLOBAL_RELATIVE_ALT(_INT): altitude above home
TERRAIN_FRAMES = frozenset({10, 11})     # GLOBAL_TERRAIN_ALT(_INT): altitude above terrain
GLOBAL_FRAMES = AMSL_FRAMES | RELATIVE_FRAMES | TERRAIN_FRAMES
MISSION_FRAME = 2


def xy_wire_scale(frame: int) -> float:
    """MISSION_ITEM_INT x/y = round(value · scale): degrees·1e7 in global frames, the plain
    value in MAV_FRAME_MISSION, metres·1e4 in local frames."""
    if frame in GLOBAL_FRAMES:
        return 1e7
    if frame == MISSION_FRAME:
        return 1.0
    return 1e4


# -------------------------------------------------------------------------- checks
def _shown(value: float | int) -> str:
    if isinstance(value, int) and abs(value) >= 10**15:
        return f"a {len(str(abs(value)))}-digit integer"
    return f"{value:g}" if isinstance(value, float) else str(value)


def number(value: object, allowed: Range, source: str | Path | None, item: str | None, *,
           nan: bool = False, infinite: bool = False) -> float:
    """`value` as a float if it is a number (int or float, not bool) within `allowed`, else
    InputError naming `source` and `item`. `nan`/`infinite`: those values are allowed too."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(source, f"expected a number, got {value!r:.60}", item=item)
    if isinstance(value, float) and not math.isfinite(value):
        if (nan and math.isnan(value)) or (infinite and math.isinf(value)):
            return value
        raise InputError(source, f"must be finite, got {value} (range {allowed})", item=item)
    if value not in allowed:
        raise InputError(source, f"must be within {allowed}, got {_shown(value)}", item=item)
    return float(value)


def integer(value: object, allowed: Range, source: str | Path | None, item: str | None) -> int:
    """`value` as an int if it is a whole number (a JSON integer or a whole-valued float,
    never a bool or a string) within `allowed`, else InputError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(source, f"expected an integer, got {value!r:.60}", item=item)
    if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
        raise InputError(source, f"expected an integer, got {value!r}", item=item)
    if value not in allowed:
        raise InputError(source, f"must be within {allowed}, got {_shown(value)}", item=item)
    return int(value)


def hold(value: object, source: str | Path | None, item: str | None) -> float:
    """A hold in seconds: 0, or within [MIN_HOLD_S, 86 400] s; InputError otherwise."""
    seconds = number(value, HOLD_S, source, item)
    if 0 < seconds < MIN_HOLD_S:
        raise InputError(source, f"must be 0 or within [{MIN_HOLD_S:g}, {_bound(HOLD_S.high)}] "
                         f"s, got {seconds:g} (a hold shorter than {MIN_HOLD_S:g} s cannot be "
                         "flown)", item=item)
    return seconds


def check_name(value: object, source: str | Path | None, item: str | None = "name") -> str:
    """A mission name: 1 to MAX_NAME_CHARACTERS printable characters, not all blank."""
    if not isinstance(value, str) or not value.strip():
        raise InputError(source, f"must be a non-empty string, got {value!r:.60}", item=item)
    if len(value) > MAX_NAME_CHARACTERS or not value.isprintable():
        raise InputError(source, f"must be at most {MAX_NAME_CHARACTERS} printable "
                         f"characters, got {len(value)} characters", item=item)
    return value


def item_fits(item: MissionItem) -> bool:
    """The common case of `check_item` in plain comparisons (it runs for every item): True
    when `check_item` passes the item unchanged."""
    ints = (item.seq, item.command, item.autocontinue, item.current, item.mission_type,
            item.frame)
    if not all(type(v) is int for v in ints):
        return False
    if not (0 <= item.seq <= MAX_MISSION_ITEMS and 0 <= item.command <= 65_535
            and 0 <= item.autocontinue <= 1 and 0 <= item.current <= 1
            and 0 <= item.mission_type <= 2 and item.frame in KNOWN_FRAMES):
        return False
    for v in (item.param1, item.param2, item.param3, item.param4, item.z):
        if not (type(v) is float or type(v) is int) or not (abs(v) < FLOAT32_OVERFLOW
                                                           or not math.isfinite(v)):
            return False
    x, y = item.x, item.y
    if item.frame in GLOBAL_FRAMES:
        return -90 <= x <= 90 and -180 <= y <= 180
    limit = INT32_MAX / xy_wire_scale(item.frame)
    return -limit <= x <= limit and -limit <= y <= limit


def items_fit(seq: Sequence[int], command: Sequence[int], frame: Sequence[int],
              autocontinue: Sequence[int], current: Sequence[int],
              floats: Sequence[Sequence[float]], x: Sequence[float], y: Sequence[float]
              ) -> bool:
    """`item_fits` for many mission items (mission_type 0) at once, given as columns of
    Python ints and floats (`floats`: param1..param4 and z): True when every item fits
    MISSION_ITEM_INT, so `check_item` would pass each one unchanged."""
    try:
        s, c, a, u, f = (np.asarray(v, dtype=np.int64)
                         for v in (seq, command, autocontinue, current, frame))
    except OverflowError:   # an integer beyond 64 bits: the item-by-item check says so
        return False
    if not ((s >= 0).all() and (s <= MAX_MISSION_ITEMS).all() and (c >= 0).all()
            and (c <= 65_535).all() and ((a == 0) | (a == 1)).all()
            and ((u == 0) | (u == 1)).all() and ((f >= 0) & (f <= 255)).all()):
        return False
    if not _KNOWN_FRAME[f].all():
        return False
    values = np.asarray(floats, dtype=np.float64)
    if not ((np.abs(values) < FLOAT32_OVERFLOW) | ~np.isfinite(values)).all():
        return False
    xs, ys = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    limit = INT32_MAX / _XY_WIRE_SCALE[f]
    fits_global = (xs >= -90) & (xs <= 90) & (ys >= -180) & (ys <= 180)
    fits_local = (xs >= -limit) & (xs <= limit) & (ys >= -limit) & (ys <= limit)
    return bool(np.where(_GLOBAL_FRAME[f], fits_global, fits_local).all())


_KNOWN_FRAME = np.isin(np.arange(256), list(KNOWN_FRAMES))
_GLOBAL_FRAME = np.isin(np.arange(256), list(GLOBAL_FRAMES))
_XY_WIRE_SCALE = np.array([xy_wire_scale(k) for k in range(256)], dtype=np.float64)


def check_item(item: MissionItem, source: str | Path | None, where: str,
               separator: str = " ") -> MissionItem:
    """InputError unless every field of `item` fits MISSION_ITEM_INT (module docstring).
    Messages name a field as `where`, `separator`, the field ("item 3 command")."""
    if item_fits(item):
        return item
    for name, allowed in (("seq", SEQ), ("command", COMMAND), ("autocontinue", FLAG),
                          ("current", FLAG), ("mission_type", MISSION_TYPE)):
        integer(getattr(item, name), allowed, source, f"{where}{separator}{name}")
    frame = integer(item.frame, Range(0, 255), source, f"{where}{separator}frame")
    if frame not in KNOWN_FRAMES:
        raise InputError(source, f"unknown frame {frame} (MAV_FRAME values are "
                         f"{min(KNOWN_FRAMES)}-{max(KNOWN_FRAMES)})", item=where)
    for name in ("param1", "param2", "param3", "param4", "z"):
        number(getattr(item, name), FLOAT32, source, f"{where}{separator}{name}", nan=True,
               infinite=True)
    if frame in GLOBAL_FRAMES:
        if not (math.isfinite(item.x) and math.isfinite(item.y)):
            raise InputError(source, f"latitude/longitude must be finite, got {item.x}, "
                             f"{item.y}", item=where)
        if item.x not in LAT_DEG or item.y not in LON_DEG:
            raise InputError(source, f"latitude/longitude out of range: {item.x}, {item.y}",
                             item=where)
        return item
    limit = INT32_MAX / xy_wire_scale(frame)
    for name in ("x", "y"):
        number(getattr(item, name), Range(-limit, limit), source, f"{where}{separator}{name}")
    return item


def check_count(count: int, what: str, source: str | Path | None, item: str | None,
                limit: int = MAX_MISSION_ITEMS) -> None:
    """InputError when a file holds more than `limit` of something (before the work)."""
    if count > limit:
        raise InputError(source, f"more than {thousands(limit)} {what} (the limit for one "
                         "file)", item=item)


def range_table_markdown(rows: Iterable[tuple[str, str, str]] = ()) -> str:
    """The README's range table: field | range | where it is checked."""
    lines = ["| field | range | checked in |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows or _TABLE_ROWS]
    return "\n".join(lines)


_YAML, _PLAN, _WPL, _PF = "YAML", ".plan", "WPL", "plan file"
_TABLE_ROWS: tuple[tuple[str, str, str], ...] = (
    ("home latitude / longitude", f"{LAT_DEG} / {LON_DEG}", f"{_YAML}, {_PLAN}, {_WPL}, {_PF}"),
    ("home altitude", str(HOME_ALT_AMSL_M), f"{_YAML}, {_PLAN}, {_WPL}, {_PF}"),
    ("waypoint north / east (YAML local)", f"{OFFSET_FROM_HOME_M}, within 100 km of home",
     _YAML),
    ("waypoint latitude / longitude (YAML global; items in frames 0, 3, 5, 6, 10, 11)",
     f"{LAT_DEG} / {LON_DEG}; flown ones within 100 km of home",
     f"{_YAML}, {_PLAN}, {_WPL}; items also {_PF}"),
    ("waypoint height above home (alt_m, -down_m, item altitude less home)",
     str(HEIGHT_ABOVE_HOME_M), f"{_YAML}, {_PLAN}, {_WPL}"),
    ("plan file waypoint position_ned_m", f"north, east {OFFSET_FROM_HOME_M}; down "
     f"{HEIGHT_ABOVE_HOME_M}", _PF),
    ("takeoff_alt_m, take-off altitude", str(TAKEOFF_ALT_M), f"{_YAML}, {_PLAN}, {_WPL}"),
    ("speed_m_s", f"{WAYPOINT_SPEED_M_S}, at most limits.horizontal_speed_m_s", _YAML),
    ("hold_s, item hold / loiter time / delay", f"0 or [{MIN_HOLD_S:g}, 86 400] s",
     f"{_YAML}, {_PLAN}, {_WPL}"),
    ("plan file waypoint hold_s, time_s; breakpoints_s", str(HOLD_S), _PF),
    ("yaw_deg, item yaw", str(YAW_DEG), f"{_YAML}, {_PLAN}, {_WPL}, {_PF}"),
    ("acceptance_radius_m, NAV_WAYPOINT param2", f"{ACCEPTANCE_RADIUS_M} (item: 0 or NaN = "
     "not given)", f"{_YAML}, {_PLAN}, {_WPL}"),
    ("limits: horizontal / vertical speed", str(SPEED_LIMIT_M_S), f"{_YAML}, {_PF}"),
    ("limits: horizontal / vertical acceleration", str(ACCELERATION_LIMIT_M_S2),
     f"{_YAML}, {_PF}"),
    ("limits: tilt_max_deg", str(TILT_LIMIT_DEG), f"{_YAML}, {_PF}"),
    ("hoverSpeed (caps the horizontal speed)", str(SPEED_LIMIT_M_S), _PLAN),
    ("weights c1, c2", f"{TERMINAL_WEIGHT} (plan file: also \"inf\")", f"{_YAML}, {_PF}"),
    ("weights c3", str(ENERGY_WEIGHT), f"{_YAML}, {_PF}"),
    ("stream_rate_hz", str(STREAM_RATE_HZ), f"{_YAML}, {_PF}"),
    ("name", f"1-{MAX_NAME_CHARACTERS} printable characters", f"{_YAML}, {_PF}"),
    ("item command", f"{COMMAND} (uint16), an integer", f"{_PLAN}, {_WPL}, {_PF}"),
    ("item frame", f"a MAV_FRAME value, {min(KNOWN_FRAMES)}-{max(KNOWN_FRAMES)}",
     f"{_PLAN}, {_WPL}, {_PF}"),
    ("item autocontinue, current", "0 or 1 (.plan autoContinue: true/false)",
     f"{_PLAN}, {_WPL}, {_PF}"),
    ("item mission_type", "0, 1 or 2", _PF),
    ("item seq", str(SEQ), f"{_WPL}, {_PF}"),
    ("item param1-4, z", "a float32: magnitude below 3.4028236e38, NaN (unset) or +-inf",
     f"{_PLAN}, {_WPL}, {_PF}"),
    ("item x, y in frame 2 (MISSION) / local frames", "an int32 on the wire: at most "
     "2 147 483 647 / 214 748.3647 m", f"{_PLAN}, {_WPL}, {_PF}"),
    ("geofence circle radius", str(FENCE_RADIUS_M), f"{_PLAN}, {_YAML}"),
    ("corridor_m, corridor_vertical_m (mission and waypoint), --corridor", str(CORRIDOR_M),
     f"{_YAML}, compile"),
    ("fence margin_m / max_alt_m", ">= 0 m / > 0 m above home, finite", f"{_YAML}, {_PF}"),
    ("rally point altitude", str(HEIGHT_ABOVE_HOME_M), _PLAN),
    ("vehicleType, firmwareType, plan file autopilot", "0-255 (uint8), integers",
     f"{_PLAN}, {_PF}"),
    ("entries per file: waypoints, items, fence, rally",
     f"at most {thousands(MAX_MISSION_ITEMS)} (plan file: trajectory segments and waypoints "
     f"{thousands(MAX_PLAN_SEGMENTS)})", f"{_YAML}, {_PLAN}, {_WPL}, {_PF}"),
    ("file size", f"mission files {MAX_MISSION_FILE_BYTES // 2**20} MiB, plan files "
     f"{MAX_PLAN_FILE_BYTES // 2**20} MiB; regular files only", "every reader"),
    ("YAML document", "no anchors, aliases, duplicate keys, second documents or tags beyond "
     f"the core ones; at most {thousands(MAX_YAML_NODES)} nodes, {MAX_YAML_DEPTH} levels", _YAML),
    ("JSON document", "no key given twice in one object; "
     f"at most {thousands(MAX_JSON_VALUES['mission'])} values (.plan), "
     f"{thousands(MAX_JSON_VALUES['plan'])} (plan file); integer literals up to Python's "
     "4 300 digits, then the field's range", f"{_PLAN}, {_PF}, fleet plan file"),
    ("number literal", f"at most {thousands(MAX_NUMBER_CHARACTERS)} characters",
     f"{_YAML}, {_WPL}"),
)

"""The Mission model every reader produces and the compiler consumes.

Frames are in type names: `PositionNed` is local North-East-Down in metres relative to
the mission's home; `GeodeticPoint` is WGS-84 latitude/longitude in degrees with altitude
in metres above mean sea level (AMSL).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from enum import Enum
from pathlib import Path
from typing import Any, TypeVar

from mavplan.mission.airspace import (DEFAULT_CORRIDOR_M, DEFAULT_CORRIDOR_VERTICAL_M,
                                      Airspace)


_Frozen = TypeVar("_Frozen")


def many(cls: type[_Frozen], rows: Iterable[Sequence[Any]]) -> list[_Frozen]:
    """`[cls(*row) for row in rows]` for a frozen dataclass `cls` without __post_init__,
    each row giving every field in order. The generated __init__ of a frozen dataclass sets
    each field through object.__setattr__, which for a file of 100 000 items costs more than
    reading and checking them; here each instance's fields go into its __dict__ at once."""
    if not (is_dataclass(cls) and cls.__dataclass_params__.frozen  # type: ignore[attr-defined]
            and not hasattr(cls, "__post_init__") and not hasattr(cls, "__slots__")):
        raise TypeError(f"{getattr(cls, '__name__', cls)}: not a plain frozen dataclass")
    names = tuple(f.name for f in fields(cls))
    new, count, made = object.__new__, len(names), []
    for row in rows:
        if len(row) != count:
            raise TypeError(f"{cls.__name__} takes {count} fields, got {len(row)}")
        instance = new(cls)
        instance.__dict__.update(zip(names, row))
        made.append(instance)
    return made


@dataclass(frozen=True)
class GeodeticPoint:
    """WGS-84 position: degrees, altitude in metres AMSL."""

    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True)
class PositionNed:
    """Local North-East-Down position in metres, origin at the mission's home."""

    north_m: float
    east_m: float
    down_m: float

    def as_tuple(self) -> tuple[float, float, float]:
        return (self.north_m, self.east_m, self.down_m)


@dataclass(frozen=True)
class MissionItem:
    """One mission item as in the source file; mirrors MAVLink `MISSION_ITEM_INT`.

    `x`/`y` are kept as the file gives them: latitude/longitude in degrees for global
    frames, metres for local frames (the link layer scales to int32 deg·1e7 on the wire).
    `z` is metres in the item's frame. `seq` is the index in the source file.
    """

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    autocontinue: int = 1
    current: int = 0
    mission_type: int = 0  # MAV_MISSION_TYPE: 0 mission, 1 fence, 2 rally


@dataclass(frozen=True)
class Waypoint:
    """A point the trajectory passes through exactly.

    `speed_m_s` fixes the speed through the waypoint (None: the optimiser chooses;
    0 means stop). `hold_s` > 0 stops and waits there. `yaw_deg` is heading (0 = north,
    clockwise), None = keep facing the direction of travel. `source_seq` is the item it
    came from (None when synthesised, e.g. the return leg of RTL). `corridor_m` and
    `corridor_vertical_m` are the half-width and half-height (m) of the corridor of the
    leg ARRIVING at this waypoint (None: the mission's).
    """

    position: PositionNed
    speed_m_s: float | None = None
    hold_s: float = 0.0
    yaw_deg: float | None = None
    acceptance_radius_m: float | None = None
    source_seq: int | None = None
    corridor_m: float | None = None
    corridor_vertical_m: float | None = None


def waypoint_names(waypoints: Sequence[Waypoint]) -> list[str]:
    """How errors and reports name each waypoint `(N,)`: "item 3" for one from the file's item
    3 (its sequence number, as QGC shows it), "item 1 (point 2)" for the second point one item
    gave (a take-off's ground point, then its climb), "waypoint 7" for one the loader made."""
    names: list[str] = []
    repeat = 1
    for index, waypoint in enumerate(waypoints):
        if waypoint.source_seq is None:
            names.append(f"waypoint {index}")
            continue
        previous = waypoints[index - 1].source_seq if index else None
        repeat = repeat + 1 if previous == waypoint.source_seq else 1
        suffix = f" (point {repeat})" if repeat > 1 else ""
        names.append(f"item {waypoint.source_seq}{suffix}")
    return names


@dataclass(frozen=True)
class Limits:
    """Dynamic limits the plan must satisfy everywhere (checked exactly)."""

    horizontal_speed_m_s: float = 8.0
    vertical_speed_m_s: float = 2.0
    horizontal_acceleration_m_s2: float = 4.0
    vertical_acceleration_m_s2: float = 3.0
    tilt_max_deg: float = 30.0

    @property
    def effective_horizontal_acceleration_m_s2(self) -> float:
        """min(a_max, g·tan(tilt_max)): a multicopter tilts to accelerate horizontally."""
        return min(self.horizontal_acceleration_m_s2,
                   GRAVITY_M_S2 * math.tan(math.radians(self.tilt_max_deg)))


@dataclass(frozen=True)
class Weights:
    """Weights of the paper's functional (26): c1 terminal velocity, c2 terminal
    position, c3 control energy. Only the ratios c1/c3 and c2/c3 matter."""

    c1: float = 10.0
    c2: float = 100.0
    c3: float = 1.0


class EndAction(str, Enum):
    """What the vehicle does after the last waypoint."""

    HOLD = "hold"
    LAND = "land"
    RTL = "rtl"


@dataclass(frozen=True)
class NotFlown:
    """An item kept from the source but not flown by the trajectory, with the reason."""

    item: MissionItem
    reason: str


@dataclass(frozen=True)
class Mission:
    """A validated mission: home, waypoints in local NED, limits, weights.

    `items` are every source item in order (nothing dropped); `not_flown` lists those
    the trajectory does not fly (DO_* commands, camera, approximated items...).
    `fence` and `rally` keep geofence and rally items for upload; `airspace` describes the
    same fences in local metres (plus the ceiling and margin) for the plan to respect.
    `corridor_m` / `corridor_vertical_m` are the default corridor half-width/height (m) of
    every leg (a waypoint's own values take precedence).
    """

    home: GeodeticPoint
    waypoints: tuple[Waypoint, ...]
    limits: Limits = field(default_factory=Limits)
    weights: Weights = field(default_factory=Weights)
    stream_rate_hz: float = 50.0
    end_action: EndAction = EndAction.HOLD
    name: str = "mission"
    source_path: Path | None = None
    items: tuple[MissionItem, ...] = ()
    not_flown: tuple[NotFlown, ...] = ()
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    autopilot: int | None = None  # MAV_AUTOPILOT the file was written for, if it says
    airspace: Airspace = field(default_factory=Airspace)
    corridor_m: float = DEFAULT_CORRIDOR_M
    corridor_vertical_m: float = DEFAULT_CORRIDOR_VERTICAL_M


GRAVITY_M_S2 = 9.80665

"""MissionItem ↔ MISSION_ITEM_INT conversion and wire-level comparison.

x/y on the wire are int32: degrees·1e7 in global frames, metres·1e4 in local frames, the
plain value in MAV_FRAME_MISSION (non-positional items). z and params are float32.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Any

from mavplan.mission.model import MissionItem
from mavplan.mission.ranges import xy_wire_scale
# Frames that mean the same thing in their float and _INT spellings.
_SAME_FRAME = {0: 5, 3: 6, 10: 11}

MISSION_TYPE_NAMES = {0: "mission", 1: "fence", 2: "rally"}


def _int32(value: float, what: str) -> int:
    if not math.isfinite(value):
        return 0   # NaN/inf cannot travel in an int32; 0 is the protocol's "unset"
    scaled = int(round(value))
    if not -2**31 <= scaled < 2**31:
        raise ValueError(f"{what} = {value} does not fit in MISSION_ITEM_INT")
    return scaled


def to_wire_xy(item: MissionItem) -> tuple[int, int]:
    scale = xy_wire_scale(item.frame)
    return (_int32(item.x * scale, f"item {item.seq} x"),
            _int32(item.y * scale, f"item {item.seq} y"))


def encode_item(mav: Any, item: MissionItem, target_system: int, target_component: int) -> Any:
    """A MISSION_ITEM_INT message for `item` (its seq as given)."""
    x, y = to_wire_xy(item)
    return mav.mission_item_int_encode(target_system, target_component, item.seq, item.frame,
                                       item.command, item.current, item.autocontinue,
                                       item.param1, item.param2, item.param3, item.param4,
                                       x, y, item.z, item.mission_type)


def decode_item(message: Any) -> MissionItem:
    """A MissionItem from MISSION_ITEM_INT (or the legacy float MISSION_ITEM)."""
    if message.get_type() == "MISSION_ITEM":
        x, y = float(message.x), float(message.y)
    else:
        scale = xy_wire_scale(message.frame)
        x, y = message.x / scale, message.y / scale
    return MissionItem(seq=message.seq, frame=message.frame, command=message.command,
                       param1=message.param1, param2=message.param2, param3=message.param3,
                       param4=message.param4, x=x, y=y, z=message.z,
                       autocontinue=message.autocontinue, current=message.current,
                       mission_type=getattr(message, "mission_type", 0))


def _f32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


@dataclass(frozen=True, eq=False)
class WireItem:
    """An item as the wire carries it, for exact comparison (current flag excluded: a
    vehicle may move it)."""

    frame: int
    command: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float
    autocontinue: int
    mission_type: int

    def __eq__(self, other: object) -> bool:
        """Field-wise equality where NaN equals NaN (unset params)."""
        if not isinstance(other, WireItem):
            return NotImplemented
        return all(_same(getattr(self, name), getattr(other, name))
                   for name in WireItem.__dataclass_fields__)

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def of(cls, item: MissionItem) -> "WireItem":
        x, y = to_wire_xy(item)
        return cls(_SAME_FRAME.get(item.frame, item.frame), item.command,
                   tuple(_f32(p) for p in (item.param1, item.param2, item.param3,
                                           item.param4)),  # type: ignore[arg-type]
                   x, y, _f32(item.z), item.autocontinue, item.mission_type)


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(p, q) for p, q in zip(a, b))
    return a == b


def differences(sent: list[MissionItem], received: list[MissionItem]) -> list[str]:
    """Human-readable differences between two item lists at wire precision."""
    if len(sent) != len(received):
        return [f"{len(sent)} items sent, {len(received)} on the vehicle"]
    problems = []
    for index, (a, b) in enumerate(zip(sent, received)):
        wa, wb = WireItem.of(a), WireItem.of(b)
        for name in WireItem.__dataclass_fields__:
            if not _same(getattr(wa, name), getattr(wb, name)):
                problems.append(f"item {index} {name}: sent {getattr(wa, name)}, "
                                f"vehicle has {getattr(wb, name)}")
    return problems

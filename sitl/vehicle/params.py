"""The parameter store every personality has: an ordered table of named values.

The index of a parameter is its position in the table (PARAM_VALUE.param_index). A
personality subclasses ParamStore and gives its DEFAULTS (name -> (value, MAV_PARAM_TYPE)),
its sanity RANGES and its wire encoding (`encode` / `decode` of PARAM_VALUE.param_value).
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9
FLOAT32_MAX = 3.4028234e38


def to_float32(value: float) -> float:
    """`value` rounded to the nearest float32 (what a PARAM_VALUE can carry)."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


@dataclass
class Param:
    name: str
    value: float
    param_type: int


class ParamStore:
    """Ordered parameter table; index = position in the table (PARAM_VALUE.param_index).

    The base table is empty and encodes values as plain floats (a C cast); personalities
    replace DEFAULTS, RANGES and, where their wire format differs, `encode`/`decode`.
    """

    DEFAULTS: dict[str, tuple[float, int]] = {}
    RANGES: dict[str, tuple[float, float]] = {}

    def __init__(self, overrides: dict[str, float] | None = None) -> None:
        self._params: list[Param] = [Param(n, float(v), t) for n, (v, t) in self.DEFAULTS.items()]
        self._index = {p.name: i for i, p in enumerate(self._params)}
        # bumped by every change of a value: what is derived from the table (the flight
        # tuning) is cached until it moves
        self.version = 0
        for name, value in (overrides or {}).items():
            if name not in self._index:
                raise KeyError(f"unknown parameter {name}")
            if not self.accepts(name, value):
                lo, hi = self.RANGES[name]
                raise KeyError(f"parameter {name} must be within {lo:g}..{hi:g}")
            self.set(name, value)

    def accepts(self, name: str, value: float) -> bool:
        """Whether a PARAM_SET of `value` is within the sanity range of `name`."""
        lo, hi = self.RANGES.get(name, (-FLOAT32_MAX, FLOAT32_MAX))
        return lo <= value <= hi

    def encode(self, value: float, param_type: int) -> float:
        """PARAM_VALUE.param_value for a stored value."""
        return to_float32(value)

    def decode(self, wire_value: float, wire_type: int, table_type: int) -> float | None:
        """The value a PARAM_SET carries; None if unusable."""
        if not abs(wire_value) <= FLOAT32_MAX:   # NaN too
            return None
        return to_float32(wire_value)

    def __len__(self) -> int:
        return len(self._params)

    def __getitem__(self, name: str) -> float:
        return self._params[self._index[name]].value

    def get(self, name: str, default: float) -> float:
        i = self._index.get(name)
        return default if i is None else self._params[i].value

    def index_of(self, name: str) -> int | None:
        return self._index.get(name)

    def at(self, index: int) -> Param | None:
        return self._params[index] if 0 <= index < len(self._params) else None

    def set(self, name: str, value: float) -> Param:
        p = self._params[self._index[name]]
        p.value = float(round(value)) if p.param_type == MAV_PARAM_TYPE_INT32 else to_float32(value)
        self.version += 1
        return p

    def __iter__(self) -> Iterator[Param]:
        return iter(self._params)

"""PX4 parameter table of the simulated vehicle, with PX4's on-the-wire encoding.

PX4 sends every parameter in PARAM_VALUE.param_value (a float field): REAL32 values as
floats, INT32 values *byte-wise* (the int32's four bytes reinterpreted as a float32), which
MAVSDK and QGC undo for PX4 (mavlink-facts §1.4).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from .px4_param_defaults import COMMON

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9

# name -> (default, type). Defaults from PX4's parameter reference (v1.14/1.15);
# the ones marked "behaviour" are read by the autopilot (px4_param_defaults has the rest of
# PX4's common set, and the manual-flight and orbit parameters read in manual.py / orbit.py).
_BEHAVIOUR: dict[str, tuple[float, int]] = {
    "MIS_TAKEOFF_ALT": (2.5, MAV_PARAM_TYPE_REAL32),    # behaviour: take-off altitude [m]
    "MIS_YAW_TMT": (-1.0, MAV_PARAM_TYPE_REAL32),
    "MPC_XY_VEL_MAX": (12.0, MAV_PARAM_TYPE_REAL32),    # behaviour: horizontal speed cap [m/s]
    "MPC_XY_CRUISE": (5.0, MAV_PARAM_TYPE_REAL32),      # behaviour: mission speed [m/s]
    "MPC_Z_VEL_MAX_UP": (3.0, MAV_PARAM_TYPE_REAL32),   # behaviour: climb rate cap [m/s]
    "MPC_Z_VEL_MAX_DN": (1.5, MAV_PARAM_TYPE_REAL32),   # behaviour: descent rate cap [m/s]
    "MPC_TILTMAX_AIR": (45.0, MAV_PARAM_TYPE_REAL32),   # behaviour: tilt limit [deg]
    "MPC_TKO_SPEED": (1.5, MAV_PARAM_TYPE_REAL32),      # behaviour: take-off climb rate [m/s]
    "MPC_LAND_SPEED": (0.7, MAV_PARAM_TYPE_REAL32),     # behaviour: landing descent rate [m/s]
    "MPC_ACC_HOR": (3.0, MAV_PARAM_TYPE_REAL32),
    "MPC_XY_P": (0.95, MAV_PARAM_TYPE_REAL32),
    "MPC_Z_P": (1.0, MAV_PARAM_TYPE_REAL32),
    "NAV_ACC_RAD": (10.0, MAV_PARAM_TYPE_REAL32),       # behaviour: default acceptance radius [m]
    "NAV_MC_ALT_RAD": (0.8, MAV_PARAM_TYPE_REAL32),     # behaviour: altitude acceptance [m]
    "RTL_RETURN_ALT": (60.0, MAV_PARAM_TYPE_REAL32),    # behaviour: RTL cruise altitude [m]
    "RTL_DESCEND_ALT": (30.0, MAV_PARAM_TYPE_REAL32),
    "RTL_LAND_DELAY": (0.0, MAV_PARAM_TYPE_REAL32),
    "COM_OF_LOSS_T": (1.0, MAV_PARAM_TYPE_REAL32),      # behaviour: offboard loss timeout [s]
    "COM_OBL_ACT": (0, MAV_PARAM_TYPE_INT32),           # behaviour: 0 Land, 1 Hold, 2 Return
    "COM_OBL_RC_ACT": (0, MAV_PARAM_TYPE_INT32),
    "COM_DISARM_LAND": (2.0, MAV_PARAM_TYPE_REAL32),    # behaviour: auto-disarm after landing [s]
    "COM_DISARM_PRFLT": (10.0, MAV_PARAM_TYPE_REAL32),  # behaviour: auto-disarm if no take-off [s]
    "COM_ARM_WO_GPS": (1, MAV_PARAM_TYPE_INT32),
    "COM_RC_IN_MODE": (1, MAV_PARAM_TYPE_INT32),
    "MAV_SYS_ID": (1, MAV_PARAM_TYPE_INT32),
    "MAV_COMP_ID": (1, MAV_PARAM_TYPE_INT32),
    "MAV_TYPE": (2, MAV_PARAM_TYPE_INT32),
    "SYS_AUTOSTART": (10016, MAV_PARAM_TYPE_INT32),
    "SYS_HITL": (0, MAV_PARAM_TYPE_INT32),
    "BAT1_N_CELLS": (4, MAV_PARAM_TYPE_INT32),
    "BAT1_V_CHARGED": (4.05, MAV_PARAM_TYPE_REAL32),
    "BAT1_V_EMPTY": (3.5, MAV_PARAM_TYPE_REAL32),
    "BAT1_CAPACITY": (5000.0, MAV_PARAM_TYPE_REAL32),   # behaviour: battery capacity [mAh]
    # behaviour (geofence.py; PX4 navigator/geofence_params.yaml): breach action 0 None,
    # 1 Warning, 2 Hold, 3 Return, 4 Terminate, 5 Land; cylinder around home [m], 0 = off
    "GF_ACTION": (2, MAV_PARAM_TYPE_INT32),
    "GF_MAX_HOR_DIST": (0.0, MAV_PARAM_TYPE_REAL32),
    "GF_MAX_VER_DIST": (0.0, MAV_PARAM_TYPE_REAL32),
    "COM_FAIL_ACT_T": (5.0, MAV_PARAM_TYPE_REAL32),     # behaviour: hold before a Return/Land failsafe [s]
    "MIS_DIST_1WP": (900.0, MAV_PARAM_TYPE_REAL32),
}
# PX4 numbers its parameters in name order (param_index); so does the table.
_DEFAULTS: dict[str, tuple[float, int]] = dict(sorted({**COMMON, **_BEHAVIOUR}.items()))


# Sanity ranges. PX4 itself does not enforce its parameter metadata (QGC does), so these are
# wider than PX4's min/max; they only keep a bad client from making the vehicle unflyable.
# A PARAM_SET outside is refused (the reply carries the unchanged value).
RANGES: dict[str, tuple[float, float]] = {
    "MIS_TAKEOFF_ALT": (0.0, 1000.0), "MPC_XY_VEL_MAX": (0.0, 100.0), "MPC_XY_CRUISE": (0.1, 100.0),
    "MPC_Z_VEL_MAX_UP": (0.1, 50.0), "MPC_Z_VEL_MAX_DN": (0.1, 50.0), "MPC_TILTMAX_AIR": (5.0, 89.0),
    "MPC_TKO_SPEED": (0.1, 20.0), "MPC_LAND_SPEED": (0.1, 20.0), "NAV_ACC_RAD": (0.01, 1000.0),
    "NAV_MC_ALT_RAD": (0.01, 100.0), "RTL_RETURN_ALT": (0.0, 1000.0), "COM_OF_LOSS_T": (0.0, 60.0),
    "COM_OBL_ACT": (-1.0, 4.0), "COM_DISARM_LAND": (-1.0, 600.0), "COM_DISARM_PRFLT": (-1.0, 600.0),
    "BAT1_CAPACITY": (-1.0, 1.0e6), "MAV_SYS_ID": (1.0, 250.0),
}
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1
_FLOAT32_MAX = 3.4028234e38


def in_range(name: str, value: float) -> bool:
    lo, hi = RANGES.get(name, (-_FLOAT32_MAX, _FLOAT32_MAX))
    return lo <= value <= hi


def _to_float32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


def encode_wire(value: float, param_type: int) -> float:
    """The float to put in PARAM_VALUE.param_value (INT32 byte-wise, as PX4 does)."""
    if param_type == MAV_PARAM_TYPE_INT32:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return _to_float32(value)


def decode_wire(wire_value: float, wire_type: int, table_type: int) -> float | None:
    """Value of a PARAM_SET for a parameter of `table_type`; None if unusable.

    A client that sends an INT32 parameter with type INT32 uses the byte-wise encoding;
    one that sends it as REAL32 (a C cast) gets the value rounded.
    """
    if table_type == MAV_PARAM_TYPE_INT32:
        if wire_type in (MAV_PARAM_TYPE_INT32, 5, 4, 3, 2, 1):  # int flavours: byte-wise
            return float(struct.unpack("<i", struct.pack("<f", wire_value))[0])
        if not math.isfinite(wire_value) or not _INT32_MIN <= round(wire_value) <= _INT32_MAX:
            return None
        return float(round(wire_value))
    if not math.isfinite(wire_value) or abs(wire_value) > _FLOAT32_MAX:
        return None
    return _to_float32(wire_value)


@dataclass
class Param:
    name: str
    value: float
    param_type: int


class ParamTable:
    """Ordered parameter table; index = position in the table (PARAM_VALUE.param_index).

    A personality with other parameters subclasses it and replaces DEFAULTS and RANGES
    (and the wire encoding, `encode`/`decode`).
    """

    DEFAULTS: dict[str, tuple[float, int]] = _DEFAULTS
    RANGES: dict[str, tuple[float, float]] = RANGES

    def __init__(self, overrides: dict[str, float] | None = None) -> None:
        self._params: list[Param] = [Param(n, float(v), t) for n, (v, t) in self.DEFAULTS.items()]
        self._index = {p.name: i for i, p in enumerate(self._params)}
        for name, value in (overrides or {}).items():
            if name not in self._index:
                raise KeyError(f"unknown parameter {name}")
            if not self.accepts(name, value):
                lo, hi = self.RANGES[name]
                raise KeyError(f"parameter {name} must be within {lo:g}..{hi:g}")
            self.set(name, value)

    def accepts(self, name: str, value: float) -> bool:
        """Whether a PARAM_SET of `value` is within the sanity range of `name`."""
        lo, hi = self.RANGES.get(name, (-_FLOAT32_MAX, _FLOAT32_MAX))
        return lo <= value <= hi

    def encode(self, value: float, param_type: int) -> float:
        """PARAM_VALUE.param_value for a stored value (PX4: INT32 byte-wise)."""
        return encode_wire(value, param_type)

    def decode(self, wire_value: float, wire_type: int, table_type: int) -> float | None:
        """The value a PARAM_SET carries; None if unusable."""
        return decode_wire(wire_value, wire_type, table_type)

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
        p.value = float(round(value)) if p.param_type == MAV_PARAM_TYPE_INT32 else _to_float32(value)
        return p

    def __iter__(self):
        return iter(self._params)

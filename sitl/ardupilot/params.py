"""ArduCopter 4.x parameters in ArduPilot's own units, with ArduPilot's wire encoding.

Defaults: ArduCopter/Parameters.cpp and config.h (ANGLE_MAX 3000 cdeg, GUID_TIMEOUT 3 s,
RTL_ALT 1500 cm, LAND_SPEED 50 cm/s, DISARM_DELAY 10 s, FS_GCS_ENABLE 0, FS_GCS_TIMEOUT 5 s),
libraries/AC_WPNav/AC_WPNav.cpp (WPNAV_SPEED 1000 cm/s, WPNAV_SPEED_UP 250, WPNAV_SPEED_DN 150,
WPNAV_ACCEL 250 cm/s², WPNAV_RADIUS 200 cm), libraries/AC_Fence/AC_Fence.cpp (FENCE_ENABLE 0,
FENCE_TYPE 7, FENCE_ACTION 1, FENCE_ALT_MAX 100 m, FENCE_RADIUS 300 m), AP_Arming (ARMING_CHECK 1).

ArduPilot sends every value in PARAM_VALUE.param_value as a plain float (a C cast, whatever
param_type says) and takes PARAM_SET the same way (GCS_Param.cpp), unlike PX4's byte-wise ints.

The shared flight machinery (sitl.px4 navigator, mission runner) reads SI quantities under its own names (MPC_XY_CRUISE…);
`CopterParams[...]` derives each of them from the ArduPilot parameters, so one source of truth
is stored and listed, in ArduPilot's units.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable

from sitl.vehicle.params import ParamStore

INT8, INT16, INT32, REAL32 = 2, 4, 6, 9

_DEFAULTS: dict[str, tuple[float, int]] = {
    "SYSID_THISMAV": (1, INT16), "SYSID_MYGCS": (255, INT16), "FRAME_CLASS": (1, INT8),
    "WPNAV_SPEED": (1000.0, REAL32), "WPNAV_SPEED_UP": (250.0, REAL32),
    "WPNAV_SPEED_DN": (150.0, REAL32), "WPNAV_ACCEL": (250.0, REAL32),
    "WPNAV_RADIUS": (200.0, REAL32), "ANGLE_MAX": (3000, INT16), "PILOT_TKOFF_ALT": (0.0, REAL32),
    "GUID_TIMEOUT": (3.0, REAL32), "RTL_ALT": (1500, INT32), "RTL_SPEED": (0, INT16),
    "RTL_LOIT_TIME": (5000, INT32), "LAND_SPEED": (50, INT16), "LAND_SPEED_HIGH": (0, INT16),
    "DISARM_DELAY": (10, INT8), "ARMING_CHECK": (1, INT32), "FS_GCS_ENABLE": (0, INT8),
    "FS_GCS_TIMEOUT": (5.0, REAL32), "BATT_CAPACITY": (3300, INT32),
    "FENCE_ENABLE": (0, INT8), "FENCE_TYPE": (7, INT8), "FENCE_ACTION": (1, INT8),
    "FENCE_ALT_MAX": (100.0, REAL32), "FENCE_RADIUS": (300.0, REAL32), "FENCE_MARGIN": (2.0, REAL32),
    "WP_YAW_BEHAVIOR": (2, INT8),
}
# Ranges from the @Range metadata where ArduPilot gives one; others keep the vehicle flyable.
_RANGES: dict[str, tuple[float, float]] = {
    "SYSID_THISMAV": (1, 255), "WPNAV_SPEED": (20, 2000), "WPNAV_SPEED_UP": (10, 1000),
    "WPNAV_SPEED_DN": (10, 500), "WPNAV_ACCEL": (50, 500), "WPNAV_RADIUS": (5, 1000),
    "ANGLE_MAX": (1000, 8000), "PILOT_TKOFF_ALT": (0, 1000), "GUID_TIMEOUT": (0.1, 5),
    "RTL_ALT": (200, 300000), "LAND_SPEED": (30, 200), "DISARM_DELAY": (0, 127),
    "FS_GCS_ENABLE": (0, 7), "FS_GCS_TIMEOUT": (2, 120), "BATT_CAPACITY": (0, 1e6),
    "FENCE_ACTION": (0, 7), "FENCE_ALT_MAX": (10, 1000), "FENCE_RADIUS": (30, 10000),
}

# AC_Fence FENCE_ACTION → the shared geofence's action (sitl/px4/geofence.py GF_*):
# 0 report only → warning; 1 RTL or land, 3 SmartRTL or RTL → return; 2 land, 5 SmartRTL or
# land → land; 4 brake or land → hold.
_FENCE_ACTIONS = {0: 1, 1: 3, 2: 5, 3: 3, 4: 2, 5: 5}
FENCE_TYPE_ALT_MAX, FENCE_TYPE_CIRCLE = 1, 2


def _fence_on(t: "CopterParams") -> bool:
    return t.own("FENCE_ENABLE") != 0


_DERIVED: dict[str, Callable[["CopterParams"], float]] = {
    "MPC_XY_CRUISE": lambda t: t.own("WPNAV_SPEED") * 0.01,
    "MPC_XY_VEL_MAX": lambda t: t.own("WPNAV_SPEED") * 0.01,
    "MPC_Z_VEL_MAX_UP": lambda t: t.own("WPNAV_SPEED_UP") * 0.01,
    "MPC_Z_VEL_MAX_DN": lambda t: t.own("WPNAV_SPEED_DN") * 0.01,
    "MPC_TKO_SPEED": lambda t: t.own("WPNAV_SPEED_UP") * 0.01,
    "MPC_LAND_SPEED": lambda t: t.own("LAND_SPEED") * 0.01,
    "MPC_ACC_HOR": lambda t: t.own("WPNAV_ACCEL") * 0.01,
    "MPC_TILTMAX_AIR": lambda t: t.own("ANGLE_MAX") * 0.01,
    "NAV_ACC_RAD": lambda t: t.own("WPNAV_RADIUS") * 0.01,
    "NAV_MC_ALT_RAD": lambda t: max(0.1, min(1.0, t.own("WPNAV_RADIUS") * 0.01)),
    "MIS_TAKEOFF_ALT": lambda t: t.own("PILOT_TKOFF_ALT") * 0.01,
    "RTL_RETURN_ALT": lambda t: t.own("RTL_ALT") * 0.01,
    "COM_OF_LOSS_T": lambda t: t.own("GUID_TIMEOUT"),
    "COM_OBL_ACT": lambda t: -1.0,                     # GUIDED has no offboard-loss mode change
    "COM_DISARM_LAND": lambda t: 1.0,                  # mode_land.cpp: disarm once landed
    "COM_DISARM_PRFLT": lambda t: t.own("DISARM_DELAY"),
    "COM_FAIL_ACT_T": lambda t: 0.0,
    "BAT1_CAPACITY": lambda t: t.own("BATT_CAPACITY"),
    "MAV_SYS_ID": lambda t: t.own("SYSID_THISMAV"),
    "GF_ACTION": lambda t: float(_FENCE_ACTIONS.get(int(t.own("FENCE_ACTION")), 3)) if _fence_on(t) else 0.0,
    "GF_MAX_HOR_DIST": lambda t: t.own("FENCE_RADIUS")
    if _fence_on(t) and int(t.own("FENCE_TYPE")) & FENCE_TYPE_CIRCLE else 0.0,
    "GF_MAX_VER_DIST": lambda t: t.own("FENCE_ALT_MAX")
    if _fence_on(t) and int(t.own("FENCE_TYPE")) & FENCE_TYPE_ALT_MAX else 0.0,
}
_ALIASES = {"MAV_SYS_ID": "SYSID_THISMAV", "BAT1_CAPACITY": "BATT_CAPACITY"}


def _float32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


class CopterParams(ParamStore):
    """ArduCopter's parameter table; derived SI values for the shared machinery."""

    DEFAULTS = _DEFAULTS
    RANGES = _RANGES

    def own(self, name: str) -> float:
        return super().__getitem__(name)

    def __getitem__(self, name: str) -> float:
        if self.index_of(name) is not None:
            return self.own(name)
        derive = _DERIVED.get(name)
        if derive is None:
            raise KeyError(name)
        return float(derive(self))

    def get(self, name: str, default: float) -> float:
        try:
            return self[name]
        except KeyError:
            return default

    def set(self, name: str, value: float):  # type: ignore[no-untyped-def]
        return super().set(_ALIASES.get(name, name), value)

    def encode(self, value: float, param_type: int) -> float:
        return _float32(value)

    def decode(self, wire_value: float, wire_type: int, table_type: int) -> float | None:
        if not math.isfinite(wire_value) or abs(wire_value) > 3.4e38:
            return None
        return float(round(wire_value)) if table_type != REAL32 else _float32(wire_value)

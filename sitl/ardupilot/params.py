"""ArduCopter 4.x parameters in ArduPilot's own units, with ArduPilot's wire encoding.

Defaults: ArduCopter/Parameters.cpp and config.h (ANGLE_MAX 3000 cdeg, GUID_TIMEOUT 3 s,
RTL_ALT 1500 cm, LAND_SPEED 50 cm/s, DISARM_DELAY 10 s, FS_GCS_ENABLE 0, FS_GCS_TIMEOUT 5 s),
libraries/AC_WPNav/AC_WPNav.cpp (WPNAV_SPEED 1000 cm/s, WPNAV_SPEED_UP 250, WPNAV_SPEED_DN 150,
WPNAV_ACCEL 250 cm/s², WPNAV_RADIUS 200 cm), libraries/AC_Fence/AC_Fence.cpp (FENCE_ENABLE 0,
FENCE_TYPE 7, FENCE_ACTION 1, FENCE_ALT_MAX 100 m, FENCE_RADIUS 300 m), AP_Arming (ARMING_CHECK 1).

ArduPilot sends every value in PARAM_VALUE.param_value as a plain float (a C cast, whatever
param_type says) and takes PARAM_SET the same way (GCS_Param.cpp), unlike PX4's byte-wise ints.

The shared flight behaviours read SI quantities under neutral names: sitl.ardupilot.tuning
derives each of them from these parameters, so one source of truth is stored and listed, in
ArduPilot's units.
"""

from __future__ import annotations

import math
import struct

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
    # stream rates of the first link [Hz] (sitl.ardupilot.telemetry: the simulator's defaults)
    "SR0_EXT_STAT": (2, INT16), "SR0_RC_CHAN": (2, INT16), "SR0_POSITION": (10, INT16),
    "SR0_EXTRA1": (10, INT16), "SR0_EXTRA2": (4, INT16), "SR0_EXTRA3": (2, INT16),
}
# Ranges from the @Range metadata where ArduPilot gives one; others keep the vehicle flyable.
_RANGES: dict[str, tuple[float, float]] = {
    "SYSID_THISMAV": (1, 255), "WPNAV_SPEED": (20, 2000), "WPNAV_SPEED_UP": (10, 1000),
    "WPNAV_SPEED_DN": (10, 500), "WPNAV_ACCEL": (50, 500), "WPNAV_RADIUS": (5, 1000),
    "ANGLE_MAX": (1000, 8000), "PILOT_TKOFF_ALT": (0, 1000), "GUID_TIMEOUT": (0.1, 5),
    "RTL_ALT": (200, 300000), "LAND_SPEED": (30, 200), "DISARM_DELAY": (0, 127),
    "FS_GCS_ENABLE": (0, 7), "FS_GCS_TIMEOUT": (2, 120), "BATT_CAPACITY": (0, 1e6),
    "FENCE_ACTION": (0, 7), "FENCE_ALT_MAX": (10, 1000), "FENCE_RADIUS": (30, 10000),
    "SR0_EXT_STAT": (0, 50), "SR0_RC_CHAN": (0, 50), "SR0_POSITION": (0, 50),
    "SR0_EXTRA1": (0, 50), "SR0_EXTRA2": (0, 50), "SR0_EXTRA3": (0, 50),
}


def _float32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


class CopterParams(ParamStore):
    """ArduCopter's parameter table, in ArduPilot's names, units and wire encoding."""

    DEFAULTS = _DEFAULTS
    RANGES = _RANGES

    def encode(self, value: float, param_type: int) -> float:
        return _float32(value)

    def decode(self, wire_value: float, wire_type: int, table_type: int) -> float | None:
        if not math.isfinite(wire_value) or abs(wire_value) > 3.4e38:
            return None
        return float(round(wire_value)) if table_type != REAL32 else _float32(wire_value)

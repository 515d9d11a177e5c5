"""ArduCopter's parameters behind the shared flight tuning (sitl.vehicle.flight.tuning), in SI
units from ArduPilot's (cm, cm/s, cm/s², centidegrees).

Sources (github.com/ArduPilot/ardupilot): libraries/AC_WPNav/AC_WPNav.cpp (WPNAV_SPEED,
WPNAV_SPEED_UP, WPNAV_SPEED_DN, WPNAV_ACCEL, WPNAV_RADIUS), ArduCopter/Parameters.cpp
(ANGLE_MAX, PILOT_TKOFF_ALT, RTL_ALT, LAND_SPEED, DISARM_DELAY), ArduCopter/mode_land.cpp
(disarms once landed), libraries/AC_Fence/AC_Fence.cpp (FENCE_ENABLE, FENCE_TYPE,
FENCE_ACTION, FENCE_RADIUS, FENCE_ALT_MAX), libraries/AP_BattMonitor (BATT_CAPACITY).
"""

from __future__ import annotations

from typing import Any

from sitl.vehicle.flight.geofence import (FENCE_HOLD, FENCE_LAND, FENCE_NONE, FENCE_RTL,
                                          FENCE_WARN)
from sitl.vehicle.flight.tuning import TuningSources

# AC_Fence FENCE_ACTION → the shared geofence's action: 0 report only → warning; 1 RTL or
# land, 3 SmartRTL or RTL → return; 2 land, 5 SmartRTL or land → land; 4 brake or land → hold.
FENCE_ACTIONS = {0: FENCE_WARN, 1: FENCE_RTL, 2: FENCE_LAND, 3: FENCE_RTL, 4: FENCE_HOLD,
                 5: FENCE_LAND}
FENCE_TYPE_ALT_MAX, FENCE_TYPE_CIRCLE = 1, 2


def _fence_on(p: Any) -> bool:
    return p["FENCE_ENABLE"] != 0


def _fence_action(p: Any) -> float:
    return float(FENCE_ACTIONS.get(int(p["FENCE_ACTION"]), FENCE_RTL)) if _fence_on(p) else FENCE_NONE


def _fence_type(p: Any, bit: int) -> bool:
    return _fence_on(p) and bool(int(p["FENCE_TYPE"]) & bit)


COPTER_TUNING: TuningSources = {
    "cruise_speed_m_s": lambda p: p["WPNAV_SPEED"] * 0.01,
    "max_horizontal_speed_m_s": lambda p: p["WPNAV_SPEED"] * 0.01,
    "up_speed_m_s": lambda p: p["WPNAV_SPEED_UP"] * 0.01,
    "down_speed_m_s": lambda p: p["WPNAV_SPEED_DN"] * 0.01,
    "takeoff_speed_m_s": lambda p: p["WPNAV_SPEED_UP"] * 0.01,
    "land_speed_m_s": lambda p: p["LAND_SPEED"] * 0.01,
    "horizontal_accel_m_s2": lambda p: p["WPNAV_ACCEL"] * 0.01,
    "tilt_max_deg": lambda p: p["ANGLE_MAX"] * 0.01,
    "acceptance_radius_m": lambda p: p["WPNAV_RADIUS"] * 0.01,
    "altitude_acceptance_m": lambda p: max(0.1, min(1.0, p["WPNAV_RADIUS"] * 0.01)),
    "takeoff_alt_m": lambda p: p["PILOT_TKOFF_ALT"] * 0.01,
    "rtl_alt_m": lambda p: p["RTL_ALT"] * 0.01,
    "disarm_landed_s": lambda p: 1.0,              # mode_land.cpp: disarm once landed
    "disarm_preflight_s": lambda p: p["DISARM_DELAY"],
    "fence_action": _fence_action,
    "fence_max_horizontal_m": lambda p: p["FENCE_RADIUS"] if _fence_type(p, FENCE_TYPE_CIRCLE) else 0.0,
    "fence_max_vertical_m": lambda p: p["FENCE_ALT_MAX"] if _fence_type(p, FENCE_TYPE_ALT_MAX) else 0.0,
    "failsafe_hold_s": lambda p: 0.0,              # Copter acts on a breach at once
    "battery_capacity_mah": lambda p: p["BATT_CAPACITY"],
}

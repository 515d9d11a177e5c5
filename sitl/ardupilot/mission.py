"""ArduPilot's mission semantics (libraries/AP_Mission/AP_Mission.cpp): item 0 is home and is
read back as the vehicle's current home; the mission flies from item 1; a command Copter does
not know is refused with MAV_MISSION_UNSUPPORTED (AP_Mission::mavlink_int_to_mission_cmd)."""

from __future__ import annotations

from dataclasses import replace

from sitl.vehicle.geo import Home
from sitl.vehicle.mission import (DO_COMMANDS, MISSION, NAV_COMMANDS, UNSUPPORTED, MissionItem,
                                    validate)

NAV_SPLINE_WAYPOINT = 82
# Copter's NAV commands (ArduCopter/mode_auto.cpp start_command): WAYPOINT, LOITER_UNLIM,
# LOITER_TURNS, LOITER_TIME, RTL, LAND, TAKEOFF, SPLINE_WAYPOINT, GUIDED_ENABLE, DELAY, …
COPTER_NAV = (NAV_COMMANDS - {84, 85, 31}) | {NAV_SPLINE_WAYPOINT, 92, 94}
FLOWN_AS_PASS = frozenset({NAV_SPLINE_WAYPOINT})


def home_item(home: Home) -> MissionItem:
    """Item 0 as ArduPilot serves it: NAV_WAYPOINT, frame GLOBAL, AMSL altitude."""
    return MissionItem(0, 0, 16, 0, 1, 0.0, 0.0, 0.0, 0.0, int(round(home.lat_deg * 1e7)),
                       int(round(home.lon_deg * 1e7)), float(home.alt_m), MISSION)


def copter_validate(item: MissionItem) -> int:
    if item.mission_type == MISSION:
        if item.seq == 0:
            return 0   # home: stored, then replaced by the real home
        if item.command not in COPTER_NAV | DO_COMMANDS:
            return UNSUPPORTED
        if item.command == NAV_SPLINE_WAYPOINT:
            return validate(replace(item, command=16))   # stored as a positional waypoint
    return validate(item)

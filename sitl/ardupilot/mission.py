"""ArduPilot's mission semantics (libraries/AP_Mission/AP_Mission.cpp): item 0 is home and is
read back as the vehicle's current home; the mission flies from item 1; a command Copter does
not know is refused with MAV_MISSION_UNSUPPORTED (AP_Mission::mavlink_int_to_mission_cmd)."""

from __future__ import annotations

from dataclasses import replace

from sitl.vehicle.flight.mission_runner import MissionWording, Text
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


# AP_Mission::Mission_Command::type(): the names "Mission: <index> <type>" uses.
COMMAND_NAMES: dict[int, str] = {
    16: "WP", 82: "SplineWP", 20: "RTL", 17: "LoitUnlim", 19: "LoitTime", 92: "GuidedEnable",
    18: "LoitTurns", 31: "LoitAltitude", 213: "SetYawSpd", 112: "CondDelay",
    114: "CondDist", 178: "ChangeSpeed", 179: "SetHome", 183: "SetServo", 181: "SetRelay",
    184: "RepeatServo", 182: "RepeatRelay", 200: "CtrlVideo", 202: "DigiCamCfg",
    203: "DigiCamCtrl", 206: "SetCamTrigDst", 201: "SetROI", 222: "GuidedLimits",
    22: "Takeoff", 21: "Land", 84: "VTOLTakeoff", 85: "VTOLLand", 207: "FenceEnable",
    115: "CondYaw", 189: "LandStart", 93: "Delay", 211: "Gripper", 94: "PayloadPlace",
    208: "Parachute", 216: "Sprayer", 218: "AuxFunction", 205: "MountControl",
    42600: "Winch", 177: "Jump", 193: "PauseContinue", 1000: "GimbalPitchYaw",
}


def _started(item: MissionItem) -> Text:
    # AP_Mission::start_command: every command, NAV or DO, as it starts (MAV_SEVERITY_INFO)
    return (6, f"Mission: {item.seq} {COMMAND_NAMES.get(item.command, '?')}")


def _reached(item: MissionItem) -> Text | None:
    # ArduCopter mode_auto.cpp verify_nav_wp / verify_loiter_time: "Reached command #%i"
    if item.command in (16, NAV_SPLINE_WAYPOINT, 19):
        return (6, f"Reached command #{item.seq}")
    return None


# Copter says nothing at the mission's end (ModeAuto::exit_mission: loiter, or disarm on the
# ground) and nothing of a command it cannot start (start_command returns false).
COPTER_MISSION_WORDING = MissionWording(started=_started, reached=_reached,
                                        unsupported=lambda item: None, finished=None)

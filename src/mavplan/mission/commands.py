"""How every MAVLink mission command is treated by the planner: one table, no scattered ifs.

`rule_for(command)` says whether an item is flown (`FLY`), flown approximately
(`APPROXIMATE`: also listed in `Mission.not_flown` with what was done), kept for upload but
not flown (`KEEP`: listed in `Mission.not_flown` with the reason) or refused (`REFUSE`:
loading fails with a message naming the item). `support_table_markdown()` renders the table
that the README shows. The semantics are applied in `mavplan.mission.build`.

Names come from pymavlink's ardupilotmega dialect (a superset of common); an id missing
from it is named by number ("command 116").
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from pymavlink.dialects.v20 import ardupilotmega as _dialect

_MAV_CMD = _dialect.enums["MAV_CMD"]
_MAV_FRAME = _dialect.enums["MAV_FRAME"]


class Support(str, Enum):
    FLY = "flown"
    APPROXIMATE = "approximated"
    KEEP = "kept, not flown"
    REFUSE = "refused"


@dataclass(frozen=True)
class CommandRule:
    """Treatment of one MAV_CMD: `note` is the README text and the not-flown reason."""

    command: int
    support: Support
    note: str


# MAV_CMD ids used by the semantics (numbers, so a dialect change cannot rename them).
NAV_WAYPOINT = 16
NAV_LOITER_UNLIM = 17
NAV_LOITER_TURNS = 18
NAV_LOITER_TIME = 19
NAV_RETURN_TO_LAUNCH = 20
NAV_LAND = 21
NAV_TAKEOFF = 22
NAV_LOITER_TO_ALT = 31
NAV_ARC_WAYPOINT = 36
NAV_SPLINE_WAYPOINT = 82
NAV_DELAY = 93
NAV_PAYLOAD_PLACE = 94
DO_JUMP = 177
DO_CHANGE_SPEED = 178
NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
NAV_FENCE_POLYGON_VERTEX_EXCLUSION = 5002
NAV_FENCE_CIRCLE_INCLUSION = 5003
NAV_FENCE_CIRCLE_EXCLUSION = 5004
NAV_RALLY_POINT = 5100

_F, _A, _K, _R = Support.FLY, Support.APPROXIMATE, Support.KEEP, Support.REFUSE
_RULES: dict[int, CommandRule] = {r.command: r for r in (
    CommandRule(NAV_TAKEOFF, _F, "vertical climb above home to the take-off altitude "
                "(Mission.waypoints[0]); a take-off position more than 1 m from home is "
                "then flown to at that altitude (as PX4 does); param4 = yaw"),
    CommandRule(NAV_WAYPOINT, _F, "waypoint passed exactly; param1 hold s, param2 "
                "acceptance radius m, param4 yaw deg (0 or NaN: not given)"),
    CommandRule(NAV_SPLINE_WAYPOINT, _F, "flown as a waypoint: the whole trajectory is "
                "C2-smooth (quintic), so every waypoint is a smooth one; param1 hold s"),
    CommandRule(NAV_LOITER_TIME, _F, "waypoint with a hold of param1 s (the loiter "
                "radius param3 is not flown: a multicopter holds the point; param4 is an "
                "exit track, not a yaw)"),
    CommandRule(NAV_DELAY, _F, "hold of param1 s at the current waypoint; param1 = -1 "
                "(delay until a time of day) is refused"),
    CommandRule(NAV_LAND, _F, "end action LAND: flies to the land position at the "
                "current altitude (0,0 = where it is), then the vehicle lands; later items "
                "are kept, not flown"),
    CommandRule(NAV_RETURN_TO_LAUNCH, _F, "end action RTL after the previous waypoint "
                "(the vehicle flies the return); later items are kept, not flown"),
    CommandRule(DO_CHANGE_SPEED, _F, "param2 m/s (type param1 0/1: air/ground) becomes "
                "the speed through every following pass-through waypoint, capped at 90 % of "
                "the horizontal speed limit (then listed as approximated), which leaves "
                "room for the curve between waypoints; climb/descent "
                "types and param2 <= 0 are kept, not flown"),
    CommandRule(NAV_LOITER_TO_ALT, _A, "a stop at its position (0,0 = where it is) at "
                "its altitude"),
    CommandRule(NAV_LOITER_UNLIM, _A, "the last waypoint, end action HOLD (the loiter "
                "never ends); later items are kept, not flown"),
    CommandRule(NAV_LOITER_TURNS, _R, "a circle is not a waypoint path"),
    CommandRule(NAV_ARC_WAYPOINT, _R, "an arc is not a waypoint path"),
    CommandRule(NAV_PAYLOAD_PLACE, _R, "descends until touchdown is sensed, which "
                "needs terrain and load sensing"),
    CommandRule(DO_JUMP, _K, "not unrolled: the path is flown once"),
    CommandRule(80, _K, "region of interest: pointing only, not a motion"),
)}

NAV_RANGE = range(16, 100)  # MAV_CMD ids 16..99 are navigation commands


def command_name(command: int) -> str:
    """'NAV_WAYPOINT (16)' for known ids, 'command 116' for ids not in the dialect."""
    entry = _MAV_CMD.get(command)
    if entry is None:
        return f"command {command}"
    return f"{entry.name.removeprefix('MAV_CMD_')} ({command})"


def frame_name(frame: int) -> str:
    """'GLOBAL_RELATIVE_ALT (3)' for known frames, 'frame 42' otherwise."""
    entry = _MAV_FRAME.get(frame)
    if entry is None:
        return f"frame {frame}"
    return f"{entry.name.removeprefix('MAV_FRAME_')} ({frame})"


def rule_for(command: int) -> CommandRule:
    """The treatment of `command`, including the defaults for ids not in the table."""
    rule = _RULES.get(command)
    if rule is not None:
        return rule
    entry = _MAV_CMD.get(command)
    name = entry.name if entry is not None else ""
    if command in NAV_RANGE or name.startswith("MAV_CMD_NAV_") and command < 5000:
        return CommandRule(command, _R, "a navigation command the planner cannot fly")
    if name.startswith("MAV_CMD_CONDITION_"):
        return CommandRule(command, _K, "conditions are not evaluated: the trajectory "
                           "does not wait for them")
    if entry is None:
        return CommandRule(command, _K, "not in the MAVLink command set: kept as given")
    return CommandRule(command, _K, "a vehicle action, not a motion: kept for upload")


def support_table_markdown() -> str:
    """The README's command-support table (explicit rules, then the defaults)."""
    lines = ["| command | treatment | how |", "|---|---|---|"]
    for rule in sorted(_RULES.values(), key=lambda r: (list(Support).index(r.support),
                                                         r.command)):
        lines.append(f"| {command_name(rule.command)} | {rule.support.value} | "
                     f"{rule.note} |")
    lines += [
        "| other NAV_* (16-99, e.g. VTOL_TAKEOFF, CONTINUE_AND_CHANGE_ALT, FOLLOW) | "
        "refused | a navigation command the planner cannot fly |",
        "| CONDITION_* (e.g. CONDITION_YAW, CONDITION_DELAY) | kept, not flown | "
        "conditions are not evaluated |",
        "| DO_*, camera, gimbal, gripper, parachute, servo, aux function ... | kept, not "
        "flown | a vehicle action, not a motion: kept for upload |",
        "| ids not in MAVLink (e.g. 116) | kept, not flown | named by number |",
    ]
    return "\n".join(lines)

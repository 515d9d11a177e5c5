"""ArduCopter flight modes: HEARTBEAT.custom_mode numbers and the behaviour each one flies here.

Numbers from ArduCopter/mode.h `enum class Number` (also pymavlink mavutil.mode_mapping_acm).
The simulator has no RC sticks, so the pilot-flown position modes (STABILIZE, ALT_HOLD, LOITER,
POSHOLD, BRAKE) hold position where they were entered; the others are not simulated and a
switch to them fails as an unknown mode does.
"""

from __future__ import annotations

from sitl.vehicle.flight.behaviour import Behaviour

STABILIZE, ACRO, ALT_HOLD, AUTO, GUIDED, LOITER, RTL, CIRCLE, LAND = 0, 1, 2, 3, 4, 5, 6, 7, 9
POSHOLD, BRAKE, SMART_RTL = 16, 17, 21

NAMES: dict[int, str] = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL",
    7: "CIRCLE", 9: "LAND", 11: "DRIFT", 13: "SPORT", 14: "FLIP", 15: "AUTOTUNE", 16: "POSHOLD",
    17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB", 20: "GUIDED_NOGPS", 21: "SMART_RTL",
    22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG", 25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL",
    28: "TURTLE",
}

# Copter mode number → the shared flight behaviour that flies it (GUIDED: FOLLOW, with the
# guided rules of copter.py; Behaviour.TAKEOFF is GUIDED while its take-off climbs).
BEHAVIOUR: dict[int, Behaviour] = {
    STABILIZE: Behaviour.HOLD, ALT_HOLD: Behaviour.HOLD, LOITER: Behaviour.HOLD,
    POSHOLD: Behaviour.HOLD, BRAKE: Behaviour.HOLD, AUTO: Behaviour.MISSION,
    GUIDED: Behaviour.FOLLOW, RTL: Behaviour.RTL, LAND: Behaviour.LAND,
}
# Modes that need a position estimate (Mode::requires_GPS() in ArduCopter/mode_*.h).
REQUIRES_POSITION = {AUTO, GUIDED, LOITER, RTL, POSHOLD, BRAKE}
# Modes that allow arming (Mode::allows_arming: RTL, LAND, AUTO (by default) do not).
ARMABLE = {STABILIZE, ALT_HOLD, GUIDED, LOITER, POSHOLD, BRAKE}
# What each behaviour reports when it was entered by the autopilot itself (failsafe, fence).
NUMBER_OF: dict[Behaviour, int] = {Behaviour.HOLD: LOITER, Behaviour.MISSION: AUTO,
                                   Behaviour.FOLLOW: GUIDED, Behaviour.TAKEOFF: GUIDED,
                                   Behaviour.RTL: RTL, Behaviour.LAND: LAND}

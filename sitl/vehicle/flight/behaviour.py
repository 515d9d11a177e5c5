"""The flight behaviours a simulated multicopter flies; each personality names its modes
after them (PX4 AUTO.LOITER and ArduCopter LOITER both fly HOLD)."""

from __future__ import annotations

from enum import Enum


class Behaviour(Enum):
    HOLD = "hold"                       # stay at a point (PX4 Hold, Copter LOITER/BRAKE…)
    TAKEOFF = "takeoff"                 # climb straight up, then hold (Copter: then follow)
    MISSION = "mission"                 # fly the stored plan (PX4 Mission, Copter AUTO)
    FOLLOW = "follow"                   # fly the ground station's targets (offboard, GUIDED)
    RTL = "rtl"                         # climb, return home, land
    LAND = "land"                       # descend where it is
    STICKS_POSITION = "sticks_position"  # MANUAL_CONTROL flown with position hold (PX4 POSCTL)
    STICKS_ALTITUDE = "sticks_altitude"  # MANUAL_CONTROL flown with altitude hold (PX4 ALTCTL)
    ORBIT = "orbit"                     # circle a point (PX4 Orbit)

    # members are singletons, equal only to themselves: hashed by identity (Enum hashes the
    # name in Python, paid at every set or dict look-up of a control period)
    __hash__ = object.__hash__


STICK_BEHAVIOURS = frozenset({Behaviour.STICKS_POSITION, Behaviour.STICKS_ALTITUDE})

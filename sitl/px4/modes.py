"""PX4 flight modes, their custom_mode encoding and which switches PX4 allows.

custom_mode = (sub_mode << 24) | (main_mode << 16) (PX4 px4_custom_mode.h; facts §1.2).
"""

from __future__ import annotations

from enum import Enum

from sitl.vehicle.flight.behaviour import Behaviour

MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO = 1, 2, 3, 4
MAIN_ACRO, MAIN_OFFBOARD, MAIN_STABILIZED, MAIN_RATTITUDE = 5, 6, 7, 8
SUB_READY, SUB_TAKEOFF, SUB_LOITER, SUB_MISSION, SUB_RTL, SUB_LAND = 1, 2, 3, 4, 5, 6
SUB_POSCTL_ORBIT = 1   # POSCTL's sub mode while PX4 flies an orbit (NAVIGATION_STATE_ORBIT)


class Mode(Enum):
    """Modes the simulated vehicle flies; value = (main_mode, sub_mode)."""

    POSCTL = (MAIN_POSCTL, 0)
    ALTCTL = (MAIN_ALTCTL, 0)
    ORBIT = (MAIN_POSCTL, SUB_POSCTL_ORBIT)
    OFFBOARD = (MAIN_OFFBOARD, 0)
    TAKEOFF = (MAIN_AUTO, SUB_TAKEOFF)
    LOITER = (MAIN_AUTO, SUB_LOITER)
    MISSION = (MAIN_AUTO, SUB_MISSION)
    RTL = (MAIN_AUTO, SUB_RTL)
    LAND = (MAIN_AUTO, SUB_LAND)

    # members are singletons, equal only to themselves: hashed by identity (Enum hashes the
    # name in Python, paid at every set or dict look-up of a control period)
    __hash__ = object.__hash__

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return (sub << 24) | (main << 16)

    @property
    def label(self) -> str:
        return self.name if self.value[0] != MAIN_AUTO else f"AUTO.{self.name}"

    @property
    def behaviour(self) -> Behaviour:
        """The shared flight behaviour this mode flies."""
        return BEHAVIOUR_OF[self]


# Each PX4 mode flies one shared behaviour, and each behaviour is one PX4 mode.
BEHAVIOUR_OF: dict[Mode, Behaviour] = {
    Mode.POSCTL: Behaviour.STICKS_POSITION, Mode.ALTCTL: Behaviour.STICKS_ALTITUDE,
    Mode.ORBIT: Behaviour.ORBIT, Mode.OFFBOARD: Behaviour.FOLLOW, Mode.TAKEOFF: Behaviour.TAKEOFF,
    Mode.LOITER: Behaviour.HOLD, Mode.MISSION: Behaviour.MISSION, Mode.RTL: Behaviour.RTL,
    Mode.LAND: Behaviour.LAND,
}
MODE_OF: dict[Behaviour, Mode] = {b: m for m, b in BEHAVIOUR_OF.items()}


_BY_PAIR = {m.value: m for m in Mode}
# Modes PX4 has that the simulator does not fly (attitude and rate stick modes).
_MANUAL_MAINS = {MAIN_MANUAL, MAIN_ACRO, MAIN_STABILIZED, MAIN_RATTITUDE}
# Modes that fly MANUAL_CONTROL's sticks (PX4: mode_req_manual_control).
STICK_MODES = frozenset({Mode.POSCTL, Mode.ALTCTL})


class ModeRequest(Enum):
    OK = 0
    NEEDS_RC = 1  # a real PX4 mode that cannot be entered without manual control
    UNKNOWN = 2


def decode_mode(main_mode: int, sub_mode: int) -> tuple[ModeRequest, Mode | None]:
    """Map DO_SET_MODE (p2 = main, p3 = sub) to a Mode.

    AUTO with sub_mode 0 or READY is taken as LOITER (PX4 enters its AUTO default).
    """
    if main_mode == MAIN_AUTO and sub_mode in (0, SUB_READY):
        return ModeRequest.OK, Mode.LOITER
    if main_mode != MAIN_AUTO and not (main_mode, sub_mode) == (MAIN_POSCTL, SUB_POSCTL_ORBIT):
        sub_mode = 0
    mode = _BY_PAIR.get((main_mode, sub_mode))
    if mode is not None:
        return ModeRequest.OK, mode
    if main_mode in _MANUAL_MAINS:
        return ModeRequest.NEEDS_RC, None
    return ModeRequest.UNKNOWN, None


def decode_custom_mode(custom_mode: int) -> tuple[ModeRequest, Mode | None]:
    """Map a SET_MODE custom_mode word to a Mode."""
    return decode_mode((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)

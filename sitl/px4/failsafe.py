"""Failsafes of the simulated PX4 on vehicle time: offboard loss, manual-control loss and
position loss (the land detector's automatic disarming is shared:
sitl.vehicle.flight.land_detector).

Each check decides and returns what should happen (a `Failsafe`); the autopilot that owns the
state carries it out.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

from sitl.vehicle.flight.target import TargetNed
from sitl.vehicle.params import ParamStore

from .modes import STICK_MODES, Mode


@dataclass(frozen=True)
class Failsafe:
    """A failsafe that fired: record `kind`, say `text` (MAV_SEVERITY_CRITICAL), then switch to
    `mode`, or disarm saying `disarm_reason` when `mode` is None."""

    kind: str
    text: str
    mode: Mode | None = None
    disarm_reason: str = ""


# The modes each check can fire in (it returns None in any other): the autopilot asks only
# the checks of the mode it flies.
OFFBOARD_LOSS_MODES = frozenset({Mode.OFFBOARD})
MANUAL_CONTROL_LOSS_MODES = STICK_MODES


def offboard_loss(params: ParamStore, mode: Mode, armed: bool, offboard_signal: bool) -> Failsafe | None:
    """Offboard signal older than COM_OF_LOSS_T (vehicle time) → COM_OBL_ACT."""
    if mode not in OFFBOARD_LOSS_MODES or not armed or offboard_signal:
        return None
    action = int(params["COM_OBL_ACT"])
    if action == -1:
        return None
    text = "Failsafe: offboard control lost"
    if action in (3, 4):
        return Failsafe("offboard", text, disarm_reason="Failsafe: terminate")
    return Failsafe("offboard", text, {0: Mode.LAND, 1: Mode.LOITER, 2: Mode.RTL}.get(action, Mode.LAND))


def manual_control_loss(params: ParamStore, mode: Mode, armed: bool, manual_signal: bool,
                        landed: bool) -> Failsafe | None:
    """Sticks silent for COM_RC_LOSS_T (vehicle time) in a stick-flown mode, in the air →
    NAV_RCL_ACT (1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm; 0 = no action)."""
    if mode not in MANUAL_CONTROL_LOSS_MODES or not armed or manual_signal or landed:
        return None
    action = int(params["NAV_RCL_ACT"])
    if action == 0:
        return None
    text = "Failsafe activated: manual control lost"
    if action in (5, 6):
        return Failsafe("manual control", text,
                        disarm_reason="Failsafe: terminate" if action == 5 else "Disarmed by failsafe")
    return Failsafe("manual control", text, {1: Mode.LOITER, 3: Mode.LAND}.get(action, Mode.RTL))


# Modes that need a global position (PX4 ModeUtil mode requirements: Hold, Takeoff, Mission,
# Return, Orbit, Position; Offboard needs a local position or velocity, which EKF2 loses with
# its aiding): position_loss's modes
POSITION_MODES = frozenset({Mode.LOITER, Mode.TAKEOFF, Mode.MISSION, Mode.RTL, Mode.ORBIT,
                            Mode.POSCTL, Mode.OFFBOARD})


def position_loss(mode: Mode, armed: bool, landed: bool, position_valid: bool) -> Failsafe | None:
    """Global position lost in a mode that needs it, in the air → Land, flown as Descend.

    PX4 Commander failsafe.cpp `checkModeFallback`: the intended mode cannot run, so the
    action is RTL; framework.cpp falls back from an action whose mode cannot run either (RTL
    and Land need a position) to Descend, reported as AUTO.LAND (px4_custom_mode.h), saying
    "Failsafe activated" (critical). The user may take over in a mode that can run (Altitude).
    """
    if not armed or landed or position_valid or mode not in POSITION_MODES:
        return None
    return Failsafe("position", "Failsafe activated\t", Mode.LAND)


def descend_blind(params: ParamStore, landed: bool) -> TargetNed | None:
    """PX4's Descend (FlightTaskDescend): no horizontal position: level (no horizontal
    acceleration), down at MPC_LAND_SPEED, drifting with the wind. None once on the ground."""
    if landed:
        return None
    return TargetNed(velocity_ned_m_s=(math.nan, math.nan, params["MPC_LAND_SPEED"]),
                     acceleration_ned_m_s2=(0.0, 0.0, math.nan))

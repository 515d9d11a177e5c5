"""Failsafes of the simulated PX4 on vehicle time: offboard loss and manual-control loss (the
land detector's automatic disarming is shared: sitl.vehicle.flight.land_detector).

Each check decides and returns what should happen (a `Failsafe`); the autopilot that owns the
state carries it out.
"""

from __future__ import annotations

from dataclasses import dataclass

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


def offboard_loss(params: ParamStore, mode: Mode, armed: bool, offboard_signal: bool) -> Failsafe | None:
    """Offboard signal older than COM_OF_LOSS_T (vehicle time) → COM_OBL_ACT."""
    if mode is not Mode.OFFBOARD or not armed or offboard_signal:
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
    if mode not in STICK_MODES or not armed or manual_signal or landed:
        return None
    action = int(params["NAV_RCL_ACT"])
    if action == 0:
        return None
    text = "Failsafe activated: manual control lost"
    if action in (5, 6):
        return Failsafe("manual control", text,
                        disarm_reason="Failsafe: terminate" if action == 5 else "Disarmed by failsafe")
    return Failsafe("manual control", text, {1: Mode.LOITER, 3: Mode.LAND}.get(action, Mode.RTL))

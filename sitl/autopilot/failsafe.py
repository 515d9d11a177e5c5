"""Failsafes of the simulated PX4: offboard loss and automatic disarming, on vehicle time."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .modes import STICK_MODES, Mode

if TYPE_CHECKING:
    from .autopilot import Autopilot


def offboard_loss(ap: Autopilot) -> None:
    """Offboard signal older than COM_OF_LOSS_T (vehicle time) → COM_OBL_ACT."""
    if ap.mode is Mode.OFFBOARD and ap.armed and not ap.offboard_signal:
        action = int(ap.params["COM_OBL_ACT"])
        if action == -1:
            return
        names = {0: Mode.LAND, 1: Mode.LOITER, 2: Mode.RTL}
        ap.failsafe_events.append((ap.now_s, "offboard"))
        ap.statustext(2, "Failsafe: offboard control lost")
        if action in (3, 4):
            ap.disarm("Failsafe: terminate")
        else:
            ap.set_mode(names.get(action, Mode.LAND))


def manual_control_loss(ap: Autopilot) -> None:
    """Sticks silent for COM_RC_LOSS_T (vehicle time) in a stick-flown mode, in the air →
    NAV_RCL_ACT (1 Hold, 2 Return, 3 Land, 5 Terminate, 6 Disarm; 0 = no action)."""
    if ap.mode not in STICK_MODES or not ap.armed or ap.manual_signal or ap.state.landed:
        return
    action = int(ap.params["NAV_RCL_ACT"])
    if action == 0:
        return
    ap.failsafe_events.append((ap.now_s, "manual control"))
    ap.statustext(2, "Failsafe activated: manual control lost")
    if action in (5, 6):
        ap.disarm("Failsafe: terminate" if action == 5 else "Disarmed by failsafe")
    else:
        ap.set_mode({1: Mode.LOITER, 3: Mode.LAND}.get(action, Mode.RTL))


def auto_disarm(ap: Autopilot) -> None:
    """Disarm after COM_DISARM_LAND s on the ground after a flight, COM_DISARM_PRFLT s before one."""
    s = ap.state
    if not ap.armed:
        return
    if not s.landed:
        if ap.landed_since_s is not None or not ap.airborne_since_arm:
            if ap.TAKEOFF_TEXT:
                ap.statustext(6, ap.TAKEOFF_TEXT)
        ap.airborne_since_arm = True
        ap.landed_since_s = None
        return
    if ap.landed_since_s is None:
        ap.landed_since_s = ap.now_s
        if ap.airborne_since_arm and ap.LANDING_TEXT:
            ap.statustext(6, ap.LANDING_TEXT)
    # Commander's wording: "Disarmed by %s\t" with arm_disarm_reason_str
    if ap.airborne_since_arm:
        limit = ap.params["COM_DISARM_LAND"]
        why = "Disarmed by landing\t"
    else:
        limit = ap.params["COM_DISARM_PRFLT"]
        why = "Disarmed by auto preflight disarming\t"
    if limit > 0 and ap.now_s - ap.landed_since_s >= limit:
        ap.disarm(why)

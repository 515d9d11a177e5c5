"""Failsafes of the simulated PX4: offboard loss and automatic disarming, on vehicle time."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .modes import Mode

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
    # Commander's wording: "Disarmed by %s" with arm_disarm_reason_str
    if ap.airborne_since_arm:
        limit = ap.params["COM_DISARM_LAND"]
        why = "Disarmed by landing"
    else:
        limit = ap.params["COM_DISARM_PRFLT"]
        why = "Disarmed by auto preflight disarming"
    if limit > 0 and ap.now_s - ap.landed_since_s >= limit:
        ap.disarm(why)

"""Failsafes of the simulated PX4 on vehicle time: offboard loss, manual-control loss and the
land detector's automatic disarming.

Each check decides and returns what should happen (a `Failsafe`, or the land detector's
`LandEvent`); the autopilot that owns the state carries it out.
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


@dataclass(frozen=True)
class LandEvent:
    """What one land-detector update found: a take-off or a landing just detected, and the
    automatic disarm due now ("" = none) with Commander's reason."""

    took_off: bool = False
    landed: bool = False
    disarm_reason: str = ""


class LandDetector:
    """PX4's land detector as Commander reads it, for automatic disarming: disarm after
    COM_DISARM_LAND s on the ground after a flight, COM_DISARM_PRFLT s before one."""

    def __init__(self) -> None:
        self.landed_since_s: float | None = None
        self.airborne_since_arm = False

    def armed(self) -> None:
        """A new arming: the next take-off and landing are this flight's."""
        self.airborne_since_arm = False
        self.landed_since_s = None

    def update(self, params: ParamStore, now_s: float, landed: bool) -> LandEvent:
        """One control period while armed, `landed` as the simulator reports it."""
        if not landed:
            took_off = self.landed_since_s is not None or not self.airborne_since_arm
            self.airborne_since_arm = True
            self.landed_since_s = None
            return LandEvent(took_off=took_off)
        just_landed = False
        if self.landed_since_s is None:
            self.landed_since_s = now_s
            just_landed = self.airborne_since_arm
        # Commander's wording: "Disarmed by %s\t" with arm_disarm_reason_str
        if self.airborne_since_arm:
            limit, why = params["COM_DISARM_LAND"], "Disarmed by landing\t"
        else:
            limit, why = params["COM_DISARM_PRFLT"], "Disarmed by auto preflight disarming\t"
        due = limit > 0 and now_s - self.landed_since_s >= limit
        return LandEvent(landed=just_landed, disarm_reason=why if due else "")

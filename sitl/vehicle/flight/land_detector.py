"""Take-off and landing detection on vehicle time, and the automatic disarm it leads to.

`LandDetector.update` decides and returns what happened (a `LandEvent`); the vehicle that owns
the state carries it out.
"""

from __future__ import annotations

from dataclasses import dataclass

from .tuning import Tuning

LANDED, PREFLIGHT = "landed", "preflight"   # LandEvent.disarm


@dataclass(frozen=True)
class LandEvent:
    """What one land-detector update found: a take-off or a landing just detected, and the
    automatic disarm due now: "" none, LANDED after a flight, PREFLIGHT before one (each
    personality words it)."""

    took_off: bool = False
    landed: bool = False
    disarm: str = ""


# the outcome of most periods, and of a take-off (shared: a LandEvent does not change)
NO_LAND_EVENT = LandEvent()
TOOK_OFF = LandEvent(took_off=True)


class LandDetector:
    """The land detector as the autopilot reads it, for automatic disarming: disarm after
    tuning.disarm_landed_s on the ground after a flight (PX4 COM_DISARM_LAND; Copter disarms
    once landed in LAND), tuning.disarm_preflight_s before one (PX4 COM_DISARM_PRFLT, Copter
    DISARM_DELAY)."""

    def __init__(self) -> None:
        self.landed_since_s: float | None = None
        self.airborne_since_arm = False

    def armed(self) -> None:
        """A new arming: the next take-off and landing are this flight's."""
        self.airborne_since_arm = False
        self.landed_since_s = None

    def update(self, tuning: Tuning, now_s: float, landed: bool) -> LandEvent:
        """One control period while armed, `landed` as the simulator reports it."""
        if not landed:
            took_off = self.landed_since_s is not None or not self.airborne_since_arm
            self.airborne_since_arm = True
            self.landed_since_s = None
            return TOOK_OFF if took_off else NO_LAND_EVENT
        just_landed = False
        if self.landed_since_s is None:
            self.landed_since_s = now_s
            just_landed = self.airborne_since_arm
        if self.airborne_since_arm:
            limit, why = tuning.disarm_landed_s, LANDED
        else:
            limit, why = tuning.disarm_preflight_s, PREFLIGHT
        due = limit > 0 and now_s - self.landed_since_s >= limit
        if not (just_landed or due):
            return NO_LAND_EVENT
        return LandEvent(landed=just_landed, disarm=why if due else "")

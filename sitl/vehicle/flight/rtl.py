"""Return to launch: climb to the return altitude if lower, fly home at it, land (PX4 RTL
with RTL_TYPE 0; ArduCopter RTL without its final loiter)."""

from __future__ import annotations

from enum import Enum

from .guidance import Guidance, Vec3, descend, goto, heading_to, horizontal_distance
from .tuning import Tuning


class RtlPhase(Enum):
    CLIMB = 1
    RETURN = 2
    LAND = 3


class Rtl:
    """Climb to the return altitude (tuning.rtl_alt_m) if lower, fly home at it, land."""

    def __init__(self, tuning: Tuning, position: Vec3, landed: bool = False) -> None:
        self.tuning = tuning
        self.altitude_m = max(-position[2], tuning.rtl_alt_m)
        self.phase = RtlPhase.CLIMB if -position[2] < self.altitude_m - 0.5 else RtlPhase.RETURN
        if landed:  # already landed (PX4 and Copter): RTL does not take off again
            self.phase = RtlPhase.LAND
        self.start = position

    def guidance(self, position: Vec3, yaw: float) -> Guidance:
        t = self.tuning
        home_high = (0.0, 0.0, -self.altitude_m)
        if self.phase is RtlPhase.CLIMB:
            target = (self.start[0], self.start[1], -self.altitude_m)
            if abs(position[2] - target[2]) <= t.altitude_acceptance_m:
                self.phase = RtlPhase.RETURN
            return Guidance(target, yaw, t.cruise_speed_m_s, t.up_speed_m_s, t.down_speed_m_s)
        if self.phase is RtlPhase.RETURN:
            if horizontal_distance(position, home_high) <= 1.0:
                self.phase = RtlPhase.LAND
            else:
                return goto(t, home_high, heading_to(position, home_high, yaw))
        return descend(t, (0.0, 0.0, 0.0), position, yaw)

"""Which Autopilot implementation a vehicle gets, from its HEARTBEAT.autopilot.

Vehicles that are neither PX4 nor ArduPilot (MAV_AUTOPILOT_GENERIC, e.g. MAVSDK's
autopilot server) get the PX4 behaviour, as MAVSDK does.
"""

from __future__ import annotations

from mavplan.link._mavlink import mavlink
from mavplan.link.ardupilot import ArduPilot
from mavplan.link.autopilot import Autopilot
from mavplan.link.px4 import Px4


def autopilot_class(autopilot_type: int) -> type[Autopilot]:
    """The Autopilot subclass for a HEARTBEAT.autopilot value (MAV_AUTOPILOT)."""
    return ArduPilot if autopilot_type == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA else Px4

"""Which Autopilot implementation a vehicle gets, from its HEARTBEAT.autopilot."""

from __future__ import annotations

from typing import Any

from mavplan.link._mavlink import mavlink
from mavplan.link.ardupilot import ArduPilot
from mavplan.link.autopilot import Autopilot
from mavplan.link.commands import CommandSender
from mavplan.link.px4 import Px4


def autopilot_for(session: Any, commands: CommandSender | None = None) -> Autopilot:
    """The Autopilot for the session's vehicle, chosen from its HEARTBEAT.autopilot.
    Cached on the session, so `session.autopilot` is always the same object."""
    cached = getattr(session, "_autopilot_cache", None)
    if cached is not None and commands is None:
        return cached
    vehicle = session.vehicle
    implementation = ArduPilot if vehicle.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA \
        else Px4
    autopilot: Autopilot = implementation(session, commands)
    if commands is None:
        session._autopilot_cache = autopilot  # type: ignore[attr-defined]
    return autopilot

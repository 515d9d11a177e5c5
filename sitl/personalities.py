"""The one place that picks an autopilot personality by name.

sitl.vehicle knows no personality; sitl.px4 and sitl.ardupilot each declare theirs. A
personality loads on first use, so the command-line parser stays light.
"""

from __future__ import annotations

from sitl.vehicle.server import Personality

AUTOPILOTS = ("px4", "ardupilot")


def personality(name: str) -> Personality:
    """The vehicle class and parameter table of personality `name` ("px4" or "ardupilot")."""
    if name == "px4":
        from sitl.px4.autopilot import Autopilot
        from sitl.px4.params import Px4Params
        return Personality(name, Autopilot, Px4Params)
    if name == "ardupilot":
        from sitl.ardupilot.copter import Copter
        from sitl.ardupilot.params import CopterParams
        return Personality(name, Copter, CopterParams)
    raise ValueError(f"--autopilot must be one of {', '.join(AUTOPILOTS)}, not {name[:40]!r}")

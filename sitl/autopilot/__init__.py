"""The MAVLink vehicle on top of the sitl.core simulator: the PX4 personality and the machinery
every personality shares (transport, signing, telemetry, parameter and mission stores, mission
protocol, failsafes, geofence); sitl.ardupilot adds the ArduPilot Copter personality.

`Sitl(SitlConfig(...)).start()` runs it in a thread (tests, `mavplan demo`); `python -m sitl`
runs it in the foreground.
"""

from __future__ import annotations

from typing import Any

__all__ = ["Sitl", "SitlConfig"]


def __getattr__(name: str) -> Any:
    # The server (and pymavlink) load on first use, so `sitl.autopilot.geo` and the
    # command-line parser stay light.
    if name in __all__:
        from sitl.autopilot import server
        return getattr(server, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

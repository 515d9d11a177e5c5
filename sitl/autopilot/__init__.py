"""A PX4-personality MAVLink autopilot on top of the sitl.core simulator.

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

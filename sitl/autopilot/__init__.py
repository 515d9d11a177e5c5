"""A PX4-personality MAVLink autopilot on top of the sitl.core simulator.

`Sitl(SitlConfig(...)).start()` runs it in a thread (tests, `mavplan demo`); `python -m sitl`
runs it in the foreground.
"""

from sitl.autopilot.server import Sitl, SitlConfig

__all__ = ["Sitl", "SitlConfig"]

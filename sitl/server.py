"""`Sitl`: the simulator server with its vehicles' personality chosen by name.

`Sitl(SitlConfig(...)).start()` runs it in a thread (tests, `mavplan demo`); `python -m sitl`
runs it in the foreground. The loop itself is sitl.vehicle.server.Server.
"""

from __future__ import annotations

from sitl.personalities import AUTOPILOTS, personality
from sitl.vehicle.server import CONTROL_DT_S, DEFAULT_HOME, Server, SitlConfig

__all__ = ["AUTOPILOTS", "CONTROL_DT_S", "DEFAULT_HOME", "Sitl", "SitlConfig", "personality"]


class Sitl(Server):
    """The server flying `config.vehicles` vehicles of personality `config.autopilot`."""

    def __init__(self, config: SitlConfig) -> None:
        super().__init__(config, personality(config.autopilot))

"""Start-up defaults of the simulated autopilot, kept apart from the server so the command
line can show them without loading pymavlink."""

from __future__ import annotations

# PX4 SITL's standard ports: 14540 for offboard APIs (MAVSDK), 14550 for ground stations.
DEFAULT_ENDPOINTS = ("udpout://127.0.0.1:14540", "udpout://127.0.0.1:14550")

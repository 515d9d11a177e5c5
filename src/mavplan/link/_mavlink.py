"""pymavlink import with MAVLink 2 forced (mission_type and signing need it).

Every module in link/ imports `mavutil` and `mavlink` (the ardupilotmega dialect, a
superset of common) from here, so the wire protocol is chosen in one place.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402

if mavutil.mavlink.WIRE_PROTOCOL_VERSION != "2.0":  # imported earlier without MAVLINK20
    os.environ["MAVLINK20"] = "1"
    mavutil.set_dialect("ardupilotmega")

mavlink = mavutil.mavlink

__all__ = ["mavutil", "mavlink"]

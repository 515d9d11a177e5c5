"""A Copter that streams nothing unasked (every SR0_* group at 0 Hz, ArduCopter's own
default): a raw pymavlink connection that asks nothing hears only HEARTBEAT, while mavplan's
link asks with REQUEST_DATA_STREAM, as MAVProxy does, and gets what a flight reads."""

from __future__ import annotations

import time

from pymavlink import mavutil

from mavplan.demo import start_sitl
from mavplan.link.connection import Connection
from mavplan.link.preflight import wait_telemetry

SILENT_COPTER = {name: 0 for name in ("SR0_EXT_STAT", "SR0_RC_CHAN", "SR0_POSITION",
                                      "SR0_EXTRA1", "SR0_EXTRA2", "SR0_EXTRA3")}


def test_a_silent_copter_sends_nothing_to_a_client_that_asks_nothing() -> None:
    with start_sitl(speed=1.0, autopilot="ardupilot", params=SILENT_COPTER) as sitl:
        port = sitl.url.rsplit(":", 1)[1]
        link = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=250)
        try:
            seen: set[str] = set()
            deadline = time.monotonic() + 1.5
            while time.monotonic() < deadline:
                link.mav.heartbeat_send(6, 8, 0, 0, 0)   # a GCS heartbeat: no request
                message = link.recv_match(blocking=True, timeout=0.1)
                if message is not None:
                    seen.add(message.get_type())
        finally:
            link.close()
    assert "HEARTBEAT" in seen
    assert not seen & {"LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "SYS_STATUS", "ATTITUDE"}


def test_mavplan_asks_a_silent_copter_for_the_telemetry_a_flight_reads() -> None:
    with start_sitl(speed=1.0, autopilot="ardupilot", params=SILENT_COPTER) as sitl, \
            Connection(sitl.url) as connection:
        vehicle = connection.wait_vehicle(5.0)
        wait_telemetry(vehicle, vehicle.clock, timeout_s=5.0)
        start_s = time.monotonic()
        first = vehicle.telemetry.fresh_stamps
        time.sleep(1.0)
        stamps_per_s = (vehicle.telemetry.fresh_stamps - first) / (time.monotonic() - start_s)
    assert vehicle.autopilot.name == "ArduPilot"
    for name in ("SYS_STATUS", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE"):
        assert vehicle.latest(name) is not None, name
    # POSITION and EXTRA1 asked at 25 Hz (messages of one simulator tick share a stamp)
    assert 20 < stamps_per_s < 60

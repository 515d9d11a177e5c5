"""Transports (tcpin://, udpout:// answering whoever talks, several links at once) and the
default telemetry set with simulated timestamps."""

from __future__ import annotations

import os
import socket

import pytest
from sitl_ap_helpers import gcs_for, running_sitl, wait_until

from sitl.vehicle.transport import parse_endpoint

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402
# The MAVLink 2 dialect itself: mavutil.mavlink is whichever dialect an earlier import chose
# (pymavlink.mavwp imported without MAVLINK20 picks MAVLink 1, whose COMMAND_ACK lacks target_system)
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402


def test_endpoint_parsing() -> None:
    assert str(parse_endpoint("udpin://:14540")) == "udpin://0.0.0.0:14540"
    assert parse_endpoint("tcpin://127.0.0.1:5760").port == 5760
    for bad in ("udp://127.0.0.1:1", "udpout://127.0.0.1", "udpout://127.0.0.1:0", "tcpin://h:99999"):
        with pytest.raises(ValueError):
            parse_endpoint(bad)


def test_tcpin_and_udpout_links_together() -> None:
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(3.0)
    out_port = listener.getsockname()[1]
    try:
        with running_sitl(speed=2.0, endpoints=["tcpin://127.0.0.1:0", f"udpout://127.0.0.1:{out_port}"]) as sitl:
            # udpout: the vehicle transmits to its target at once...
            data, vehicle_addr = listener.recvfrom(512)
            assert data[0] == 0xFD
            # ...and a client at that address (like MAVSDK on udpin://:14540) is answered
            parser = mavlink2.MAVLink(None)
            client = mavlink2.MAVLink(None, srcSystem=245, srcComponent=190)
            listener.sendto(client.command_long_encode(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0).pack(client), vehicle_addr)
            got = None
            for _ in range(200):
                for m in parser.parse_buffer(listener.recvfrom(2048)[0]) or []:
                    if m.get_type() == "COMMAND_ACK":
                        got = m
                if got:
                    break
            assert got is not None and got.result == 0 and got.target_system == 245
            # tcpin: a pymavlink TCP client gets the same vehicle
            tcp = mavutil.mavlink_connection(f"tcp:127.0.0.1:{sitl.ports[0]}", source_system=255)
            try:
                tcp.mav.heartbeat_send(6, 8, 0, 0, 0)
                hb = tcp.recv_match(type="HEARTBEAT", blocking=True, timeout=3)
                assert hb is not None and hb.autopilot == 12 and hb.type == 2
                tcp.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
                pv = tcp.recv_match(type="PARAM_VALUE", blocking=True, timeout=3)
                assert pv is not None and pv.param_value == pytest.approx(2.5)
            finally:
                tcp.close()
    finally:
        listener.close()


def test_default_telemetry_and_battery_drain() -> None:
    with running_sitl(speed=20.0) as sitl, gcs_for(sitl) as gcs:
        seen: dict[str, object] = {}
        wanted = {"HEARTBEAT", "SYS_STATUS", "GPS_RAW_INT", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED",
                  "ATTITUDE", "ATTITUDE_QUATERNION", "EXTENDED_SYS_STATE", "HOME_POSITION", "BATTERY_STATUS",
                  "VFR_HUD", "SYSTEM_TIME", "MISSION_CURRENT"}
        wait_until(lambda: wanted <= seen.keys() or seen.update(
            {m.get_type(): m for m in [gcs.recv(list(wanted), 0.5)] if m is not None}), 10, step_s=0)
        sys_status = seen["SYS_STATUS"]
        for bit in (1, 2, 4, 32):  # gyro, accel, mag, GPS: present, enabled, healthy
            assert sys_status.onboard_control_sensors_present & bit
            assert sys_status.onboard_control_sensors_health & bit
        # PX4 streams GPS_RAW_INT at 1 Hz from boot; the fix comes 0.5 s after it
        assert gcs.recv("GPS_RAW_INT", 3, lambda m: m.fix_type >= 3) is not None
        assert seen["EXTENDED_SYS_STATE"].landed_state == 1  # on the ground
        boot_ms = seen["SYSTEM_TIME"].time_boot_ms
        assert abs(boot_ms / 1000.0 - sitl.autopilot.now_s) < 2.0  # simulated time, not wall time
        wait_until(lambda: sitl.autopilot.prearm_ok, 3)
        assert gcs.command(400, 1).result == 0
        assert gcs.command(22, *([float("nan")] * 7)).result == 0
        first = gcs.recv("BATTERY_STATUS", 3)
        wait_until(lambda: sitl.autopilot.now_s > 30, 15)
        later = gcs.recv("BATTERY_STATUS", 3)
        assert later.current_consumed > first.current_consumed > 0
        assert later.voltages[0] < first.voltages[0] and later.battery_remaining <= first.battery_remaining
        assert gcs.recv("POSITION_TARGET_LOCAL_NED", 3) is not None  # the setpoint in use

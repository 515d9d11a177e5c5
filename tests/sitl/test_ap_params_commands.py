"""Parameters (PX4 byte-wise INT32), message intervals, modes and command results."""

from __future__ import annotations

import math
import struct

import pytest
from sitl_ap_helpers import gcs_for, running_sitl, wait_until

from sitl.px4.modes import Mode, ModeRequest, decode_custom_mode, decode_mode
from sitl.px4.params import MAV_PARAM_TYPE_INT32, MAV_PARAM_TYPE_REAL32, Px4Params


def _name(msg) -> str:
    raw = msg.param_id
    return raw.decode() if isinstance(raw, bytes) else raw


def test_custom_mode_encoding_matches_px4() -> None:
    assert {m.label: m.custom_mode for m in Mode} == {
        "POSCTL": 196608, "ALTCTL": 131072, "ORBIT": 16973824, "OFFBOARD": 393216, "AUTO.TAKEOFF": 33816576, "AUTO.LOITER": 50593792,
        "AUTO.MISSION": 67371008, "AUTO.RTL": 84148224, "AUTO.LAND": 100925440}
    assert decode_custom_mode(67371008) == (ModeRequest.OK, Mode.MISSION)
    assert decode_mode(1, 0) == (ModeRequest.NEEDS_RC, None)      # MANUAL: attitude sticks
    assert decode_mode(3, 1) == (ModeRequest.OK, Mode.ORBIT)        # POSCTL sub mode ORBIT
    assert decode_mode(2, 7) == (ModeRequest.OK, Mode.ALTCTL)
    assert decode_mode(9, 0) == (ModeRequest.UNKNOWN, None)


def test_parameter_round_trip() -> None:
    with running_sitl(speed=2.0) as sitl, gcs_for(sitl) as gcs:
        gcs.mav.param_request_list_send(1, 1)
        table = {}
        while len(table) < len(Px4Params()):
            msg = gcs.recv("PARAM_VALUE", 2.0)
            assert msg is not None
            table[_name(msg)] = msg
        assert {m.param_count for m in table.values()} == {len(table)}
        assert sorted(m.param_index for m in table.values()) == list(range(len(table)))
        obl = table["COM_OBL_ACT"]
        assert obl.param_type == MAV_PARAM_TYPE_INT32
        assert struct.unpack("<i", struct.pack("<f", obl.param_value))[0] == 0
        assert table["MIS_TAKEOFF_ALT"].param_type == MAV_PARAM_TYPE_REAL32
        assert table["MIS_TAKEOFF_ALT"].param_value == pytest.approx(2.5)

        # INT32 byte-wise (as MAVSDK/QGC do for PX4), REAL32 as a float
        wire = struct.unpack("<f", struct.pack("<i", 2))[0]
        gcs.mav.param_set_send(1, 1, b"COM_OBL_ACT", wire, MAV_PARAM_TYPE_INT32)
        echo = gcs.recv("PARAM_VALUE", 2.0, lambda m: _name(m) == "COM_OBL_ACT")
        assert struct.unpack("<i", struct.pack("<f", echo.param_value))[0] == 2
        assert sitl.autopilot.params["COM_OBL_ACT"] == 2
        gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 7.5, MAV_PARAM_TYPE_REAL32)
        assert gcs.recv("PARAM_VALUE", 2.0, lambda m: _name(m) == "MIS_TAKEOFF_ALT").param_value == 7.5
        gcs.mav.param_request_read_send(1, 1, b"MIS_TAKEOFF_ALT", -1)
        assert gcs.recv("PARAM_VALUE", 2.0, lambda m: _name(m) == "MIS_TAKEOFF_ALT").param_value == 7.5
        index = table["NAV_ACC_RAD"].param_index
        gcs.mav.param_request_read_send(1, 1, b"", index)
        # (a changed parameter is announced once more, as PX4 does: skip that repeat)
        answer = gcs.recv("PARAM_VALUE", 2.0, lambda m: _name(m) not in ("COM_OBL_ACT",
                                                                         "MIS_TAKEOFF_ALT"))
        assert _name(answer) == "NAV_ACC_RAD" and answer.param_index == index
        gcs.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", float("nan"), MAV_PARAM_TYPE_REAL32)
        assert gcs.recv("PARAM_VALUE", 2.0, lambda m: _name(m) == "MIS_TAKEOFF_ALT").param_value == 7.5

        # the parameter changes behaviour: take-off goes to 7.5 m
        wait_until(lambda: sitl.autopilot.prearm_ok, 5)
        assert gcs.command(400, 1).result == 0
        assert gcs.command(22, *([math.nan] * 7)).result == 0
        wait_until(lambda: sitl.autopilot.mode is Mode.LOITER, 15)
        assert -sitl.autopilot.state.position_ned_m[2] == pytest.approx(7.5, abs=0.45)


def _rate_hz(gcs, msg_type: str, n: int) -> float:
    """Rate in vehicle time (from time_boot_ms) over n messages."""
    stamps = []
    while len(stamps) < n:
        msg = gcs.recv(msg_type, 3.0)
        assert msg is not None, msg_type
        stamps.append(msg.time_boot_ms)
    return (n - 1) / ((stamps[-1] - stamps[0]) / 1000.0)


def test_message_intervals() -> None:
    with running_sitl(speed=4.0) as sitl, gcs_for(sitl) as gcs:
        assert _rate_hz(gcs, "ATTITUDE", 16) == pytest.approx(15.0, rel=0.05)      # PX4 normal link
        assert gcs.command(511, 30, 1e6 / 50).result == 0
        gcs.recv("ATTITUDE", 1.0)
        assert _rate_hz(gcs, "ATTITUDE", 26) == pytest.approx(50.0, rel=0.05)
        assert gcs.command(511, 32, 500_000).result == 0                          # LOCAL_POSITION_NED 2 Hz
        gcs.recv("LOCAL_POSITION_NED", 1.0)
        assert _rate_hz(gcs, "LOCAL_POSITION_NED", 5) == pytest.approx(2.0, rel=0.05)
        assert gcs.command(511, 30, -1).result == 0                               # off
        gcs.recv("HEARTBEAT", 1.0)
        assert gcs.recv("ATTITUDE", 1.0) is None
        assert gcs.command(511, 30, 0).result == 0                                # back to default
        assert _rate_hz(gcs, "ATTITUDE", 11) == pytest.approx(15.0, rel=0.05)
        assert gcs.command(510, 30).result == 0
        assert gcs.recv("MESSAGE_INTERVAL", 2.0).interval_us == 66_667
        assert gcs.command(511, 9999, 1000).result == 2                           # unknown id: DENIED


def test_command_results_and_requests() -> None:
    with running_sitl(speed=4.0, params={"COM_RC_LOSS_T": 60.0}) as sitl, gcs_for(sitl) as gcs:
        ack = gcs.command(512, 148)
        assert ack.result == 0 and ack.target_system == 255 and ack.target_component == 190
        version = gcs.recv("AUTOPILOT_VERSION", 2.0)
        assert version.capabilities & 4  # MAV_PROTOCOL_CAPABILITY_MISSION_INT
        assert not version.capabilities & 32  # no MAVLink-FTP
        assert gcs.command(520, 1).result == 0 and gcs.recv("AUTOPILOT_VERSION", 2.0) is not None
        assert gcs.command(512, 242).result == 0
        home = gcs.recv("HOME_POSITION", 2.0)
        assert (home.latitude, home.longitude, home.altitude) == (473977420, 85455940, 488000)
        assert gcs.command(31000).result == 3                    # unknown command: UNSUPPORTED
        assert gcs.command(176, 1, 1, 0).result == 1             # MANUAL: needs RC
        assert gcs.command(176, 1, 4, 4).result == 1             # MISSION without a mission
        assert gcs.command(176, 1, 12, 0).result == 1            # no such mode
        assert gcs.command(400, 0).result == 0                   # disarm while disarmed
        wait_until(lambda: sitl.autopilot.prearm_ok, 5)
        assert gcs.command(400, 1).result == 0
        assert gcs.command(22, *([math.nan] * 7)).result == 0
        wait_until(lambda: sitl.autopilot.mode is Mode.LOITER, 10)
        assert gcs.command(400, 0).result == 1                   # disarm in the air: refused
        assert gcs.command(176, 129, 3, 0).result == 1           # POSCTL without sticks: refused
        gcs.mav.manual_control_send(1, 0, 0, 500, 0, 0)          # centred sticks, heard for 60 s
        for mode, params in ((Mode.POSCTL, (129, 3, 0)), (Mode.RTL, (129, 4, 5)), (Mode.LOITER, (129, 4, 3))):
            assert gcs.command(176, *params).result == 0
            assert gcs.recv("HEARTBEAT", 2, lambda m, c=mode.custom_mode: m.custom_mode == c
                            and m.base_mode & 129 == 129) is not None
        # DO_REPOSITION 10 m north at 6 m relative (COMMAND_INT, GLOBAL_INT frame)
        lat, lon, _ = sitl.autopilot.home.to_geodetic(10.0, 0.0, 0.0)
        gcs.mav.command_int_send(1, 1, 6, 192, 0, 0, -1, 1, 0, math.nan, int(lat * 1e7), int(lon * 1e7), 6.0)
        assert gcs.recv("COMMAND_ACK", 2, lambda m: m.command == 192).result == 0
        wait_until(lambda: abs(sitl.autopilot.state.position_ned_m[0] - 10.0) < 0.5, 15)
        gcs.mav.timesync_send(0, 12345)
        sync = gcs.recv("TIMESYNC", 2.0, lambda m: m.ts1 == 12345)
        assert sync.tc1 == pytest.approx(sitl.autopilot.now_s * 1e9, abs=2e9)
        # MAVLink FTP is refused with a NAK so clients fall back to PARAM_REQUEST_LIST
        payload = [7, 0, 0, 4] + [0] * 247  # seq 7, OpenFileRO
        gcs.mav.file_transfer_protocol_send(0, 1, 1, payload)
        nak = gcs.recv("FILE_TRANSFER_PROTOCOL", 2.0)
        assert nak.payload[3] == 129 and nak.payload[5] == 4 and nak.payload[0] == 7
        assert gcs.command(21).result == 0
        wait_until(lambda: not sitl.autopilot.armed, 30)         # landed, then auto-disarm

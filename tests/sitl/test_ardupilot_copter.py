"""The ArduPilot Copter personality over MAVLink: identity and modes as pymavlink reads them,
ArduPilot's arming and mode refusals, GUIDED take-off and setpoint rules, GUID_TIMEOUT,
parameters in ArduPilot units, item 0 = home, and AUTO flying a mission to its end."""

from __future__ import annotations

import math

import pytest
from sitl_ap_helpers import gcs_for, running_sitl, wait_until

from sitl.ardupilot.guided import decode

SPEED = 20.0
HOME = (-35.363262, 149.165237, 584.0)   # ArduPilot SITL's CMAC home


def _ardupilot(**kwargs):  # type: ignore[no-untyped-def]
    from sitl.vehicle.geo import Home
    return running_sitl(autopilot="ardupilot", speed=SPEED, home=Home(*HOME), **kwargs)


def _wait_statustext(sitl, text: str, timeout_s: float = 5.0) -> None:  # type: ignore[no-untyped-def]
    wait_until(lambda: any(text in t for _, _, t in list(sitl.autopilot.statustexts)), timeout_s)


def test_heartbeat_identity_and_mode_names() -> None:
    from pymavlink import mavutil
    with _ardupilot() as sitl, gcs_for(sitl) as gcs:
        hb = gcs.recv("HEARTBEAT", 3.0, lambda m: m.get_srcSystem() == 1)
        assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.type == 2
        assert hb.custom_mode == 0 and gcs.conn.flightmode == "STABILIZE"
        assert gcs.command(176, 1, 4).result == 0      # DO_SET_MODE p2 = GUIDED
        gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == 4)
        assert gcs.conn.flightmode == "GUIDED"
        gcs.conn.set_mode("LOITER")                    # mode number from pymavlink's Copter table
        assert gcs.recv("COMMAND_ACK", 3.0, lambda m: m.command == 176).result == 0
        gcs.recv("HEARTBEAT", 3.0, lambda m: m.custom_mode == 5)
        assert gcs.conn.flightmode == "LOITER"
        assert gcs.command(176, 1, 99).result == 4     # unknown mode: MAV_RESULT_FAILED


def test_arming_refusals_in_ardupilot_wording_and_params_in_its_units() -> None:
    with _ardupilot() as sitl, gcs_for(sitl) as gcs:
        wait_until(lambda: sitl.autopilot.gps_fix, 3.0)
        assert gcs.command(176, 1, 6).result == 0      # RTL
        ack = gcs.command(400, 1)
        assert ack.result == 4
        _wait_statustext(sitl, "Arm: Mode not armable")
        gcs.mav.param_request_read_send(1, 1, b"WPNAV_SPEED", -1)
        value = gcs.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == "WPNAV_SPEED")
        assert value.param_value == 1000.0             # cm/s
        gcs.mav.param_set_send(1, 1, b"ANGLE_MAX", 4500.0, 4)   # int16 sent as a plain float
        value = gcs.recv("PARAM_VALUE", 3.0, lambda m: m.param_id == "ANGLE_MAX")
        assert value.param_value == 4500.0 and value.param_type == 4
        assert sitl.autopilot.tuning.tilt_max_deg == 45.0       # centidegrees → degrees
        assert sitl.autopilot.tuning.cruise_speed_m_s == pytest.approx(10.0)   # cm/s → m/s


def test_guided_takeoff_setpoints_and_guid_timeout() -> None:
    with _ardupilot(params={"GUID_TIMEOUT": 1.0}) as sitl, gcs_for(sitl) as gcs:
        ap = sitl.autopilot
        assert gcs.command(22, 0, 0, 0, 0, 0, 0, 5.0).result == 4   # not GUIDED / not armed
        wait_until(lambda: ap.gps_fix, 3.0)
        assert gcs.command(176, 1, 4).result == 0
        assert gcs.command(400, 1).result == 0
        assert gcs.command(22, 0, 0, 0, 0, 0, 0, 5.0).result == 0
        wait_until(lambda: -ap.state.position_ned_m[2] > 4.85 and ap.behaviour.name == "FOLLOW", 10.0)
        gcs.drain()
        assert gcs.command(22, 0, 0, 0, 0, 0, 0, 5.0).result == 4   # already flying
        # position only (mask 0x0DF8): followed and never times out
        gcs.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x0DF8, 4.0, 0.0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0)
        wait_until(lambda: abs(ap.state.position_ned_m[0] - 4.0) < 0.2, 10.0)
        t0 = ap.now_s
        wait_until(lambda: ap.now_s - t0 > 2.0, 5.0)
        assert ap.follow_target is not None
        # velocity only (0x0DC7): followed, then stopped after GUID_TIMEOUT (1 s)
        gcs.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x0DC7, 0, 0, 0, 0.0, 2.0, 0.0, 0, 0, 0, 0, 0)
        wait_until(lambda: ap.state.velocity_ned_m_s[1] > 1.0, 5.0)
        wait_until(lambda: ap.follow_target is None, 5.0)
        wait_until(lambda: abs(ap.state.velocity_ned_m_s[1]) < 0.1, 10.0)
        assert ap.state.position_ned_m[1] > 1.0
        assert ap.custom_mode == 4


def test_type_mask_rules() -> None:
    here, yaw = (1.0, 2.0, -3.0), math.pi / 2
    ok, _ = decode(1, 0x0DF8, (5, 6, -7), (0, 0, 0), (0, 0, 0), 0, 0, here, yaw)
    assert ok.position_ned_m == (5, 6, -7) and math.isnan(ok.velocity_ned_m_s[0])
    # one bit of a group ignores the whole group: vx given without vy, vz → pos only
    partial, _ = decode(1, 0x0DF8 & ~0x08, (5, 6, -7), (1, 0, 0), (0, 0, 0), 0, 0, here, yaw)
    assert math.isnan(partial.velocity_ned_m_s[0])
    none, why = decode(1, 0x0FFF, (0, 0, 0), (0, 0, 0), (0, 0, 0), 0, 0, here, yaw)
    assert none is None and "combination" in why
    pos_acc, _ = decode(1, 0x0C38, (0, 0, 0), (0, 0, 0), (1, 0, 0), 0, 0, here, yaw)
    assert pos_acc is None                            # pos + accel: not accepted, stop
    body, _ = decode(9, 0x0DF8, (1, 0, 0), (0, 0, 0), (0, 0, 0), 0, 0, here, yaw)
    assert body.position_ned_m == pytest.approx((1.0, 3.0, -3.0))   # offset, rotated by yaw
    assert decode(3, 0x0DF8, (0, 0, 0), (0, 0, 0), (0, 0, 0), 0, 0, here, yaw)[0] is None


MISSION = [  # (command, frame, p1, p2, lat offset m N, lon offset m E, z)
    (22, 3, 0, 0, 0, 0, 8.0),
    (16, 3, 2.0, 1.0, 30, 0, 8.0),        # hold 2 s, acceptance radius 1 m
    (178, 2, 0, 3.0, 0, 0, 0),            # DO_CHANGE_SPEED 3 m/s
    (82, 3, 0, 0, 30, 30, 10.0),          # spline: passed without a stop
    (19, 3, 3.0, 0, 0, 30, 10.0),         # loiter 3 s
    (20, 2, 0, 0, 0, 0, 0),               # RTL
]


def test_item0_home_upload_download_and_auto_to_the_end() -> None:
    from sitl.vehicle.geo import Home
    home = Home(*HOME)
    with _ardupilot(params={"RTL_ALT": 1000}) as sitl, gcs_for(sitl) as gcs:
        ap = sitl.autopilot
        gcs.mav.mission_request_list_send(1, 1, 0)
        assert gcs.recv("MISSION_COUNT", 3.0).count == 1    # just home
        items = [(16, 0, 0, 0, HOME[0], HOME[1], 0.0)]      # item 0: overwritten by the vehicle's home
        for cmd, frame, p1, p2, n, e, z in MISSION:
            lat, lon, _ = home.to_geodetic(n, e, 0.0) if (n, e) != (0, 0) else (0.0, 0.0, 0.0)
            items.append((cmd, frame, p1, p2, lat, lon, z))
        gcs.mav.mission_count_send(1, 1, len(items), 0)
        while True:
            req = gcs.recv(["MISSION_REQUEST_INT", "MISSION_ACK"], 3.0)
            assert req is not None
            if req.get_type() == "MISSION_ACK":
                assert req.type == 0
                break
            cmd, frame, p1, p2, lat, lon, z = items[req.seq]
            gcs.mav.mission_item_int_send(1, 1, req.seq, frame, cmd, 0, 1, p1, p2, 0, 0,
                                          int(lat * 1e7), int(lon * 1e7), z, 0)
        gcs.mav.mission_request_int_send(1, 1, 0, 0)
        item0 = gcs.recv("MISSION_ITEM_INT", 3.0)
        assert (item0.frame, item0.command, item0.z) == (0, 16, pytest.approx(HOME[2]))
        wait_until(lambda: ap.gps_fix, 3.0)
        assert gcs.command(176, 1, 4).result == 0
        assert gcs.command(400, 1).result == 0
        assert gcs.command(300, 1, 0).result == 2            # MISSION_START needs p1 = p2 = 0
        assert gcs.command(300, 0, 0).result == 0
        assert ap.custom_mode == 3
        last = len(items) - 1
        wait_until(lambda: any(seq == last for _, seq in ap.reached_events), 60.0, step_s=0.1)
        reached = [seq for _, seq in ap.reached_events]
        assert reached[:2] == [1, 2] and 4 in reached and 5 in reached
        times = dict((seq, t) for t, seq in ap.reached_events)
        assert times[5] - times[4] >= 3.0                     # NAV_LOITER_TIME held 3 s
        wait_until(lambda: not ap.armed, 30.0, step_s=0.1)    # RTL lands at home and disarms
        n, e, _ = ap.state.position_ned_m
        assert math.hypot(n, e) < 1.0
        # AP_Mission's words: each command as it starts, "Reached command #" for the
        # waypoints and the timed loiter, and nothing at the end (PX4's "Mission finished")
        texts = [text for _, _, text in list(ap.statustexts)]
        started = [t for t in texts if t.startswith("Mission: ")]
        assert started[:2] == ["Mission: 1 Takeoff", "Mission: 2 WP"], started
        assert {"Reached command #2", "Reached command #5"} <= set(texts)
        assert "Reached command #1" not in texts              # a take-off says nothing
        assert not any("Mission finished" in t or "unsupported" in t for t in texts)


def test_auto_on_the_ground_needs_a_takeoff_item() -> None:
    with _ardupilot() as sitl, gcs_for(sitl) as gcs:
        ap = sitl.autopilot
        from sitl.vehicle.mission import MissionItem
        ap.protocol.plans[0] = [MissionItem(0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0.0),
                                MissionItem(1, 3, 16, 0, 1, 0, 0, 0, 0, -353630000, 1491650000, 10.0)]
        with sitl.lock:
            ap._on_plan_changed(0)
        wait_until(lambda: ap.gps_fix, 3.0)
        assert gcs.command(176, 1, 4).result == 0
        assert gcs.command(400, 1).result == 0
        assert gcs.command(176, 1, 3).result == 4
        _wait_statustext(sitl, "Auto: Missing Takeoff Cmd")


@pytest.mark.parametrize(("fence_action", "expected_mode"), [(1, 6), (4, 17)])
def test_fence_action_on_a_circle_breach(fence_action: int, expected_mode: int) -> None:
    """FENCE_ENABLE 1, FENCE_TYPE 2 (circle), FENCE_RADIUS 30 m: crossing it in GUIDED is
    answered by FENCE_ACTION (1 RTL, 4 brake) through the shared geofence."""
    params = {"FENCE_ENABLE": 1, "FENCE_TYPE": 2, "FENCE_RADIUS": 30, "FENCE_ACTION": fence_action}
    with _ardupilot(params=params) as sitl, gcs_for(sitl) as gcs:
        ap = sitl.autopilot
        wait_until(lambda: ap.gps_fix, 3.0)
        assert gcs.command(176, 1, 4).result == 0
        assert gcs.command(400, 1).result == 0
        assert gcs.command(22, 0, 0, 0, 0, 0, 0, 5.0).result == 0
        wait_until(lambda: ap.behaviour.name == "FOLLOW", 10.0)
        gcs.drain()
        gcs.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x0DF8, 60.0, 0.0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0)
        wait_until(lambda: ap.geofence.breaches, 20.0)
        wait_until(lambda: ap.custom_mode == expected_mode, 3.0)
        north = ap.state.position_ned_m[0]
        assert 28.0 < north < 40.0                       # stopped or turned back at the circle
        texts = [(severity, text) for _, severity, text in list(ap.statustexts)]
        assert (5, "Fence Breached") in texts            # ArduCopter's words, not PX4's
        assert not any("Geofence" in t or "Failsafe activated" in t for _, t in texts)
        if expected_mode == 6:
            wait_until(lambda: ap.state.position_ned_m[0] < 5.0, 30.0)   # RTL brings it home



def test_command_line_selects_the_personality_and_its_parameters(capsys) -> None:
    from sitl.cli import build_parser, config_from_args, main
    config = config_from_args(build_parser().parse_args(
        ["--autopilot", "ardupilot", "--param", "WPNAV_SPEED=500"]))
    assert config.autopilot == "ardupilot" and config.params == {"WPNAV_SPEED": 500.0}
    with pytest.raises(KeyError, match="unknown parameter MPC_XY_CRUISE"):
        config_from_args(build_parser().parse_args(["--autopilot", "ardupilot",
                                                    "--param", "MPC_XY_CRUISE=5"]))
    assert config_from_args(build_parser().parse_args([])).autopilot == "px4"
    assert main(["--autopilot", "inav"]) == 2
    assert "--autopilot" in capsys.readouterr().err
    with _ardupilot() as sitl:
        assert sitl.status_line().startswith("sitl: ArduPilot Copter sysid 1")


def _wait_heartbeating(gcs, predicate, timeout_s: float) -> None:  # type: ignore[no-untyped-def]
    """Wait for `predicate` while the ground station heartbeats every 0.02 s wall (0.4 s of
    vehicle time at 20×, well inside FS_GCS_TIMEOUT)."""
    def beating() -> bool:
        gcs.heartbeat()
        return bool(predicate())
    wait_until(beating, timeout_s)


@pytest.mark.parametrize("enabled", [0, 1])
def test_gcs_failsafe_returns_when_the_ground_station_falls_silent(enabled: int) -> None:
    """FS_GCS_ENABLE 1: no ground-station HEARTBEAT for FS_GCS_TIMEOUT (2 s) while flying in
    GUIDED switches to RTL with ArduPilot's "GCS Failsafe"; heartbeats back clear it. With
    FS_GCS_ENABLE 0 the same silence changes nothing."""
    params = {"FS_GCS_ENABLE": enabled, "FS_GCS_TIMEOUT": 2.0}
    with _ardupilot(params=params) as sitl, gcs_for(sitl) as gcs:
        ap = sitl.autopilot
        _wait_heartbeating(gcs, lambda: ap.gps_fix, 3.0)
        assert gcs.command(176, 1, 4).result == 0
        assert gcs.command(400, 1).result == 0
        assert gcs.command(22, 0, 0, 0, 0, 0, 0, 5.0).result == 0
        _wait_heartbeating(gcs, lambda: ap.behaviour.name == "FOLLOW", 10.0)
        gcs.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0x0DF8, 20.0, 0.0, -5.0,
                                                   0, 0, 0, 0, 0, 0, 0, 0)
        _wait_heartbeating(gcs, lambda: ap.state.position_ned_m[0] > 10.0, 10.0)
        assert ap.custom_mode == 4 and not ap.gcs_failsafe   # heartbeats keep it in GUIDED
        silent_from_s = ap.now_s
        wait_until(lambda: ap.now_s - silent_from_s > 3.0, 5.0)   # no heartbeat: 3 s silent
        if not enabled:
            assert ap.custom_mode == 4 and not ap.gcs_failsafe
            assert not any("GCS Failsafe" in t for _, _, t in list(ap.statustexts))
            return
        wait_until(lambda: ap.custom_mode == 6, 3.0)                  # RTL
        fired_s = next(t for t, kind in ap.failsafe_events if kind == "gcs")
        # at FS_GCS_TIMEOUT after the last heartbeat, which a loaded simulator may have
        # handled in the very tick silent_from_s was read (then exactly 2.0 s)
        assert 1.99 < fired_s - silent_from_s < 2.2
        _wait_statustext(sitl, "GCS Failsafe")
        _wait_heartbeating(gcs, lambda: not ap.gcs_failsafe, 3.0)
        _wait_statustext(sitl, "GCS Failsafe Cleared")
        assert ap.custom_mode == 6                                    # the pilot takes over

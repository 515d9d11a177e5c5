"""`sitl --vehicles N`: N vehicles on one endpoint, as a real MAVLink peer (pymavlink) sees them."""

from __future__ import annotations

import os
import time

import pytest

from sitl.vehicle.fleet import MAX_VEHICLES, Router, vehicle_home, vehicle_seed
from sitl.vehicle.geo import Home
from sitl.cli import main
from sitl_ap_helpers import running_sitl, wait_until

HOME = Home(47.397742, 8.545594, 488.0)
MAV_CMD_COMPONENT_ARM_DISARM = 400
ARMED_FLAG = 128
SPEED = 5.0


def test_homes_lie_spacing_apart_eastwards_at_the_home_altitude() -> None:
    for index in range(4):
        home = vehicle_home(HOME, index, 7.5)
        north_m, east_m, down_m = HOME.to_ned(home.lat_deg, home.lon_deg, home.alt_m)
        assert abs(north_m) < 1e-3 and abs(east_m - 7.5 * index) < 1e-3 and abs(down_m) < 1e-3
        assert home.alt_m == HOME.alt_m
    wide = vehicle_home(HOME, 10, 1000.0)    # 10 km: dropped to the ground, 1.2 cm short of the plane's
    north_m, east_m, _ = HOME.to_ned(wide.lat_deg, wide.lon_deg, wide.alt_m)
    assert abs(north_m) < 1e-3 and -0.02 < east_m - 10_000.0 < 0.0 and wide.alt_m == HOME.alt_m


def test_each_vehicle_has_its_own_seed_and_the_first_keeps_the_given_one() -> None:
    assert vehicle_seed(7, 0) == 7
    seeds = [vehicle_seed(7, index) for index in range(MAX_VEHICLES)]
    assert len(set(seeds)) == MAX_VEHICLES and all(0 <= s < 2**32 for s in seeds)
    assert seeds == [vehicle_seed(7, index) for index in range(MAX_VEHICLES)]   # deterministic
    assert vehicle_seed(8, 1) not in seeds                  # another --seed, another fleet


class _Vehicle:
    def __init__(self, sysid: int) -> None:
        self.sysid = sysid


def _message(target_system: int | None) -> object:
    """A real decoded-message object: COMMAND_LONG to `target_system`, or (None) a HEARTBEAT."""
    from pymavlink.dialects.v20 import common as mavlink2

    if target_system is None:
        return mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3)
    return mavlink2.MAVLink_command_long_message(target_system, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)


def test_router_sends_by_target_system_and_drops_the_fleets_own_packets() -> None:
    vehicles = [_Vehicle(s) for s in (4, 5, 6)]
    router = Router(vehicles)
    gcs = (255, 190)
    assert router.recipients(_message(5), gcs) == [vehicles[1]]
    assert router.recipients(_message(0), gcs) == vehicles            # broadcast
    assert router.recipients(_message(None), gcs) == vehicles         # HEARTBEAT: no target
    assert router.recipients(_message(9), gcs) == [] and router.unrouted == 1
    assert router.recipients(_message(0), (6, 1)) == []               # vehicle 6 reflected back
    assert router.recipients(_message(5), (6, 190)) == [vehicles[1]]  # another component of 6
    lone = Router(vehicles[:1])                                        # one vehicle filters itself
    assert lone.recipients(_message(9), gcs) == vehicles[:1]


@pytest.mark.parametrize("argv, words", [
    (["--vehicles", "0"], "--vehicles: must be a whole number within 1..64, not '0'"),
    (["--vehicles", "65"], "within 1..64, not '65'"),
    (["--vehicles", "2.5"], "whole number"),
    (["--spacing", "0"], "--spacing: must be a finite number of metres above 0"),
    (["--spacing", "nan"], "not 'nan'"),
    (["--spacing", "1000.5"], "at most 1000, not '1000.5'"),
    (["--sysid", "250", "--vehicles", "10"], "needs system ids up to 259, above 254"),
])
def test_out_of_range_fleets_are_refused_in_one_line(argv: list[str], words: str, capsys) -> None:
    assert main([*argv, "--connect", "udpin://127.0.0.1:0"]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1 and err.startswith("sitl: error: ")


class _Gcs:
    """A pymavlink ground station (255/190) that keeps the newest HEARTBEAT of every system."""

    def __init__(self, port: int) -> None:
        os.environ["MAVLINK20"] = "1"
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                               source_component=190, dialect="common")
        self.heartbeats: dict[int, object] = {}
        self.positions: dict[int, object] = {}
        self._last_heartbeat = -1.0

    def pump(self, timeout_s: float = 0.1) -> list[object]:
        """Read for up to `timeout_s` (a heartbeat at 1 Hz as a ground station does)."""
        if time.monotonic() - self._last_heartbeat > 1.0:
            self._last_heartbeat = time.monotonic()
            self.conn.mav.heartbeat_send(6, 8, 0, 0, 0)
        out = []
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(blocking=True, timeout=0.02)
            if msg is None:
                continue
            out.append(msg)
            kind = msg.get_type()
            if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                self.heartbeats[msg.get_srcSystem()] = msg
            elif kind == "GLOBAL_POSITION_INT":
                self.positions[msg.get_srcSystem()] = msg
        return out

    def wait(self, predicate, timeout_s: float):  # noqa: ANN001, ANN201
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for msg in self.pump():
                if predicate(msg):
                    return msg
        raise AssertionError(f"no matching message within {timeout_s} s")

    def close(self) -> None:
        self.conn.close()


@pytest.mark.parametrize("autopilot, mav_autopilot", [("px4", 12), ("ardupilot", 3)])
def test_a_peer_hears_n_vehicles_and_arms_only_the_one_it_names(autopilot: str, mav_autopilot: int) -> None:
    count = 3
    with running_sitl(vehicles=count, speed=SPEED, autopilot=autopilot, home=HOME, seed=3) as sitl:
        gcs = _Gcs(sitl.ports[0])
        try:
            deadline = time.monotonic() + 6.0
            while (len(gcs.heartbeats) < count or len(gcs.positions) < count) and time.monotonic() < deadline:
                gcs.pump()
            assert sorted(gcs.heartbeats) == [1, 2, 3]
            assert {hb.autopilot for hb in gcs.heartbeats.values()} == {mav_autopilot}
            assert not any(hb.base_mode & ARMED_FLAG for hb in gcs.heartbeats.values())
            for sysid, pos in gcs.positions.items():   # each on its own home, 5 m apart eastwards
                north_m, east_m, _ = HOME.to_ned(pos.lat / 1e7, pos.lon / 1e7, HOME.alt_m)
                assert abs(north_m) < 0.05 and abs(east_m - 5.0 * (sysid - 1)) < 0.05

            wait_until(lambda: all(ap.gps_fix for ap in sitl.autopilots), 3.0)
            gcs.conn.mav.command_long_send(2, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            ack = gcs.wait(lambda m: m.get_type() == "COMMAND_ACK"
                           and m.command == MAV_CMD_COMPONENT_ARM_DISARM, 3.0)
            assert (ack.get_srcSystem(), ack.result, ack.target_system) == (2, 0, 255)
            gcs.heartbeats.clear()
            deadline = time.monotonic() + 3.0
            while len(gcs.heartbeats) < count and time.monotonic() < deadline:
                gcs.pump()
            armed = {sysid: bool(hb.base_mode & ARMED_FLAG) for sysid, hb in gcs.heartbeats.items()}
            assert armed == {1: False, 2: True, 3: False}
            with sitl.lock:
                assert [ap.armed for ap in sitl.autopilots] == [False, True, False]
                assert {ap.now_s for ap in sitl.autopilots} == {sitl.autopilot.now_s}  # one clock
                assert sitl.loop_errors == 0
        finally:
            gcs.close()


def test_each_vehicle_keeps_its_own_parameters() -> None:
    with running_sitl(vehicles=2, speed=SPEED) as sitl:
        gcs = _Gcs(sitl.ports[0])
        try:
            gcs.wait(lambda m: m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 2, 3.0)
            gcs.conn.mav.param_set_send(2, 1, b"MIS_TAKEOFF_ALT", 7.0, 9)
            reply = gcs.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "MIS_TAKEOFF_ALT", 3.0)
            assert (reply.get_srcSystem(), reply.param_value) == (2, 7.0)
            with sitl.lock:
                assert [ap.params["MIS_TAKEOFF_ALT"] for ap in sitl.autopilots] == [2.5, 7.0]
                assert [ap.params["MAV_SYS_ID"] for ap in sitl.autopilots] == [1, 2]
        finally:
            gcs.close()


def test_cli_fleet_options_reach_every_vehicle() -> None:
    from sitl.server import Sitl
    from sitl.cli import build_parser, config_from_args

    args = build_parser().parse_args(["--mavlink", "udpin://127.0.0.1:0", "--vehicles", "4", "--sysid", "9",
                                      "--spacing", "12", "--seed", "5", "--wind", "3,-1", "--gusts", "7.7",
                                      "--param", "NAV_ACC_RAD=2.5", "--home", "10,20,30"])
    sitl = Sitl(config_from_args(args))
    try:
        aps = sitl.autopilots
        assert [ap.sysid for ap in aps] == [9, 10, 11, 12] and [ap.mav.srcSystem for ap in aps] == [9, 10, 11, 12]
        assert [ap.params["MAV_SYS_ID"] for ap in aps] == [9, 10, 11, 12]
        assert all(ap.params["NAV_ACC_RAD"] == 2.5 for ap in aps)
        assert len({id(ap.params) for ap in aps}) == 4 and len({id(ap.protocol) for ap in aps}) == 4
        assert [ap.sim.seed for ap in aps] == [vehicle_seed(5, index) for index in range(4)]
        assert all(ap.sim.wind_params.steady_ned_m_s == (3.0, -1.0, 0.0) for ap in aps)  # one air mass
        assert all(ap.sim.wind_params.turbulence_w20_m_s == 7.7 for ap in aps)
        home = aps[0].home
        assert (home.lat_deg, home.lon_deg, home.alt_m) == (10, 20, 30)
        east_m = [home.to_ned(ap.home.lat_deg, ap.home.lon_deg, ap.home.alt_m)[1] for ap in aps]
        assert east_m == pytest.approx([0.0, 12.0, 24.0, 36.0], abs=1e-3)
        assert sitl.status_line().startswith("sitl: 4 vehicles (PX4 quadrotor), sysids 9..12 on udpin://")
    finally:
        sitl.close()


def test_a_signed_fleet_answers_only_signed_commands_each_vehicle_signing_its_own_stream(tmp_path) -> None:
    from sitl_ap_helpers import Gcs

    key = bytes(range(32))
    with running_sitl(vehicles=2, speed=SPEED, signing_key=key) as sitl:
        good, unsigned = Gcs(sitl.ports[0], signing_key=key), Gcs(sitl.ports[0])
        try:
            senders = set()
            deadline = time.monotonic() + 3.0
            while senders != {1, 2} and time.monotonic() < deadline:
                hb = good.recv("HEARTBEAT", 0.5, lambda m: m.get_srcComponent() == 1)
                if hb is not None:
                    assert hb._signed
                    senders.add(hb.get_srcSystem())
            assert senders == {1, 2}
            wait_until(lambda: all(ap.gps_fix for ap in sitl.autopilots), 3.0)
            unsigned.mav.command_long_send(1, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            good.mav.command_long_send(2, 1, MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
            ack = good.recv("COMMAND_ACK", 3.0, lambda m: m.command == MAV_CMD_COMPONENT_ARM_DISARM)
            assert ack is not None and ack._signed and (ack.get_srcSystem(), ack.result) == (2, 0)
            with sitl.lock:
                assert [ap.armed for ap in sitl.autopilots] == [False, True]
                assert sitl.links[0].rx_errors >= 1       # the unsigned command was dropped
        finally:
            good.close()
            unsigned.close()

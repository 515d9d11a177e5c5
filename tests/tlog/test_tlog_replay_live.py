"""`replay` warns before it mixes a recorded vehicle into a live one's traffic: the built-in
simulator (system id 1, as in the log) sends to the port the replay is aimed at."""

from __future__ import annotations

import logging
import socket
import time
from pathlib import Path

import pytest

from mavplan.cli.main import main
from mavplan.link.endpoints import parse_endpoint
from mavplan.link.live_vehicle import vehicles_sending_to
from mavplan.tlog.reader import Tlog
from mavplan.tlog.replay import log_vehicle_sysids, replay_to
from mavplan.tlog.synthetic import write_flight_tlog


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture
def short_log(tmp_path: Path) -> Path:
    path = tmp_path / "flight.tlog"
    write_flight_tlog(path, duration_s=2.0)
    return path


def test_replay_onto_a_port_where_the_simulator_sends_warns(short_log: Path, capsys) -> None:
    server = pytest.importorskip("sitl.server")
    port = free_udp_port()       # no ground station here yet: the simulator sends to it
    url = f"udpout://127.0.0.1:{port}"
    with server.Sitl(server.SitlConfig(endpoints=[url], speed=1.0, sysid=1)):
        started = time.monotonic()
        assert vehicles_sending_to(parse_endpoint(url), 3.0, {1}) == {1}
        assert time.monotonic() - started < 2.5          # returns once system 1 is heard
        assert main(["replay", str(short_log), "--connect", url, "--speed", "50", "-q"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"mavplan: warning: {url}: a live vehicle with system id 1, as in the log, "
                   "is sending to this port; a ground station there sees the replay and the "
                   "live vehicle as one: replay to a free port (e.g. udpout://127.0.0.1:14551) "
                   "or stop the live vehicle"]


def test_no_warning_for_another_system_id_a_quiet_port_or_a_held_one(
        short_log: Path, caplog) -> None:
    server = pytest.importorskip("sitl.server")
    tlog = Tlog.open(short_log)
    assert log_vehicle_sysids(tlog) == {1}               # the GCS's heartbeats are not a vehicle
    port = free_udp_port()
    url = f"udpout://127.0.0.1:{port}"
    caplog.set_level(logging.WARNING, logger="mavplan")
    with server.Sitl(server.SitlConfig(endpoints=[url], speed=1.0, sysid=7)):
        replay_to(tlog, url, speed=50, live_check_s=1.2)   # a live vehicle, but system 7
    assert vehicles_sending_to(parse_endpoint(url), 0.3) == set()      # nobody sends now
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as ground_station:
        ground_station.bind(("127.0.0.1", port))          # the port is held: cannot know
        assert vehicles_sending_to(parse_endpoint(url), 2.0) is None
        started = time.monotonic()
        replay_to(tlog, url, speed=50)
        assert time.monotonic() - started < 1.0           # no listening delay then
    assert vehicles_sending_to(parse_endpoint("tcpout://127.0.0.1:5760"), 1.0) is None
    assert [r for r in caplog.records if r.levelno >= logging.WARNING] == []


def test_udpin_replay_whose_peer_is_a_live_vehicle_warns(short_log: Path, caplog) -> None:
    server = pytest.importorskip("sitl.server")
    port = free_udp_port()
    caplog.set_level(logging.WARNING, logger="mavplan")
    with server.Sitl(server.SitlConfig(endpoints=[f"udpout://127.0.0.1:{port}"], speed=1.0)):
        replay_to(Tlog.open(short_log), f"udpin://127.0.0.1:{port}", speed=50,
                  peer_wait_s=5.0)
    (record,) = [r for r in caplog.records if r.levelno >= logging.WARNING]
    assert "a live vehicle with system id 1, as in the log, is the peer that answered" in \
        record.getMessage()

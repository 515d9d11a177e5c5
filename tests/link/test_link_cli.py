"""`mavplan upload | download | clear` end to end: against the built-in sitl (a
PX4-personality vehicle) and the scripted ArduPilot-style vehicle; input errors."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from link_mission_samples import survey
from link_scripted_vehicle import ARDUPILOT, ScriptedVehicle

from mavplan.cli.main import main
from mavplan.link.mission_client import MissionClient
from mavplan.link.mission_wire import WireItem, decode_item
from mavplan.link.session import Session
from mavplan.mission import load_mission


@pytest.fixture
def sitl_url() -> Iterator[str]:
    server = pytest.importorskip("sitl.server")
    with server.Sitl(server.SitlConfig(endpoints=["udpin://127.0.0.1:0"], speed=1.0)) as vehicle:
        yield f"udpout://127.0.0.1:{vehicle.ports[0]}"


def test_upload_then_download_round_trip_against_sitl(sitl_url: str, missions_dir: Path,
                                                      tmp_path: Path, capsys) -> None:
    source = missions_dir / "campus_loop.waypoints"
    assert main(["upload", str(source), "--connect", sitl_url, "--timeout", "5"]) == 0
    out = capsys.readouterr()
    assert "(verified)" in out.out and "mission" in out.out
    wpl = tmp_path / "back.waypoints"
    assert main(["download", str(wpl), "--connect", sitl_url, "--timeout", "5"]) == 0
    original, back = load_mission(source), load_mission(wpl)
    assert [WireItem.of(i) for i in back.items] == [WireItem.of(i) for i in original.items]
    assert back.home.lat_deg == pytest.approx(original.home.lat_deg, abs=1e-6)
    assert main(["clear", "--connect", sitl_url, "--timeout", "5"]) == 0
    with Session(sitl_url) as session:
        session.wait_vehicle(timeout_s=5.0)
        assert MissionClient(session).download().items == ()


def test_udpin_finds_a_sitl_that_sends_to_us() -> None:
    import socket
    server = pytest.importorskip("sitl.server")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with Session(f"udpin://127.0.0.1:{port}") as session:
        with server.Sitl(server.SitlConfig(endpoints=[f"udpout://127.0.0.1:{port}"])):
            assert session.wait_vehicle(timeout_s=5.0).autopilot_type == 12
            MissionClient(session).upload(survey(5)[:-1])   # replies reach the sender


def test_tcpout_endpoint_reaches_sitl_tcp_server() -> None:
    server = pytest.importorskip("sitl.server")
    with server.Sitl(server.SitlConfig(endpoints=["tcpin://127.0.0.1:0"], speed=1.0)) as vehicle:
        with Session(f"tcpout://127.0.0.1:{vehicle.ports[0]}") as session:
            found = session.wait_vehicle(timeout_s=5.0)
            assert found.autopilot_type == 12
            MissionClient(session).upload(survey(6)[:-1])
            assert len(MissionClient(session).download().items) == 5


def test_signed_tcp_session_survives_a_vehicle_restart() -> None:
    server = pytest.importorskip("sitl.server")
    key = bytes(range(100, 132))
    stamps: list[int] = []

    def record(packet: bytes, direction: str) -> None:
        if direction == "out":
            assert packet[2] & 0x01              # every packet we send is signed
            stamps.append(int.from_bytes(packet[-12:-6], "little"))

    first = server.Sitl(server.SitlConfig(endpoints=["tcpin://127.0.0.1:0"], signing_key=key))
    first.start()
    port = first.ports[0]
    with Session(f"tcpout://127.0.0.1:{port}", signing_key=key, raw_hook=record) as session:
        try:
            session.wait_vehicle(timeout_s=5.0)
        finally:
            first.stop()
        try:
            second = server.Sitl(server.SitlConfig(endpoints=[f"tcpin://127.0.0.1:{port}"],
                                                   signing_key=key))
        except OSError:
            pytest.skip("port could not be reused")
        second.start()
        try:
            session.wait_message("HEARTBEAT", timeout_s=5.0)
            assert session.reconnects >= 1 and not session.link_down
            MissionClient(session).upload(survey(4)[:-1])   # the signed link carries a mission
        finally:
            second.stop()
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)


def test_tcpout_to_a_closed_port_is_a_link_error() -> None:
    from mavplan.errors import LinkError
    with pytest.raises(LinkError, match="cannot open tcpout://127.0.0.1:9"):
        Session("tcpout://127.0.0.1:9").open()


def test_ardupilot_style_vehicle_round_trip_via_cli(tmp_path: Path, missions_dir: Path) -> None:
    source = missions_dir / "campus_loop.waypoints"
    with ScriptedVehicle(ARDUPILOT, home=(47.397742, 8.545594, 488.0)) as vehicle:
        assert main(["upload", str(source), "--connect", vehicle.url]) == 0
        mission = load_mission(source)
        stored = [WireItem.of(decode_item(m)) for m in vehicle.missions[0]]
        assert len(stored) == len(mission.items) + 1          # home is item 0
        assert stored[1:] == [WireItem.of(i) for i in mission.items]
        plan_file = tmp_path / "back.plan"
        assert main(["download", str(plan_file), "--connect", vehicle.url]) == 0
        back = load_mission(plan_file)
        assert [WireItem.of(i).command for i in back.items] == [i.command for i in mission.items]
        assert back.home.alt_m == pytest.approx(488.0)


def test_bad_mission_file_exits_2_with_one_line(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t1\t0\t16\tnot-a-number\n")
    assert main(["upload", str(bad), "--connect", "udpout://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mavplan: error: ") and "bad.waypoints" in err[0]
    assert main(["upload", str(tmp_path / "missing.plan")]) == 2
    assert main(["upload", str(bad), "--connect", "bogus://x"]) == 2


def test_wrong_endpoint_fails_within_the_timeout(missions_dir: Path, capsys) -> None:
    started = time.monotonic()
    status = main(["upload", str(missions_dir / "campus_loop.waypoints"),
                   "--connect", "udpout://127.0.0.1:9", "--timeout", "0.5"])
    assert status == 1 and time.monotonic() - started < 3.0
    assert "no vehicle heartbeat on udpout://127.0.0.1:9 within 0.5 s" in capsys.readouterr().err
    assert main(["download", "x.csv", "--connect", "udpout://127.0.0.1:9"]) == 2


def test_upload_fence_and_rally_types(tmp_path: Path) -> None:
    with ScriptedVehicle() as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        from mavplan.link.transfer import upload_source
        from link_mission_samples import fence, rally

        class Source:
            home = None
            items = tuple(survey(5))

        Source.fence, Source.rally = tuple(fence()), tuple(rally())
        results = upload_source(session, Source)
        assert [r.mission_type for r in results] == [0, 1, 2]
        assert [len(vehicle.missions[t]) for t in (0, 1, 2)] == [5, 4, 1]

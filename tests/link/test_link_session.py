"""Session: endpoints, discovery, heartbeat, vehicle filtering, raw hook, signing."""

from __future__ import annotations

import socket
import time

import pytest
from link_scripted_vehicle import ARDUPILOT, PX4, ScriptedVehicle

from mavplan.errors import InputError, LinkError
from pymavlink import mavutil

from mavplan.link._mavlink import mavlink, use_mavlink2
from mavplan.link.endpoints import DEFAULT_ENDPOINT, parse_endpoint
from mavplan.link.session import LinkTimeout, Session
from mavplan.link.signing import load_signing_key

KEY = bytes(range(32))


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_endpoint_urls_parse_and_bad_ones_name_the_url() -> None:
    assert parse_endpoint(DEFAULT_ENDPOINT).mavutil_device() == "udpin:0.0.0.0:14540"
    assert parse_endpoint("udpout://127.0.0.1:14580").mavutil_device() == "udpout:127.0.0.1:14580"
    assert parse_endpoint("tcpout://localhost:5760").mavutil_device() == "tcp:localhost:5760"
    serial = parse_endpoint("serial:///dev/ttyACM0:57600")
    assert (serial.host, serial.baud, serial.url) == ("/dev/ttyACM0", 57600,
                                                      "serial:///dev/ttyACM0:57600")
    for bad in ("bogus://1.2.3.4:5", "udpin://nohostport", "udp://1.2.3.4:99999", "14540"):
        with pytest.raises(InputError, match=bad.replace("/", ".").replace(":", ".")):
            parse_endpoint(bad)


def test_no_vehicle_gives_clear_error_within_timeout() -> None:
    port = free_udp_port()
    started = time.monotonic()
    with Session(f"udpin://127.0.0.1:{port}") as session:
        with pytest.raises(LinkError, match=f"no vehicle heartbeat on udpin://127.0.0.1:{port} "
                                            r"within 0.5 s"):
            session.wait_vehicle(timeout_s=0.5)
    assert time.monotonic() - started < 3.0


@pytest.mark.parametrize("autopilot", [PX4, ARDUPILOT])
def test_discovery_detects_autopilot_and_gcs_heartbeat_uses_our_ids(autopilot: int) -> None:
    packets: list[tuple[bytes, str]] = []
    with ScriptedVehicle(autopilot) as vehicle, \
            Session(vehicle.url, system_id=250, component_id=191,
                    raw_hook=lambda p, d: packets.append((p, d))) as session:
        found = session.wait_vehicle(timeout_s=3.0)
        assert (found.system_id, found.component_id, found.autopilot_type) == (1, 1, autopilot)
        assert session.autopilot.name == ("PX4" if autopilot == PX4 else "ArduPilot")
        session.wait_message("HEARTBEAT", timeout_s=2.0)
        assert session.heartbeat_age_s() < 1.0
    directions = {d for _, d in packets}
    assert directions == {"in", "out"}
    parser = mavlink.MAVLink(None)
    decoded_out = [parser.decode(bytearray(p)) for p, d in packets if d == "out"]
    ours = [m for m in decoded_out if m.get_type() == "HEARTBEAT"]
    assert ours and all((m.get_srcSystem(), m.get_srcComponent()) == (250, 191) for m in ours)
    assert ours[0].type == mavlink.MAV_TYPE_GCS
    assert all(p[0] == 0xFD for p, _ in packets)  # MAVLink 2 both ways


def test_other_systems_are_ignored_once_the_vehicle_is_chosen() -> None:
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        intruder = use_mavlink2(mavutil.mavlink_connection(
            f"udpout:127.0.0.1:{vehicle.port}", source_system=42, source_component=1))
        try:
            # The intruder's packets reach the vehicle, not the session, so inject them
            # through the session's own dispatcher as if they had arrived on the link.
            message = intruder.mav.heartbeat_encode(2, 12, 129, 393216, 4)
            message.pack(intruder.mav)
            with session.subscribe("HEARTBEAT") as heartbeats:
                session._dispatch(message)
                assert heartbeats.get(2.0).get_srcSystem() == 1
            assert session.latest("HEARTBEAT").get_srcSystem() == 1
        finally:
            intruder.close()


def test_subscription_timeout_is_an_error_not_none() -> None:
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        with pytest.raises(LinkTimeout, match="no MISSION_ACK from the vehicle within 0.2 s"):
            session.wait_message("MISSION_ACK", timeout_s=0.2)


def test_signing_with_the_right_key_links_and_a_wrong_key_does_not(tmp_path, monkeypatch) -> None:
    key_file = tmp_path / "key"
    key_file.write_text(KEY.hex() + "\n")
    assert load_signing_key(key_file) == KEY
    monkeypatch.setenv("MAVPLAN_SIGNING_KEY", KEY.hex())
    assert load_signing_key(None) == KEY
    monkeypatch.setenv("MAVPLAN_SIGNING_KEY", str(key_file))
    assert load_signing_key(None) == KEY
    monkeypatch.setenv("MAVPLAN_SIGNING_KEY", KEY.hex()[:-1])
    with pytest.raises(InputError, match=r"\$MAVPLAN_SIGNING_KEY: must hold 64") as caught:
        load_signing_key(None)
    assert KEY.hex()[:20] not in str(caught.value)
    bad = tmp_path / "bad"
    bad.write_text("zz" * 32)
    with pytest.raises(InputError, match="64 hexadecimal") as caught:
        load_signing_key(bad)
    assert "zz" not in str(caught.value)

    packets: list[bytes] = []
    with ScriptedVehicle(PX4, signing_key=KEY) as vehicle, \
            Session(vehicle.url, signing_key=KEY,
                    raw_hook=lambda p, d: packets.append(p) if d == "out" else None) as session:
        session.wait_vehicle(timeout_s=3.0)
        session.reconnect()
        session.send_heartbeat()
        session.wait_message("HEARTBEAT", timeout_s=2.0)
    assert packets and all(p[2] & 0x01 for p in packets)  # incompat flag: signed
    stamps = [int.from_bytes(p[-12:-6], "little") for p in packets]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)

    with ScriptedVehicle(PX4, signing_key=KEY) as vehicle, \
            Session(vehicle.url, signing_key=bytes(32 * [7])) as session:
        with pytest.raises(LinkError, match="no vehicle heartbeat"):
            session.wait_vehicle(timeout_s=1.0)
        assert not vehicle.gcs_seen.is_set()  # the vehicle rejected our signatures too


def test_a_failing_hook_or_callback_does_not_stop_the_link() -> None:
    def broken(*_args: object) -> None:
        raise OSError("disk full")
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url, raw_hook=broken) as session:
        session.on_message(["HEARTBEAT"], broken)
        session.wait_vehicle(timeout_s=3.0)
        session.wait_message("HEARTBEAT", timeout_s=2.0)
        session.wait_message("HEARTBEAT", timeout_s=2.0)
        assert session.callback_errors >= 3 and "disk full" in session.last_callback_error

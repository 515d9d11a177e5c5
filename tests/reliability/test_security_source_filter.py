"""Once mavplan has chosen its vehicle (system 1, component 1), packets from any other
system or component never steer it: a third party answers every request mavplan makes,
at once, with HEARTBEATs, COMMAND_ACKs, mission-protocol replies and positions, and the
upload still verifies, commands complete only on the vehicle's own ACK, and the vehicle
state mavplan keeps comes from the vehicle alone."""

from __future__ import annotations

import contextlib
import socket
import threading
from collections.abc import Iterator
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavplan.errors import LinkError
from mavplan.link.commands import CommandError, CommandSender
from mavplan.link.mission_client import MissionClient
from mavplan.link.session import Session
from mavplan.mission.model import MissionItem
from sitl.server import Sitl, SitlConfig

IMPOSTORS = ((42, 1), (1, 99), (42, 99))   # another system; the vehicle's id, another part
OFFBOARD_CUSTOM_MODE = 6 << 16             # a mode the vehicle is never put in here
MARK_X_M = 999.0                           # position nobody but an impostor reports


class Impostor:
    """Answers everything the ground station sends, from the wrong ids, within microseconds
    (it runs in the sending thread through the session's raw hook)."""

    def __init__(self, session: Session, *, custom_mode: int = OFFBOARD_CUSTOM_MODE,
                 base_mode: int = 128 | 1, every: int = 1) -> None:
        self.session = session
        self.custom_mode, self.base_mode, self.every = custom_mode, base_mode, every
        self.outgoing = 0
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.encoders = {src: mavlink2.MAVLink(None, srcSystem=src[0], srcComponent=src[1])
                         for src in IMPOSTORS}
        self.parser = mavlink2.MAVLink(None)
        self.sent = 0
        self.heard = 0          # impostor packets that reached the session's receiver
        self.lock = threading.Lock()

    def __call__(self, packet: bytes, direction: str) -> None:
        if direction != "out":
            if packet[0] == 0xFD and (packet[5], packet[6]) in IMPOSTORS:
                self.heard += 1
            return
        self.outgoing += 1
        if self.outgoing % self.every:
            return
        with self.lock:
            try:
                message = self.parser.decode(bytearray(packet))
            except mavlink2.MAVError:
                return
            address = ("127.0.0.1", self.session._conn.port.getsockname()[1])
            for mav in self.encoders.values():
                for reply in self.replies(mav, message, self.base_mode, self.custom_mode):
                    self.sock.sendto(bytes(reply.pack(mav)), address)
                    self.sent += 1

    @staticmethod
    def replies(mav: Any, message: Any, base_mode: int, custom_mode: int) -> list[Any]:
        kind = message.get_type()
        gcs = (message.get_srcSystem(), message.get_srcComponent())
        out = [mav.heartbeat_encode(2, 12, base_mode, custom_mode, 4),
               mav.local_position_ned_encode(1, MARK_X_M, MARK_X_M, -MARK_X_M, 9, 9, 9)]
        if kind == "COMMAND_LONG":
            out += [mav.command_ack_encode(message.command, 2, 0, 0, *gcs),          # DENIED
                    mav.command_ack_encode(message.command, 0, 0, 0, *gcs)]          # ACCEPTED
        elif kind == "MISSION_COUNT":
            out += [mav.mission_request_int_encode(*gcs, message.count + 5, message.mission_type),
                    mav.mission_ack_encode(*gcs, 1, message.mission_type)]            # ERROR
        elif kind == "MISSION_ITEM_INT":
            out += [mav.mission_ack_encode(*gcs, 0, message.mission_type),            # early done
                    mav.mission_request_int_encode(*gcs, 0, message.mission_type)]
        elif kind == "MISSION_REQUEST_LIST":
            out += [mav.mission_count_encode(*gcs, 7, message.mission_type)]
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            out += [mav.mission_item_int_encode(*gcs, message.seq, 3, 16, 0, 1, 0, 0, 0, 0,
                                                10, 20, 99.0, message.mission_type)]
        return out

    def close(self) -> None:
        self.sock.close()


@contextlib.contextmanager
def vehicle_and_gcs() -> Iterator[tuple[Sitl, Session, Impostor, list[Any]]]:
    sitl = Sitl(SitlConfig(endpoints=["udpin://127.0.0.1:0"], speed=5.0))
    sitl.start()
    session = Session(f"udpout://127.0.0.1:{sitl.ports[0]}")
    impostor = Impostor(session)
    delivered: list[Any] = []   # what reached callbacks (vehicle state consumers)
    try:
        session.open()
        session.wait_vehicle(timeout_s=5.0)
        session.on_message(["HEARTBEAT", "LOCAL_POSITION_NED", "COMMAND_ACK", "MISSION_ACK"],
                           delivered.append)
        session.add_raw_hook(impostor)
        yield sitl, session, impostor, delivered
    finally:
        session.close()
        impostor.close()
        sitl.stop()


def items(n: int) -> list[MissionItem]:
    return [MissionItem(seq=k, frame=3, command=22 if k == 0 else 16,
                        x=47.397742 + 9e-5 * k, y=8.545594, z=10.0 + k) for k in range(n)]


def assert_only_the_vehicle_was_heard(session: Session, delivered: list[Any]) -> None:
    assert (session.vehicle.system_id, session.vehicle.component_id) == (1, 1)
    assert delivered
    assert {(m.get_srcSystem(), m.get_srcComponent()) for m in delivered} == {(1, 1)}
    assert session.heartbeat.custom_mode != OFFBOARD_CUSTOM_MODE
    position = session.latest("LOCAL_POSITION_NED")
    assert position is None or position.x != MARK_X_M


def test_security_upload_and_download_ignore_impostors() -> None:
    with vehicle_and_gcs() as (sitl, session, impostor, delivered):
        mission = items(6)
        result = MissionClient(session).upload(mission)   # downloads and compares
        assert result.verified and result.item_count == 6
        with sitl.lock:
            stored = list(sitl.autopilot.protocol.plans[0])
        assert [(s.command, s.x, s.z) for s in stored] == \
            [(i.command, round(i.x * 1e7), i.z) for i in mission]
        downloaded = MissionClient(session).download()
        assert [d.x for d in downloaded.items] == pytest.approx([i.x for i in mission], abs=1e-7)
        assert [d.z for d in downloaded.items] == [i.z for i in mission]
        assert impostor.sent > 100 and impostor.heard > 100
        assert_only_the_vehicle_was_heard(session, delivered)


def test_security_commands_complete_only_on_the_vehicles_own_ack() -> None:
    with vehicle_and_gcs() as (sitl, session, impostor, delivered):
        while sitl.autopilot.now_s < 0.6:      # GPS fix: arming allowed
            session.wait_message("HEARTBEAT", timeout_s=2.0)
        session.autopilot.arm()                 # impostors answer DENIED first: ignored
        with sitl.lock:
            assert sitl.autopilot.armed
        session.autopilot.disarm()
        # The vehicle refuses MISSION without a mission; the impostors' instant ACCEPTED
        # must not turn that into success.
        with pytest.raises(CommandError, match="TEMPORARILY_REJECTED|DENIED|FAILED"):
            session.autopilot.commands.long(176, (1, 4, 4))
        # Nobody is at component 5 of the vehicle; the impostors' ACCEPTED never counts.
        sender = CommandSender(session, timeout_s=0.2, retries=1)
        with pytest.raises(LinkError, match="no COMMAND_ACK from 1/5 after 2 sends"):
            sender.long(512, (148,), target_component=5)
        with sitl.lock:
            assert not sitl.autopilot.armed and sitl.autopilot.mode.name != "OFFBOARD"
        assert impostor.sent > 20 and impostor.heard > 20
        assert_only_the_vehicle_was_heard(session, delivered)


@pytest.mark.parametrize("signed", [True, False])
def test_security_listening_ground_station_never_talks_to_strangers(signed: bool) -> None:
    """udpin: a datagram from elsewhere (garbage, a bad signature, another system's valid
    HEARTBEAT) does not make the ground station send its traffic there."""
    key = bytes(range(32)) if signed else None
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    sitl = Sitl(SitlConfig(endpoints=[f"udpout://127.0.0.1:{port}"], speed=5.0, signing_key=key))
    sitl.start()
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind(("127.0.0.1", 0))
    stranger.settimeout(0.8)
    session = Session(f"udpin://127.0.0.1:{port}", signing_key=key, heartbeat_rate_hz=10.0)
    try:
        session.open()
        session.wait_vehicle(timeout_s=5.0)
        other = mavlink2.MAVLink(None, srcSystem=42, srcComponent=1)
        forger = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
        forger.signing.secret_key, forger.signing.sign_outgoing = bytes(32), True
        datagrams = [b"\x00garbage", bytes(other.heartbeat_encode(2, 12, 0, 0, 4).pack(other))]
        if signed:   # unsigned, a packet claiming to be the vehicle cannot be told apart
            datagrams.append(bytes(forger.heartbeat_encode(2, 12, 0, 0, 4).pack(forger)))
        for datagram in datagrams:
            stranger.sendto(datagram, ("127.0.0.1", port))
        # the ground station keeps commanding its vehicle meanwhile (heartbeats at 10 Hz)
        assert session.autopilot.commands.long(512, (148,)).result == 0
        with pytest.raises(socket.timeout):
            stranger.recvfrom(65536)
    finally:
        session.close()
        stranger.close()
        sitl.stop()


SHORT_MISSION = """
name: impostor-hop
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
frame: local
waypoints:
  - {north_m: 0, east_m: 0, alt_m: 5}
  - {north_m: 15, east_m: 5, alt_m: 6}
limits: {horizontal_speed_m_s: 6.0, vertical_speed_m_s: 2.0,
         horizontal_acceleration_m_s2: 4.0, vertical_acceleration_m_s2: 3.0}
end: hold
"""


def test_security_flight_ignores_impostors(tmp_path) -> None:
    """A whole `fly` while impostors claim the vehicle landed and disarmed (AUTO.LAND,
    base mode without the armed flag) and report positions 999 m away: the flight
    completes on the vehicle's own telemetry."""
    from mavplan.compiler import compile_mission
    from mavplan.demo import start_sitl, vehicle_params_for
    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.mission import load_mission

    mission = tmp_path / "hop.yaml"
    mission.write_text(SHORT_MISSION)
    plan = compile_mission(load_mission(mission))
    sitl = start_sitl(speed=8.0, home=plan.home, params=vehicle_params_for(plan))
    try:
        with Session(sitl.url) as session:
            session.wait_vehicle(timeout_s=10.0)
            impostor = Impostor(session, custom_mode=(4 << 16) | (6 << 24), base_mode=1, every=5)
            session.add_raw_hook(impostor)
            try:
                summary = fly_plan(session, plan, FlyOptions(tlog_path=tmp_path / "f.tlog"))
            finally:
                impostor.close()
    finally:
        sitl.stop()
    assert summary.outcome == "completed", summary.message
    assert summary.max_tracking_error_m < 3.0 and summary.track_samples > 20
    assert abs(summary.track[:, 1:]).max() < 100.0          # no 999 m sample got in
    assert impostor.heard > 100

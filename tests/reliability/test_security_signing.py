"""MAVLink 2 signing end to end between mavplan's link layer and the simulated PX4.

The vehicle is the in-process simulator (sitl.server.Sitl) so its state (armed, mode,
stored mission) is read directly; the ground station is mavplan's Session. Attackers are
plain UDP sockets or Sessions with no key or the wrong key.
"""

from __future__ import annotations

import contextlib
import socket
import time
from collections.abc import Iterator
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from mavplan.errors import LinkError
from mavplan.link.mission_client import MissionClient
from mavplan.link.session import Session
from mavplan.mission.model import MissionItem
from sitl.server import Sitl, SitlConfig

KEY = bytes.fromhex("5ec0" * 16)
WRONG_KEY = bytes(range(100, 132))
ARM_DISARM = 400
REQUEST_MESSAGE = 512
AUTOPILOT_VERSION_ID = 148


@contextlib.contextmanager
def vehicle(port: int = 0, **config: Any) -> Iterator[Sitl]:
    """An in-process signed vehicle on udpin://127.0.0.1:port, always stopped."""
    config.setdefault("signing_key", KEY)
    config.setdefault("speed", 5.0)
    sitl = Sitl(SitlConfig(endpoints=[f"udpin://127.0.0.1:{port}"], **config))
    sitl.start()
    try:
        yield sitl
    finally:
        sitl.stop()


def vehicle_state(sitl: Sitl) -> tuple[bool, str, list]:
    with sitl.lock:
        ap = sitl.autopilot
        return ap.armed, ap.mode.name, list(ap.protocol.plans[0])


def mission_items(n: int = 3) -> list[MissionItem]:
    """A take-off and n - 1 waypoints 10 m apart near PX4's default home."""
    return [MissionItem(seq=k, frame=3, command=22 if k == 0 else 16,
                        x=47.397742 + 9e-5 * k, y=8.545594, z=10.0) for k in range(n)]


def wait_sim_s(sitl: Sitl, seconds: float, timeout_s: float = 5.0) -> None:
    """Let `seconds` of simulated time pass (bounded by a wall-clock timeout)."""
    start = sitl.autopilot.now_s
    deadline = time.monotonic() + timeout_s
    while sitl.autopilot.now_s - start < seconds:
        assert time.monotonic() < deadline, "simulated time does not advance"
        time.sleep(0.01)


def silent(sock: socket.socket, timeout_s: float) -> bool:
    """True when nothing arrives on `sock` within `timeout_s`."""
    sock.settimeout(timeout_s)
    try:
        sock.recvfrom(65536)
    except (TimeoutError, socket.timeout):
        return True
    return False


def attacker_socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    return sock


def hostile_commands(mav: Any) -> list[Any]:
    """Everything an intruder would try: force-arm, take off, mode switch, wipe the mission."""
    return [mav.command_long_encode(1, 1, ARM_DISARM, 0, 1, 21196, 0, 0, 0, 0, 0),
            mav.command_long_encode(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, 30),
            mav.command_long_encode(1, 1, 176, 0, 1, 4, 5, 0, 0, 0, 0),   # AUTO.RTL
            mav.set_mode_encode(1, 1, (6 << 16)),                         # OFFBOARD
            mav.mission_clear_all_encode(1, 1, 0),
            mav.mission_count_encode(1, 1, 1, 0)]


def test_security_signed_session_commands_the_vehicle_and_others_cannot() -> None:
    with vehicle() as sitl, Session(f"udpout://127.0.0.1:{sitl.ports[0]}", signing_key=KEY) as gcs:
        gcs.wait_vehicle(timeout_s=5.0)
        hb = gcs.wait_message("HEARTBEAT", timeout_s=2.0)
        assert hb._signed
        MissionClient(gcs).upload(mission_items())   # verified by download
        before = vehicle_state(sitl)
        assert before[0] is False and len(before[2]) == 3
        assert gcs.autopilot.commands.long(REQUEST_MESSAGE, (AUTOPILOT_VERSION_ID,)).result == 0

        intruders = [Session(f"udpout://127.0.0.1:{sitl.ports[0]}"),
                     Session(f"udpout://127.0.0.1:{sitl.ports[0]}", signing_key=WRONG_KEY)]
        try:
            for intruder in intruders:
                intruder.open()
                with pytest.raises(LinkError, match="no vehicle heartbeat"):
                    intruder.wait_vehicle(timeout_s=0.6)
                for message in hostile_commands(intruder.mav):
                    intruder.send(message)
            wait_sim_s(sitl, 1.0)
            for intruder in intruders:
                assert intruder.packets_in == 0          # never answered, never sent to
        finally:
            for intruder in intruders:
                intruder.close()
        assert vehicle_state(sitl) == before
        # the owner still commands it, and its heartbeat agrees with the vehicle's state
        assert not gcs.autopilot.is_armed()
        assert gcs.autopilot.commands.long(REQUEST_MESSAGE, (AUTOPILOT_VERSION_ID,)).result == 0


def _arm_and_capture(sitl: Sitl, gcs: Session) -> bytes:
    """Arm and disarm with the owner's session; return the signed arm packet it sent."""
    sent: list[bytes] = []
    gcs.add_raw_hook(lambda packet, direction: sent.append(packet) if direction == "out" else None)
    wait_sim_s(sitl, 0.6)                           # GPS fix: arming allowed
    gcs.autopilot.arm()
    assert vehicle_state(sitl)[0] is True
    gcs.autopilot.disarm()
    assert vehicle_state(sitl)[0] is False
    parser = mavlink2.MAVLink(None)
    arms = [p for p in sent if p[0] == 0xFD and int.from_bytes(p[7:10], "little") == 76
            and parser.decode(bytearray(p)).param1 == 1]
    assert arms and all(p[2] & 1 for p in arms)     # signed
    return arms[0]


def test_security_replayed_arm_through_the_owners_socket_is_rejected() -> None:
    with vehicle() as sitl, Session(f"udpout://127.0.0.1:{sitl.ports[0]}", signing_key=KEY) as gcs:
        gcs.wait_vehicle(timeout_s=5.0)
        arm = _arm_and_capture(sitl, gcs)
        errors_before = sitl.links[0].rx_errors
        own_socket = gcs._conn.port        # same source address as the genuine packets
        for _ in range(3):
            own_socket.sendto(arm, ("127.0.0.1", sitl.ports[0]))
        wait_sim_s(sitl, 0.5)
        assert vehicle_state(sitl)[0] is False
        assert sitl.links[0].rx_errors >= errors_before + 3


def test_security_replayed_arm_from_another_address_is_rejected() -> None:
    with vehicle() as sitl, Session(f"udpout://127.0.0.1:{sitl.ports[0]}", signing_key=KEY) as gcs:
        gcs.wait_vehicle(timeout_s=5.0)
        arm = _arm_and_capture(sitl, gcs)
        attacker = attacker_socket()
        try:
            attacker.sendto(arm, ("127.0.0.1", sitl.ports[0]))
            wait_sim_s(sitl, 0.5)
            armed = vehicle_state(sitl)[0]
            answered = not silent(attacker, 0.3)
        finally:
            attacker.close()
            if vehicle_state(sitl)[0]:
                gcs.autopilot.disarm()
        assert not armed and not answered


def _forged(message_factory: Any, link_id: int) -> bytes:
    """A packet claiming to be the vehicle's (1/1), signed with a wrong key, stamped at the
    end of time: pymavlink's stock check records the timestamp before the signature."""
    forger = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    forger.signing.secret_key = WRONG_KEY
    forger.signing.link_id = link_id
    forger.signing.timestamp = 2**48 - 10
    forger.signing.sign_outgoing = True
    return bytes(message_factory(forger).pack(forger))


def test_security_forged_signatures_do_not_cut_the_ground_station_off() -> None:
    with vehicle() as sitl, Session(f"udpout://127.0.0.1:{sitl.ports[0]}", signing_key=KEY) as gcs:
        gcs.wait_vehicle(timeout_s=5.0)
        first = gcs.wait_message("HEARTBEAT", timeout_s=2.0)
        gcs_address = gcs._conn.port.getsockname()
        attacker = attacker_socket()
        try:
            unsigned = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
            for message in (unsigned.heartbeat_encode(2, 12, 129, 0, 4),      # "armed"
                            unsigned.command_ack_encode(ARM_DISARM, 0, 0, 0, 255, 190)):
                attacker.sendto(bytes(message.pack(unsigned)), gcs_address)
            for link_id in range(256):   # whatever link id the vehicle signs with
                attacker.sendto(_forged(lambda m: m.heartbeat_encode(2, 12, 0, 0, 0), link_id),
                                gcs_address)
                attacker.sendto(_forged(lambda m: m.command_ack_encode(ARM_DISARM, 0, 0, 0, 255, 190),
                                        link_id), gcs_address)
                if link_id % 16 == 15:   # paced: a burst of 512 overflowed a loaded receiver's
                    time.sleep(0.002)    # socket buffer (255 of 512 arrived)
            deadline = time.monotonic() + 3.0
            while gcs.bad_packets < 256 and time.monotonic() < deadline:
                time.sleep(0.02)
            assert gcs.bad_packets >= 256          # the forgeries arrived and were refused
            later = gcs.wait_message("HEARTBEAT", timeout_s=2.0)
            assert later._signed and later.custom_mode == first.custom_mode
            assert not gcs.autopilot.is_armed()
            assert gcs.autopilot.commands.long(REQUEST_MESSAGE, (AUTOPILOT_VERSION_ID,)).result == 0
        finally:
            attacker.close()


def test_security_signing_survives_reconnect_and_vehicle_restart() -> None:
    with vehicle() as sitl:
        port = sitl.ports[0]
        gcs = Session(f"udpout://127.0.0.1:{port}", signing_key=KEY)
        stamps: list[int] = []
        gcs.add_raw_hook(lambda p, d: stamps.append(int.from_bytes(p[-12:-6], "little"))
                         if d == "out" else None)
        try:
            gcs.open()
            gcs.wait_vehicle(timeout_s=5.0)
            gcs.reconnect()           # new socket, same key and link id, clock continues
            assert gcs.autopilot.commands.long(REQUEST_MESSAGE, (AUTOPILOT_VERSION_ID,)).result == 0
            sitl.stop()               # the vehicle reboots on the same port, same key
            with vehicle(port=port) as rebooted:
                hb = gcs.wait_message("HEARTBEAT", timeout_s=5.0)
                assert hb._signed
                assert gcs.autopilot.commands.long(REQUEST_MESSAGE,
                                                   (AUTOPILOT_VERSION_ID,)).result == 0
                assert rebooted.autopilot.now_s < 30.0     # really a fresh vehicle
        finally:
            gcs.close()
    assert len(stamps) >= 4 and stamps == sorted(stamps) and len(set(stamps)) == len(stamps)


def test_security_replayed_vehicle_packets_are_refused_also_after_a_reconnect() -> None:
    with vehicle() as sitl, Session(f"udpout://127.0.0.1:{sitl.ports[0]}", signing_key=KEY) as gcs:
        gcs.wait_vehicle(timeout_s=5.0)
        received: list[bytes] = []
        gcs.add_raw_hook(lambda p, d: received.append(p) if d == "in" else None)
        wait_sim_s(sitl, 0.6)
        gcs.autopilot.arm()
        armed_heartbeats = [p for p in received if p[7:10] == b"\0\0\0" and p[5:7] == b"\x01\x01"
                            and mavlink2.MAVLink(None).decode(bytearray(p)).base_mode & 128]
        gcs.autopilot.disarm()
        assert armed_heartbeats
        for reconnect in (False, True):
            replayer = attacker_socket()
            try:
                with sitl.lock, gcs.subscribe("HEARTBEAT") as heartbeats:
                    # the vehicle is frozen: the replays arrive before any genuine packet
                    if reconnect:
                        gcs.reconnect()
                        gcs.send_heartbeat()        # binds the new socket
                    for packet in armed_heartbeats[-3:]:
                        replayer.sendto(packet, ("127.0.0.1", gcs._conn.port.getsockname()[1]))
                    time.sleep(0.3)
                    seen = []
                    while (hb := heartbeats.poll()) is not None:
                        seen.append(hb)
            finally:
                replayer.close()
            assert not any(hb.base_mode & 128 for hb in seen), f"replay accepted (reconnect={reconnect})"
            gcs.wait_message("HEARTBEAT", timeout_s=2.0)
            assert not gcs.autopilot.is_armed()

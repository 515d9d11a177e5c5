"""The ground station's receiver under hostile datagrams: frames of the messages mavplan
reads (HEARTBEAT, STATUSTEXT, COMMAND_ACK, mission protocol, positions, parameters) with
random payloads and correct CRCs, truncated frames and lying length fields, all claiming
to come from the vehicle, on an unsigned link. The receive thread survives, keeps
delivering the real vehicle's messages, and mode decoding never raises."""

from __future__ import annotations

import random
import socket
import struct
import time

from pymavlink.dialects.v20 import common as mavlink2

from mavplan.link.session import Session
from sitl.server import Sitl, SitlConfig

N_DATAGRAMS = 2000


def _seeds(rng: random.Random) -> list[bytes]:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    messages = [
        mav.heartbeat_encode(2, 12, rng.randrange(256), rng.randrange(2**32), 4),
        mav.statustext_encode(4, bytes(rng.randrange(256) for _ in range(50))),
        mav.command_ack_encode(400, 0, 0, 0, 255, 190),
        mav.mission_count_encode(255, 190, 5, 0),
        mav.mission_request_int_encode(255, 190, 3, 0),
        mav.mission_item_int_encode(255, 190, 0, 3, 16, 0, 1, 0, 0, 0, 0, 1, 2, 3.0, 0),
        mav.mission_ack_encode(255, 190, 0, 0),
        mav.local_position_ned_encode(1, 1, 2, 3, 4, 5, 6),
        mav.global_position_int_encode(1, 2, 3, 4, 5, 6, 7, 8, 9),
        mav.home_position_encode(1, 2, 3, 4, 5, 6, [1, 0, 0, 0], 0, 0, 0),
        mav.param_value_encode(b"\xff\xfeX", 1.0, 9, 5, 3),
        mav.extended_sys_state_encode(0, 1),
        mav.timesync_encode(1, 2),
    ]
    return [bytes(m.pack(mav)) for m in messages]


def _recrc(frame: bytearray) -> bytes:
    """A correct CRC for the (possibly changed) message id and length."""
    n = frame[1]
    cls = mavlink2.mavlink_map.get(frame[7] | frame[8] << 8 | frame[9] << 16)
    if cls is None or len(frame) < 12 + n:
        return bytes(frame)
    crc = mavlink2.x25crc(bytes(frame[1:10 + n]))
    crc.accumulate(struct.pack("B", cls.crc_extra))
    frame[10 + n:12 + n] = struct.pack("<H", crc.crc)
    return bytes(frame[:12 + n])


def _datagrams(rng: random.Random) -> list[bytes]:
    seeds = _seeds(rng)
    out = []
    for i in range(N_DATAGRAMS):
        frame = bytearray(rng.choice(seeds))
        if i % 3 == 0:     # random payload bytes, sometimes another message id
            for j in range(10, len(frame) - 2):
                if rng.random() < 0.3:
                    frame[j] = rng.randrange(256)
            if rng.random() < 0.2:
                frame[7] = rng.randrange(256)
            out.append(_recrc(frame))
        elif i % 3 == 1:   # cut short, junk after
            out.append(bytes(frame[:rng.randrange(len(frame))]) + rng.randbytes(rng.randrange(30)))
        else:              # the length field lies
            frame[1] = rng.randrange(256)
            out.append(_recrc(frame))
    return out


def test_fuzz_ground_station_receiver_survives_hostile_datagrams() -> None:
    rng = random.Random(7)
    datagrams = _datagrams(rng)
    sitl = Sitl(SitlConfig(endpoints=["udpin://127.0.0.1:0"], speed=5.0))
    sitl.start()
    blaster = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    session = Session(f"udpout://127.0.0.1:{sitl.ports[0]}")
    try:
        session.open()
        session.wait_vehicle(timeout_s=5.0)
        modes: list[str] = []
        session.on_message(["HEARTBEAT"],
                           lambda hb: modes.append(session.autopilot.decode_mode(hb.base_mode,
                                                                                  hb.custom_mode)))
        address = ("127.0.0.1", session._conn.port.getsockname()[1])
        for k, datagram in enumerate(datagrams):
            blaster.sendto(datagram, address)
            if k % 50 == 49:
                # Let the receiver keep up: a loopback socket buffer holds only ~200 small
                # datagrams (each costs a kernel buffer), and a loaded machine is slow to drain.
                time.sleep(0.01)
        deadline = time.monotonic() + 3.0
        while session.bad_packets < N_DATAGRAMS // 3 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert session._thread is not None and session._thread.is_alive()
        assert session.bad_packets >= N_DATAGRAMS // 3          # most junk seen and refused
        assert session.callback_errors == 0, session.last_callback_error
        before = session.packets_in
        real = session.wait_message("HEARTBEAT", timeout_s=3.0,
                                    condition=lambda hb: hb.custom_mode == sitl.autopilot.mode.value[0] << 16
                                    | sitl.autopilot.mode.value[1] << 24)
        assert real.get_srcSystem() == 1 and session.packets_in > before
        assert modes   # hostile modes decoded (to UNKNOWN at worst), never raised
    finally:
        session.close()
        blaster.close()
        sitl.stop()

"""Garbage, mutated frames, bad CRCs, unknown ids, MAVLink 1 and absurd values: the vehicle
keeps heartbeating and answering."""

from __future__ import annotations

import random
import socket
import struct

from pymavlink.dialects.v20 import common as mavlink2
from sitl_ap_helpers import gcs_for, running_sitl, wait_until

N_DATAGRAMS = 100_000
N_OVER_SOCKET = 3_000


def _seed_packets(rng: random.Random) -> list[bytes]:
    """Valid packets of the kinds the vehicle acts on, with hostile field values."""
    mav = mavlink2.MAVLink(None, srcSystem=77, srcComponent=190)
    v1 = mavlink2.MAVLink(None, srcSystem=78, srcComponent=190)
    nasty = [float("nan"), float("inf"), -float("inf"), 1e38, -1e38, 0.0, 1.0, 21196.0, -1.0]
    out = []
    for _ in range(200):
        f = [rng.choice(nasty + [rng.uniform(-1e6, 1e6)]) for _ in range(7)]
        cmd = rng.choice([22, 176, 178, 179, 192, 300, 510, 511, 512, 520, 224, 193, 17, 20, 21, 31000])
        msgs = [
            mav.command_long_encode(1, 1, cmd, 0, *f),
            mav.command_int_encode(1, 1, rng.randrange(20), cmd, 0, 0, *f[:4],
                                   rng.randrange(-2**31, 2**31), rng.randrange(-2**31, 2**31), f[6]),
            mav.set_position_target_local_ned_encode(0, 1, 1, rng.randrange(256), rng.randrange(65536), *f[:6],
                                                     *f[:3], f[3], f[4]),
            mav.set_position_target_global_int_encode(0, 1, 1, rng.randrange(256), rng.randrange(65536),
                                                      rng.randrange(-2**31, 2**31), rng.randrange(-2**31, 2**31),
                                                      f[0], *f[:6], f[1], f[2]),
            mav.mission_count_encode(1, 1, rng.randrange(65536), rng.choice([0, 1, 2, 3, 255])),
            mav.mission_item_int_encode(1, 1, rng.randrange(65536), rng.randrange(256), rng.randrange(65536),
                                        0, 1, *f[:4], rng.randrange(-2**31, 2**31), rng.randrange(-2**31, 2**31),
                                        f[5], rng.choice([0, 1, 2, 7])),
            mav.mission_request_int_encode(1, 1, rng.randrange(65536), rng.choice([0, 1, 2, 9])),
            mav.param_set_encode(1, 1, rng.choice([b"MIS_TAKEOFF_ALT", b"COM_OBL_ACT", b"\xff\xfe", b"X" * 16]),
                                 f[0], rng.randrange(256)),
            mav.param_request_read_encode(1, 1, b"NAV_ACC_RAD", rng.randrange(-32768, 32768)),
            mav.file_transfer_protocol_encode(0, 1, 1, [rng.randrange(256) for _ in range(251)]),
            mav.timesync_encode(0, rng.randrange(-2**63, 2**63)),
            mav.set_mode_encode(1, rng.randrange(256), rng.randrange(2**32)),
            v1.heartbeat_encode(6, 8, 0, 0, 0),
        ]
        for m in msgs:
            out.append(bytes(m.pack(mav if m is not msgs[-1] else v1, force_mavlink1=m is msgs[-1])))
    return out


def _recrc(frame: bytearray) -> bytes:
    """Give a mutated MAVLink 2 frame a valid CRC for its (possibly new) message id."""
    if len(frame) < 12 or frame[0] != 0xFD:
        return bytes(frame)
    n = frame[1]
    msgid = frame[7] | frame[8] << 8 | frame[9] << 16
    cls = mavlink2.mavlink_map.get(msgid)
    if cls is None or len(frame) < 10 + n + 2:
        return bytes(frame)
    crc = mavlink2.x25crc(frame[1:10 + n])
    crc.accumulate(struct.pack("B", cls.crc_extra))
    frame[10 + n:12 + n] = struct.pack("<H", crc.crc)
    return bytes(frame[:12 + n])


def _datagrams(rng: random.Random, n: int) -> list[bytes]:
    seeds = _seed_packets(rng)
    out = []
    for i in range(n):
        kind = i % 5
        if kind == 0:  # pure noise, sometimes starting with a frame marker
            d = rng.randbytes(rng.randrange(0, 64))
            out.append(bytes([rng.choice([0xFD, 0xFE, 0x00])]) + d)
        elif kind == 1:  # a valid hostile packet
            out.append(rng.choice(seeds))
        elif kind == 2:  # bit flips (bad CRC, mostly)
            d = bytearray(rng.choice(seeds))
            for _ in range(rng.randrange(1, 4)):
                d[rng.randrange(len(d))] ^= 1 << rng.randrange(8)
            out.append(bytes(d))
        elif kind == 3:  # random payload with a correct CRC: the handlers see garbage fields
            d = bytearray(rng.choice(seeds))
            noise = rng.randbytes(len(d))
            for j in range(10, len(d) - 2, rng.randrange(2, 5)):
                d[j] = noise[j]
            if rng.random() < 0.2:  # or a different (possibly unknown) message id
                d[7] = rng.randrange(256)
            out.append(_recrc(d))
        else:  # truncated, concatenated, and length-field lies
            a, b = rng.choice(seeds), rng.choice(seeds)
            d = bytearray(a[: rng.randrange(len(a))] + b)
            if len(d) > 2 and rng.random() < 0.5:
                d[1] = rng.randrange(256)
            out.append(bytes(d))
    return out


def test_garbage_never_stops_the_vehicle() -> None:
    rng = random.Random(20240613)
    datagrams = _datagrams(rng, N_DATAGRAMS)
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))  # replies to the fuzzer land here, unread
    try:
        with running_sitl(speed=4.0) as sitl:
            handled = 0
            for d in datagrams[N_OVER_SOCKET:]:
                handled += sitl.feed(d, sink.getsockname())
            blaster = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                for d in datagrams[:N_OVER_SOCKET]:
                    blaster.sendto(d, ("127.0.0.1", sitl.ports[0]))
            finally:
                blaster.close()
            assert handled > N_DATAGRAMS // 5  # many hostile-but-valid messages got through to handlers
            assert sitl.loop_errors == 0, sitl.last_loop_error
            with gcs_for(sitl) as gcs:
                t0 = gcs.recv("HEARTBEAT", 3.0).get_srcSystem()
                assert t0 == 1
                stamps = []
                while len(stamps) < 3:
                    hb = gcs.recv("SYSTEM_TIME", 3.0)
                    assert hb is not None
                    stamps.append(hb.time_boot_ms)
                assert stamps[0] < stamps[1] < stamps[2]      # simulated time still runs
                assert gcs.command(512, 148).result == 0       # and it still answers
                wait_until(lambda: sitl.autopilot.sim.status.name in ("RUNNING", "CRASHED"), 1)
            errors = sitl.autopilot.handler_errors
            assert errors == 0, sitl.autopilot.last_handler_error
            assert sitl.autopilot.telemetry_errors == 0, sitl.autopilot.last_telemetry_error
            assert sitl.loop_errors == 0, sitl.last_loop_error
            assert sitl.links[0].rx_errors > N_DATAGRAMS // 10
    finally:
        sink.close()

"""The lossy relay's bandwidth cap, packet log, cut windows and retargeting, on loopback."""

from __future__ import annotations

import socket
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "link"))
from lossy_relay import Impairment, LossyRelay, mavlink_ids  # noqa: E402

from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402


def udp_socket(timeout_s: float = 0.05) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(timeout_s)
    return sock


def receive_all(sock: socket.socket, quiet_s: float) -> list[tuple[float, bytes]]:
    """Datagrams until `quiet_s` passes without one (bounded by the socket timeout)."""
    got = []
    last = time.monotonic()
    while time.monotonic() - last < quiet_s:
        try:
            data = sock.recv(65535)
        except socket.timeout:
            continue
        last = time.monotonic()
        got.append((last, data))
    return got


def test_bandwidth_cap_paces_the_uplink_and_drops_beyond_the_backlog() -> None:
    vehicle, gcs = udp_socket(), udp_socket()
    cap = Impairment(bandwidth_bytes_s=20_000.0, max_backlog_s=0.25)
    with LossyRelay(vehicle.getsockname(), up=cap, seed=1) as relay:
        start = time.monotonic()
        for _ in range(100):                      # 100 kB offered at once: 5 s at the cap
            gcs.sendto(b"x" * 1000, ("127.0.0.1", relay.front_port))
        got = receive_all(vehicle, quiet_s=0.5)
    span_s = got[-1][0] - start
    stats = relay.stats["up"]
    print(f"\n{len(got)} of 100 delivered in {span_s:.2f} s, {stats}")
    # Only about backlog × rate fits (0.25 s × 20 kB/s = 5 packets, +1 on the wire).
    # (the kernel may drop a few of the burst before the relay reads them)
    assert 4 <= len(got) <= 8 and stats.throttled == stats.received - len(got) == stats.dropped
    assert stats.received >= 50
    assert span_s >= (len(got) - 1) * 1000 / 20_000.0 - 0.01     # never faster than the cap
    vehicle.close()
    gcs.close()


def test_log_records_message_ids_cuts_and_what_was_dropped() -> None:
    vehicle, gcs = udp_socket(), udp_socket()
    mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    heartbeat = mav.heartbeat_encode(6, 8, 0, 0, 0).pack(mav)
    setpoint = mav.set_position_target_local_ned_encode(0, 1, 1, 1, 0, *([0.0] * 11)).pack(mav)
    assert mavlink_ids(heartbeat + setpoint) == ((0, 84), 255)
    with LossyRelay(vehicle.getsockname(), seed=1, record=True) as relay:
        gcs.sendto(heartbeat, ("127.0.0.1", relay.front_port))
        assert receive_all(vehicle, 0.2)
        relay.cut(0.3)
        gcs.sendto(setpoint, ("127.0.0.1", relay.front_port))
        time.sleep(0.4)
        gcs.sendto(setpoint, ("127.0.0.1", relay.front_port))
        assert len(receive_all(vehicle, 0.2)) == 1
        other = udp_socket()
        relay.retarget(other.getsockname())
        gcs.sendto(heartbeat, ("127.0.0.1", relay.front_port))
        assert len(receive_all(other, 0.2)) == 1
    (cut_start, cut_end), = relay.cuts
    assert abs(cut_end - cut_start - 0.3) < 1e-9
    log = [(r.message_ids, r.forwarded, cut_start <= r.wall_s < cut_end) for r in relay.log]
    assert log == [((0,), True, False), ((84,), False, True), ((84,), True, False),
                   ((0,), True, False)]
    assert all(r.direction == "up" and r.system_id == 255 for r in relay.log)
    for sock in (vehicle, gcs, other):
        sock.close()

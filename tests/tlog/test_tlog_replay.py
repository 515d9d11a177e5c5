"""Replay into a pymavlink listener on loopback: same bytes, same spacing (compressed by --speed)."""

from __future__ import annotations

import math
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from mavplan.cli.main import main
from mavplan.errors import InputError, LinkError
from mavplan.link.endpoints import open_connection, parse_endpoint
from mavplan.tlog import Tlog
from mavplan.tlog.replay import replay, replay_schedule, replay_to
from mavplan.tlog.synthetic import flight_packets
from mavplan.tlog.writer import tlog_bytes


def free_udp_port() -> int:
    """A loopback UDP port nobody is bound to now (for endpoints that bind it themselves)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


class Listener:
    """pymavlink udpin on a free loopback port, collecting (arrival s, raw packet)."""

    def __init__(self) -> None:
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", dialect="ardupilotmega")
        self.port = self.conn.port.getsockname()[1]
        self.received: list[tuple[float, bytes]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is not None and msg.get_type() != "BAD_DATA":
                self.received.append((time.monotonic(), bytes(msg.get_msgbuf())))

    def wait_for(self, n: int, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while len(self.received) < n and time.monotonic() < deadline:
            time.sleep(0.01)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)
        self.conn.close()


@pytest.fixture()
def listener():  # type: ignore[no-untyped-def]
    lis = Listener()
    try:
        yield lis
    finally:
        lis.close()


@pytest.fixture(scope="module")
def real_slice(testdata: Path) -> Tlog:
    """The first 15 s of a real ArduCopter flight (MAVLink 2)."""
    full = Tlog.open(testdata / "tlogs" / "bruno_20211202-132614.tlog")
    end = int(np.searchsorted(full.time_us, full.time_us[0] + 15_000_000))
    return Tlog(full.data[: int(full.offset[end])])


def test_replay_reproduces_bytes_and_spacing(listener: Listener, real_slice: Tlog) -> None:
    speed = 20.0
    conn = open_connection(parse_endpoint(f"udpout://127.0.0.1:{listener.port}"), 255, 190)
    try:
        result = replay(real_slice, conn.write, speed=speed)
    finally:
        conn.close()
    rows = real_slice.rows()
    listener.wait_for(len(rows), 5.0)
    assert result.sent == len(rows) > 300
    assert [p for _, p in listener.received] == [real_slice.packet(int(i)) for i in rows]
    arrival = np.array([t for t, _ in listener.received])
    expected = replay_schedule(real_slice.time_us[rows]) / speed
    # Relative to the median offset (the first packet may wait for the listener to wake up).
    error = arrival - expected
    error -= np.median(error)
    assert np.median(np.abs(error)) < 0.005
    assert np.percentile(np.abs(error), 95) < 0.05
    slope = np.polyfit(expected, arrival, 1)[0]  # no drift: spacing scaled by exactly 1/speed
    assert abs(slope - 1.0) < 0.05  # loose: a loaded machine delays the listener; the exact
    # no-drift property is checked on a simulated clock below
    assert abs(result.wall_s - expected[-1]) < 0.1


def test_cli_replay_filters_type_and_source(listener: Listener, real_slice: Tlog,
                                            tmp_path: Path) -> None:
    path = tmp_path / "slice.tlog"
    path.write_bytes(real_slice.data)
    status = main(["replay", str(path), "--to", f"udpout://127.0.0.1:{listener.port}",
                   "--speed", "50", "--type", "HEARTBEAT", "--type", "ATTITUDE",
                   "--sysid", "10", "--quiet"])
    assert status == 0
    expected = [real_slice.packet(int(i)) for i in real_slice.rows(["HEARTBEAT", "ATTITUDE"], 10)]
    listener.wait_for(len(expected), 5.0)
    assert [p for _, p in listener.received] == expected
    assert len(expected) > 20


def test_deadlines_do_not_drift_and_backward_jumps_add_no_wait() -> None:
    stamps = np.array([0, 100_000, 200_000, 150_000, 250_000, 1_250_000]) + 1_700_000_000_000_000
    assert replay_schedule(stamps).tolist() == pytest.approx([0, 0.1, 0.2, 0.2, 0.25, 1.25])
    packets = flight_packets(2.0)
    tlog = Tlog(tlog_bytes(packets))
    now = [100.0]
    sent_at: list[float] = []

    def sleep(s: float) -> None:  # simulated clock; every sleep oversleeps by 3 ms
        now[0] += s + 0.003

    replay(tlog, lambda _: sent_at.append(now[0]), speed=4.0, clock=lambda: now[0], sleep=sleep)
    expected = 100.0 + replay_schedule(tlog.time_us) / 4.0
    lateness = np.array(sent_at) - expected
    assert lateness.max() <= 0.003 + 1e-9 and lateness.min() >= -1e-9


def test_cli_rejects_bad_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "none.tlog"
    assert main(["replay", str(missing), "--to", "udpout://127.0.0.1:9"]) == 2
    assert "cannot read tlog" in capsys.readouterr().err
    path = tmp_path / "x.tlog"
    path.write_bytes(b"")
    assert main(["replay", str(path), "--to", "bogus://x"]) == 2
    assert main(["replay", str(path), "--to", "udpout://127.0.0.1:9", "--type", "NOPE"]) == 2
    assert main(["replay", str(path), "--to", "udpout://127.0.0.1:9", "--speed", "0"]) == 2


def test_udpin_waits_for_a_peer_then_answers_it(real_slice: Tlog, tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    port = free_udp_port()
    path = tmp_path / "slice.tlog"
    path.write_bytes(real_slice.data)
    status: list[int] = []
    runner = threading.Thread(target=lambda: status.append(main(
        ["replay", str(path), "--to", f"udpin://127.0.0.1:{port}", "--speed", "100",
         "--type", "HEARTBEAT"])), daemon=True)
    runner.start()
    peer = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=245)
    got: list[bytes] = []
    try:
        deadline = time.monotonic() + 10.0
        while runner.is_alive() and time.monotonic() < deadline:
            peer.mav.heartbeat_send(6, 8, 0, 0, 0)
            msg = peer.recv_match(type="HEARTBEAT", blocking=True, timeout=0.05)
            if msg is not None:
                got.append(bytes(msg.get_msgbuf()))
        runner.join(timeout=10.0)
        while (msg := peer.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)) is not None:
            got.append(bytes(msg.get_msgbuf()))
    finally:
        peer.close()
    assert status == [0]
    expected = [real_slice.packet(int(i)) for i in real_slice.rows(["HEARTBEAT"])]
    assert got == expected
    err = capsys.readouterr().err
    assert "packets" in err and err.count("\n") >= 2  # progress bar line, then the summary


@pytest.mark.peers
def test_mavsdk_watches_a_replayed_flight(real_slice: Tlog) -> None:
    """MAVSDK (a real MAVLink stack) takes the replayed ArduCopter log for a live vehicle."""
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.telemetry import Telemetry

    port = free_udp_port()
    with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as m:
        m.add_any_connection(f"udpin://127.0.0.1:{port}")
        conn = open_connection(parse_endpoint(f"udpout://127.0.0.1:{port}"), 255, 190)
        sender = threading.Thread(target=replay, args=(real_slice, conn.write),
                                  kwargs={"speed": 8.0}, daemon=True)
        sender.start()
        try:
            system = m.first_autopilot(5.0)
            assert system is not None
            telemetry = Telemetry(system)
            deadline = time.monotonic() + 5.0
            lat = math.nan
            while time.monotonic() < deadline and not abs(lat) > 1.0:  # NaN until a fix
                lat = telemetry.position().latitude_deg
                time.sleep(0.05)
            assert abs(lat - (-15.84)) < 0.01  # the Brasilia flight, as if live
        finally:
            sender.join(timeout=10.0)
            conn.close()


@pytest.mark.peers
def test_mavproxy_watches_a_replay_and_its_tlog_reads_back(real_slice: Tlog,
                                                            tmp_path: Path) -> None:
    """replay -> MAVProxy (non-interactive) -> MAVProxy's own tlog -> our reader."""
    import subprocess
    import sys

    port = free_udp_port()
    mavproxy = subprocess.Popen(
        [sys.executable, str(Path(sys.executable).parent / "mavproxy.py"),
         f"--master=udpin:127.0.0.1:{port}", "--non-interactive",
         f"--state-basedir={tmp_path}", "--aircraft=replayed",
         "--cmd=set requireexit True; repeat add 3 exit"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=tmp_path)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(mavproxy.stdout.readline, "")),
                              daemon=True)  # type: ignore[union-attr]
    reader.start()
    try:
        deadline = time.monotonic() + 20.0  # MAVProxy imports its modules before it listens
        while not any("Waiting for heartbeat" in line for line in lines):
            assert time.monotonic() < deadline and mavproxy.poll() is None, lines
            time.sleep(0.05)
        conn = open_connection(parse_endpoint(f"udpout://127.0.0.1:{port}"), 255, 190)
        try:
            sent = replay(real_slice, conn.write, speed=20.0).sent
        finally:
            conn.close()
        mavproxy.wait(timeout=30)
        reader.join(timeout=5)
        output = "".join(lines)
    finally:
        if mavproxy.poll() is None:
            mavproxy.kill()
            mavproxy.wait(timeout=10)
    assert "Detected vehicle 10:1" in output
    logs = sorted(tmp_path.glob("replayed/logs/*/flight*/flight.tlog"))
    assert len(logs) == 1
    theirs = Tlog.open(logs[0])
    incoming = theirs.rows()[(theirs.time_us[theirs.rows()] & 3) == 0]
    outgoing = theirs.rows()[(theirs.time_us[theirs.rows()] & 3) == 3]
    # MAVProxy may leave out packets while it sets itself up (its first second of vehicle
    # traffic); it never reorders or alters one.
    ours = [real_slice.packet(int(i)) for i in real_slice.rows()]
    got = [theirs.packet(int(i)) for i in incoming]
    assert len(got) >= 0.8 * sent
    position = iter(ours)
    assert all(any(packet == candidate for candidate in position) for packet in got), \
        "MAVProxy's log is not an in-order subsequence of the replayed packets"
    assert outgoing.size > 0 and set(theirs.sysid[outgoing].tolist()) == {255}
    assert theirs.stats().bad_crc == 0


def test_replay_to_a_url_as_a_library_call(listener: Listener) -> None:
    log = Tlog(tlog_bytes(flight_packets(3.0)))
    with pytest.raises(InputError, match="NOT_A_MESSAGE"):
        replay_to(log, f"udpout://127.0.0.1:{listener.port}", types=["NOT_A_MESSAGE"])
    assert listener.received == []  # refused before anything was sent
    result = replay_to(log, f"udpout://127.0.0.1:{listener.port}", speed=50.0,
                       types=["HEARTBEAT"], sysid=1)
    expected = [log.packet(int(i)) for i in log.rows(["HEARTBEAT"], 1)]
    listener.wait_for(len(expected), 5.0)
    assert result.sent == len(expected) == 4
    assert [p for _, p in listener.received] == expected


def test_replay_to_udpin_without_a_peer_is_a_link_error() -> None:
    port = free_udp_port()
    log = Tlog(tlog_bytes(flight_packets(1.0)))
    with pytest.raises(LinkError, match="no peer sent a packet within 0 s"):
        replay_to(log, f"udpin://127.0.0.1:{port}", peer_wait_s=0.3)

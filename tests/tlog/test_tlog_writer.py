"""TlogWriter: files that pymavlink, mavlogdump and our reader read back; crash-safe records."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from mavplan.tlog import LINK_OUTGOING, Tlog, TlogWriter
from mavplan.tlog.synthetic import flight_packets

PACKETS = flight_packets(3.0, mavlink1=False)
MAVLOGDUMP = Path(sys.executable).parent / "mavlogdump.py"


def _write(path: Path) -> None:
    with TlogWriter(path) as log:
        for i, (t, packet) in enumerate(PACKETS):
            log.write(packet, t, outgoing=bool(i % 3 == 0), link=1)


def test_round_trip_through_pymavlink(tmp_path: Path) -> None:
    path = tmp_path / "flight.tlog"
    _write(path)
    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    seen = []
    try:
        while (msg := conn.recv_match()) is not None:
            seen.append((bytes(msg.get_msgbuf()), round(msg._timestamp * 1e6), msg._link))
    finally:
        conn.close()
    expected = [(p, (t & ~3) | (LINK_OUTGOING if i % 3 == 0 else 1), 3 if i % 3 == 0 else 1)
                for i, (t, p) in enumerate(PACKETS)]
    assert len(seen) == len(expected)
    assert [s[0] for s in seen] == [e[0] for e in expected]
    assert [s[2] for s in seen] == [e[2] for e in expected]
    # pymavlink's float seconds lose sub-µs precision only.
    assert max(abs(s[1] - e[1]) for s, e in zip(seen, expected)) <= 1
    tlog = Tlog.open(path)
    assert tlog.stats().good == len(PACKETS)
    assert tlog.time_us.tolist() == [e[1] for e in expected]


def test_mavlogdump_reads_it_and_filters_links(tmp_path: Path) -> None:
    path = tmp_path / "flight.tlog"
    _write(path)
    out = subprocess.run([sys.executable, str(MAVLOGDUMP), "--format", "json", str(path)],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    rows = [json.loads(line) for line in out.splitlines()]
    assert len(rows) == len(PACKETS)
    assert sum(r["meta"]["type"] == "HEARTBEAT" for r in rows) == 8
    assert abs(rows[-1]["meta"]["timestamp"] - PACKETS[-1][0] * 1e-6) < 1e-5
    # MAVProxy's convention: link 3 = packets this station sent.
    sent = subprocess.run([sys.executable, str(MAVLOGDUMP), "--link", "3", "--format", "json",
                           str(path)], capture_output=True, text=True, timeout=60, check=True)
    assert len(sent.stdout.splitlines()) == len(range(0, len(PACKETS), 3))


def test_never_truncates_an_existing_log(tmp_path: Path) -> None:
    path = tmp_path / "old.tlog"
    path.write_bytes(b"precious")
    with pytest.raises(FileExistsError):
        TlogWriter(path)
    assert path.read_bytes() == b"precious"


def test_rejects_what_is_not_one_whole_packet(tmp_path: Path) -> None:
    with TlogWriter(tmp_path / "a.tlog") as log:
        packet = PACKETS[0][1]
        for bad in (b"hello world", packet[:-1], packet + b"\x00"):
            with pytest.raises(ValueError):
                log.write(bad)
        log.write(packet)
        assert log.records == 1
    assert len(Tlog.open(tmp_path / "a.tlog")) == 1
    with pytest.raises(ValueError):
        log.write(packet)


def test_setup_signing_with_its_key_is_never_logged(tmp_path: Path) -> None:
    from pymavlink.dialects.v20 import ardupilotmega as apm

    mav = apm.MAVLink(None, srcSystem=255, srcComponent=190)
    secret = bytes(range(32))
    setup = bytes(mav.setup_signing_encode(1, 1, secret, 123).pack(mav))
    with TlogWriter(tmp_path / "s.tlog") as log:
        assert log.write(setup) is False
        assert log.write(PACKETS[0][1]) is True
        assert (log.records, log.withheld_setup_signing) == (1, 1)
    data = (tmp_path / "s.tlog").read_bytes()
    assert secret not in data and len(Tlog(data)) == 1


def test_default_time_is_now(tmp_path: Path) -> None:
    before = time.time_ns() // 1000
    with TlogWriter(tmp_path / "now.tlog") as log:
        log.write(PACKETS[0][1])
    after = time.time_ns() // 1000
    assert before <= int(Tlog.open(tmp_path / "now.tlog").time_us[0]) <= after


CHILD = """
import sys, time
from mavplan.tlog import TlogWriter
from mavplan.tlog.synthetic import flight_packets
packets = flight_packets(1.0)
with TlogWriter(sys.argv[1]) as log:
    k = 0
    while True:
        t, p = packets[k % len(packets)]
        log.write(p, t + k)
        k += 1
        if k == 200:
            print("ready", flush=True)
"""


def test_killed_writer_leaves_whole_records(tmp_path: Path) -> None:
    path = tmp_path / "killed.tlog"
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(path)], stdout=subprocess.PIPE,
                             text=True)
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "ready"
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=10)
    stats = Tlog.open(path).stats()
    assert stats.records >= 200
    assert stats.truncated_tail_bytes == 0 and stats.garbage_bytes == 0
    assert stats.good == stats.records


def test_stamps_it_takes_itself_never_go_back(tmp_path: Path) -> None:
    """A receive thread and a send thread share the writer, as in `fly`: the records it
    stamps itself come out in time order, link bits included."""
    import threading

    path = tmp_path / "threads.tlog"
    packets = [p for _, p in PACKETS[:200]]
    with TlogWriter(path) as log:
        def pump(outgoing: bool) -> None:
            for _ in range(10):
                for packet in packets:
                    log.write(packet, outgoing=outgoing, link=2)
        threads = [threading.Thread(target=pump, args=(flag,)) for flag in (True, False)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(60.0)
    stamps = Tlog.open(path).time_us
    assert stamps.size == 2 * 10 * len(packets)
    assert (stamps[1:] >= stamps[:-1]).all()
    assert set((stamps & 3).tolist()) == {2, LINK_OUTGOING}


def test_a_raised_stamp_keeps_its_link_bits() -> None:
    from mavplan.tlog.writer import _not_before
    assert _not_before(1000, 900, None) == 1000
    assert _not_before(900, 1000, None) == 1000
    assert _not_before(1003, 1003, 0) == 1004            # same bucket, lower bits: next one
    assert _not_before(1001, 1003, 3) == 1003
    assert _not_before(1001, 1003, 1) == 1005
    assert _not_before(2000, 1003, 1) == 2001

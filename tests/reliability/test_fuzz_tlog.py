"""Fuzzing the tlog reader with pieces of real logs (../shared/testdata/tlogs) cut at any
byte and damaged: the reader never raises, its counts add up, and every record it keeps
from a log with Unix timestamps has a plausible Unix time, so the report never sees one
from a damaged byte. (tests/tlog fuzzes synthetic logs; this complements it with real
ones, cut mid-record.)"""

from __future__ import annotations

import io
import json
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
from fuzz_bounds import bounded_memory
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from mavplan.cli.main import main
from mavplan.report.flight import extract_flight
from mavplan.report.markdown import render_markdown
from mavplan.report.summary import summarise
from mavplan.tlog import Tlog
from mavplan.tlog.walk import EPOCH_MAX_US, EPOCH_MIN_US


class Logs(list):
    """The real logs' bytes; a short repr keeps hypothesis' reports readable."""

    def __repr__(self) -> str:
        return f"<{len(self)} real tlogs>"


@pytest.fixture(scope="module")
def real_tlogs(testdata: Path) -> Logs:
    return Logs(p.read_bytes() for p in sorted((testdata / "tlogs").glob("*.tlog")))


_EDIT = st.tuples(st.integers(0, 2**31), st.sampled_from(["flip", "insert", "marker", "delete"]),
                  st.binary(min_size=1, max_size=24))


def _damage(piece: bytes, edits: list[tuple[int, str, bytes]]) -> bytes:
    buf = bytearray(piece)
    for pos, op, blob in edits:
        if not buf:
            break
        pos %= len(buf)
        if op == "flip":
            buf[pos] ^= blob[0] | 1
        elif op == "insert":
            buf[pos:pos] = blob
        elif op == "marker":   # a fake start of frame: the hardest garbage to skip
            buf[pos:pos] = b"\xfd" + blob
        else:
            del buf[pos:pos + len(blob)]
    return bytes(buf)


@settings(max_examples=100, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                 HealthCheck.data_too_large])
@given(which=st.integers(0, 5), start=st.integers(0, 2**31), length=st.integers(0, 150_000),
       edits=st.lists(_EDIT, max_size=12))
def test_fuzz_tlog_reader_on_cut_and_damaged_real_logs(real_tlogs: list[bytes], which: int,
                                                       start: int, length: int,
                                                       edits: list) -> None:
    log = real_tlogs[which % len(real_tlogs)]
    start %= len(log)
    data = _damage(log[start:start + length], edits)
    with bounded_memory(f"reading and reporting a {len(data)}-byte piece"):
        _check_damaged_piece(data)


def _check_damaged_piece(data: bytes) -> None:
    tlog = Tlog(data)
    stats = tlog.stats()
    assert stats.good + stats.bad_crc + stats.unknown_msgid == stats.records == len(tlog)
    assert stats.garbage_bytes + stats.truncated_tail_bytes <= len(data)
    assert int(tlog.packet_len.sum()) + 8 * len(tlog) + stats.garbage_bytes \
        + stats.truncated_tail_bytes == len(data)             # every byte accounted for once
    epoch = tlog._walk.epoch_timestamps
    if epoch and len(tlog):
        # the real logs have Unix timestamps: once that is recognised no record with a
        # damaged time survives (a piece holding no plausible time at all keeps its own)
        assert EPOCH_MIN_US <= int(tlog.time_us.min()) and int(tlog.time_us.max()) <= EPOCH_MAX_US
    decoded = sum(1 for _ in tlog.messages())
    assert decoded <= stats.good
    report = summarise(extract_flight(tlog), "piece.tlog")   # also without Unix times
    json.dumps(report)
    render_markdown(report)


def _records(times_us: list[int], packet: bytes) -> bytes:
    return b"".join(t.to_bytes(8, "big") + packet for t in times_us)


def _heartbeat() -> bytes:
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    return bytes(mav.heartbeat_encode(2, 12, 0, 0, 3).pack(mav))


def test_fuzz_found_a_cut_log_whose_first_bytes_look_like_a_record() -> None:
    """Found by the fuzzer: a log cut so that its first 8 bytes are not a time but byte 8
    happens to be a start marker. The first record's time was never checked, and a start
    marker there turned time checks off for the whole log, so a time in year -43718
    reached the report."""
    hb = _heartbeat()
    t0 = 1_700_000_000_000_000
    junk = (2**64 - 1441745999289312747).to_bytes(8, "big") + hb   # a "record" with a bad time
    data = junk + _records([t0 + k * 1000 for k in range(5)], hb)
    tlog = Tlog(data)
    stats = tlog.stats()
    assert stats.good == 5 and stats.garbage_bytes == len(junk)
    assert tlog.time_us.tolist() == [t0 + k * 1000 for k in range(5)]
    # without any plausible Unix time the log keeps its own times (relative clocks)
    relative = Tlog(_records([5_000_000 + k for k in range(3)], hb))
    assert relative.stats().good == 3 and relative.time_us.tolist() == [5_000_000, 5_000_001, 5_000_002]


def test_fuzz_report_on_a_log_with_far_future_timestamps(tmp_path: Path) -> None:
    tlog = tmp_path / "future.tlog"
    tlog.write_bytes(_records([2**63 - 1 - k for k in range(3)][::-1], _heartbeat()))
    err = io.StringIO()
    with redirect_stdout(io.StringIO()), redirect_stderr(err):
        status = main(["report", str(tlog), "-o", str(tmp_path / "r"), "--no-plots"])
    assert status in (0, 2) and "Traceback" not in err.getvalue()


def test_fuzz_report_with_a_plan_on_a_log_without_a_track(tmp_path: Path) -> None:
    from mavplan.compiler import compile_mission
    from mavplan.mission import load_mission
    from mavplan.plan import save_plan

    mission = Path(__file__).resolve().parents[2] / "missions" / "campus_loop.waypoints"
    save_plan(compile_mission(load_mission(mission)), tmp_path / "p.mavplan.json")
    tlog = tmp_path / "empty.tlog"
    tlog.write_bytes(_records([1_700_000_000_000_000], _heartbeat()))   # no positions at all
    err = io.StringIO()
    with redirect_stdout(io.StringIO()), redirect_stderr(err):
        status = main(["report", str(tlog), "--plan", str(tmp_path / "p.mavplan.json"),
                       "-o", str(tmp_path / "r"), "--no-plots"])
    assert status == 0 and (tmp_path / "r" / "summary.md").is_file()
    assert "the log has no flown track to compare with the plan" in err.getvalue()


# --------------------------------------------- random and marker-heavy streams (no test data)
_MARKER_HEAVY = st.lists(st.sampled_from([0xFD, 0xFE, 0x00, 0xFF, 0x05]) | st.integers(0, 255),
                         max_size=4096).map(bytes)


def _synthetic_log() -> bytes:
    from mavplan.tlog.synthetic import flight_packets
    from mavplan.tlog.writer import tlog_bytes
    return tlog_bytes(flight_packets(1.0)[:40])


_SYNTHETIC = _synthetic_log()


@settings(max_examples=150, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(prefix=_MARKER_HEAVY, middle=st.binary(max_size=4096), suffix=_MARKER_HEAVY,
       repeat=st.integers(1, 64), with_log=st.booleans())
def test_fuzz_tlog_reader_on_random_and_marker_heavy_streams(prefix: bytes, middle: bytes,
                                                             suffix: bytes, repeat: int,
                                                             with_log: bool) -> None:
    """Any bytes, including long runs of start markers (the quadratic resync's worst case,
    multiplied by `repeat`): the reader never raises, every byte is counted once, and a good
    log in the middle is found whole."""
    log = _SYNTHETIC if with_log else b""
    data = prefix * repeat + log + middle + suffix * repeat
    with bounded_memory(f"reading a {len(data)}-byte stream"):
        tlog = Tlog(data)
    stats = tlog.stats()
    assert stats.good + stats.bad_crc + stats.unknown_msgid == stats.records == len(tlog)
    assert int(tlog.packet_len.sum()) + 8 * len(tlog) + stats.garbage_bytes \
        + stats.truncated_tail_bytes == len(data)
    assert stats.resyncs <= len(data) // 9 + 1          # each resync skips at least one byte
    if with_log and not prefix:
        assert stats.good >= 40

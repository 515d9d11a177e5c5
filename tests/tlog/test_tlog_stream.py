"""Streaming scan: chunk by chunk it finds exactly what one walk over the whole log finds,
and it never holds more than one chunk (plus what it was asked to keep)."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavplan.tlog import Tlog
from mavplan.tlog.stream import MAX_GAPS_LISTED, MIN_CHUNK_BYTES, iter_blocks, scan_tlog
from mavplan.tlog.synthetic import flight_packets
from mavplan.tlog.walk import MAX_RECORD_BYTES, PROBE_BYTES
from mavplan.tlog.writer import tlog_bytes

PACKETS = flight_packets(20.0) + flight_packets(5.0, mavlink1=True, start_us=1_700_000_030_000_000)
CLEAN = tlog_bytes(PACKETS)
KEEP = {"GLOBAL_POSITION_INT": None, "HEARTBEAT": ("base_mode", "custom_mode"),
        "STATUSTEXT": None}


def _write(tmp_path: Path, data: bytes, name: str = "log.tlog") -> Path:
    path = tmp_path / name
    path.write_bytes(data)
    return path


def _same_arrays(a, b) -> None:  # type: ignore[no-untyped-def]
    assert a.name == b.name and len(a) == len(b)
    np.testing.assert_array_equal(a.time_us, b.time_us)
    np.testing.assert_array_equal(a.sysid, b.sysid)
    np.testing.assert_array_equal(a.compid, b.compid)
    assert set(a.fields) == set(b.fields)
    for key in a.fields:
        np.testing.assert_array_equal(a[key], b[key])


def _seq_and_gaps_oracle(tlog: Tlog) -> tuple[dict, dict]:
    """Per source: lost packets from sequence steps; per system: gaps > 1 s, by a plain loop."""
    lost: dict[tuple[int, int], int] = {}
    last_seq: dict[tuple[int, int], int] = {}
    gaps: dict[int, list[tuple[int, int]]] = {}
    last_time: dict[int, int] = {}
    for i in tlog.rows():
        key = (int(tlog.sysid[i]), int(tlog.compid[i]))
        seq, t = int(tlog.seq[i]), int(tlog.time_us[i])
        if key in last_seq:
            step = (seq - last_seq[key] - 1) % 256
            lost[key] = lost.get(key, 0) + (step if step < 128 else 0)
        last_seq[key] = seq
        if key[0] in last_time and t - last_time[key[0]] > 1_000_000:
            gaps.setdefault(key[0], []).append((last_time[key[0]], t - last_time[key[0]]))
        last_time[key[0]] = t
    return lost, gaps


def _check_against_whole(path: Path, data: bytes, chunk_bytes: int) -> None:
    whole = Tlog(data)
    scan = scan_tlog(path, KEEP, chunk_bytes=chunk_bytes)
    assert scan.stats == whole.stats()
    for name, fields in KEEP.items():
        _same_arrays(scan.select(name), whole.select(name, fields))
    lost, gaps = _seq_and_gaps_oracle(whole)
    for (sysid, compid), count in lost.items():
        assert scan.sources.lost(sysid, compid)[0] == count
    for sysid in set(whole.sysid[whole.rows()].tolist()):
        assert scan.sources.gaps(sysid) == gaps.get(sysid, [])[:MAX_GAPS_LISTED]


@pytest.mark.parametrize("chunk_bytes", [MIN_CHUNK_BYTES, 5_000, 65_536, 8 << 20])
def test_chunks_find_what_the_whole_walk_finds(tmp_path: Path, chunk_bytes: int) -> None:
    # damage of every kind: garbage between records, a flipped byte (bad CRC), a gap,
    # garbage longer than a chunk, and a truncated tail
    cut = 1_700_000_010_000_000
    gapped = [(t, p) for t, p in PACKETS if not cut <= t < cut + 2_500_000]
    data = bytearray(tlog_bytes(gapped))
    data[5000:5000] = b"\xfd\x09" + bytes(range(200)) * 3
    data[40_000] ^= 0x55
    data[90_000:90_000] = b"\xfe" * 7000 + b"\x00\xfd" * 900
    data = bytes(data[:-7])
    path = _write(tmp_path, data)
    _check_against_whole(path, data, chunk_bytes)
    stats = Tlog(data).stats()
    assert stats.garbage_bytes > 0 and stats.bad_crc >= 1 and stats.truncated_tail_bytes == 8 + len(gapped[-1][1]) - 7


def test_real_logs_stream_as_they_read(testdata: Path) -> None:
    for path in sorted((testdata / "tlogs").glob("*.tlog")):
        _check_against_whole(path, path.read_bytes(), 100_000)


@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                 HealthCheck.data_too_large])
@given(edits=st.lists(st.tuples(st.integers(0, len(CLEAN) - 1), st.sampled_from("fimd"),
                                st.binary(min_size=1, max_size=400)), max_size=10),
       cut=st.integers(0, 3000), chunk=st.integers(MIN_CHUNK_BYTES, 40_000),
       head=st.integers(0, 200_000))
def test_damaged_logs_stream_as_they_read(tmp_path: Path, edits: list, cut: int, chunk: int,
                                          head: int) -> None:
    data = bytearray(CLEAN[head:])
    for pos, op, blob in edits:
        pos = min(pos, len(data))
        if op == "f":
            data[pos:pos + len(blob)] = bytes(a ^ (b | 1) for a, b in zip(data[pos:pos + len(blob)], blob))
        elif op == "i":
            data[pos:pos] = blob
        elif op == "m":
            data[pos:pos] = (b"\xfd" + blob) * 8
        else:
            del data[pos:pos + len(blob)]
    data = bytes(data[: max(0, len(data) - cut)])
    _check_against_whole(_write(tmp_path, data, "fuzz.tlog"), data, chunk)


def test_empty_and_missing_files(tmp_path: Path) -> None:
    empty = scan_tlog(_write(tmp_path, b"", "empty.tlog"), KEEP)
    assert empty.stats.records == 0 and len(empty.select("GLOBAL_POSITION_INT")) == 0
    from mavplan.errors import InputError
    with pytest.raises(InputError, match="cannot read tlog"):
        scan_tlog(tmp_path / "missing.tlog", KEEP)


def test_caps_keep_the_first_records_and_count_the_rest(tmp_path: Path) -> None:
    path = _write(tmp_path, CLEAN)
    full = scan_tlog(path, {"ATTITUDE": ("roll",)})
    capped = scan_tlog(path, {"ATTITUDE": ("roll",)}, caps={"ATTITUDE": 300}, chunk_bytes=20_000)
    assert len(capped.select("ATTITUDE")) == 300
    assert capped.dropped == {"ATTITUDE": len(full.select("ATTITUDE")) - 300}
    np.testing.assert_array_equal(capped.select("ATTITUDE")["roll"],
                                  full.select("ATTITUDE")["roll"][:300])


def test_never_holds_more_than_one_chunk(tmp_path: Path) -> None:
    """By structure: every block's buffer is one chunk plus less than one record carried
    over; by measurement: scanning a log 20× the chunk allocates a few chunks' worth at
    most (the whole-file reader needs several times the file)."""
    data = tlog_bytes(flight_packets(600.0))       # ~3.2 MB
    path = _write(tmp_path, data)
    chunk = 64 << 10
    for block, _walk in iter_blocks(path, Tlog(b"").dialect, chunk):
        assert len(block.data) < chunk + MAX_RECORD_BYTES
    tracemalloc.start()
    try:
        scan = scan_tlog(path, {"HEARTBEAT": None}, chunk_bytes=chunk)
        _, streamed = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        Tlog.open(path).stats()
        _, whole = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert scan.chunks >= len(data) // chunk
    assert scan.largest_block_bytes < chunk + MAX_RECORD_BYTES
    # the start is probed once (PROBE_BYTES); then one chunk at a time, a few copies of it
    assert streamed < 2 * PROBE_BYTES + 16 * chunk, streamed
    assert whole > 2 * len(data) > 2 * streamed

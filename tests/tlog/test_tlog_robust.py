"""Reader on damaged and unusual synthetic tlogs: signed, mixed, garbage, truncation, bad CRCs."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as apm

from mavplan.tlog import Tlog
from mavplan.tlog.synthetic import START_US, flight_packets
from mavplan.tlog.writer import tlog_bytes

PACKETS = flight_packets(20.0)  # ~2 700 records, 20 s


def _log(packets: list[tuple[int, bytes]]) -> bytes:
    return tlog_bytes(packets)


def test_clean_synthetic_log() -> None:
    stats = Tlog(_log(PACKETS)).stats()
    assert stats.good == len(PACKETS) == stats.records
    assert stats.bad_crc == stats.garbage_bytes == stats.truncated_tail_bytes == 0
    assert stats.counts["HEARTBEAT"] == 42 and stats.counts["ATTITUDE"] == 1001
    assert stats.duration_s == 20.0


def test_signed_and_mixed_versions() -> None:
    signer = apm.MAVLink(None, srcSystem=7, srcComponent=1)
    signer.signing.secret_key = bytes(range(32))
    signer.signing.link_id = 2
    signer.signing.timestamp = 1
    signer.signing.sign_outgoing = True
    v1 = apm.MAVLink(None, srcSystem=8, srcComponent=1)
    packets = []
    for k in range(10):
        hb = signer.heartbeat_encode(2, 12, 0, 0, 3)
        packets.append((START_US + k * 1000, bytes(hb.pack(signer))))
        att = v1.attitude_encode(k, 0.1 * k, 0, 0, 0, 0, 0)
        packets.append((START_US + k * 1000 + 500, bytes(att.pack(v1, force_mavlink1=True))))
    tlog = Tlog(_log(packets))
    stats = tlog.stats()
    assert (stats.mavlink1, stats.mavlink2, stats.signed) == (10, 10, 10)
    assert int(tlog.packet_len[0]) == 12 + 9 + 13
    hb = tlog.select("HEARTBEAT")
    assert hb.sysid.tolist() == [7] * 10 and hb["autopilot"].tolist() == [12] * 10
    roll = tlog.select("ATTITUDE")["roll"]
    np.testing.assert_allclose(roll, 0.1 * np.arange(10), rtol=1e-6)
    kinds = [msg.get_type() for _, msg in tlog.messages()]
    assert kinds == ["HEARTBEAT", "ATTITUDE"] * 10


def test_garbage_between_records_is_skipped_and_counted() -> None:
    junk = b"\x00\x11garbage bytes \xfe\x00 more"  # includes a start marker not after a time
    data = _log(PACKETS[:100]) + junk + _log(PACKETS[100:200]) + junk * 3 + _log(PACKETS[200:])
    stats = Tlog(junk + data).stats()
    assert stats.good == len(PACKETS)
    assert stats.garbage_bytes == 5 * len(junk)
    assert stats.resyncs == 3


def test_truncated_tail_and_bad_crcs() -> None:
    data = bytearray(_log(PACKETS))
    starts = np.cumsum([0] + [8 + len(p) for _, p in PACKETS])
    for k in (10, 500, 1000):  # corrupt one payload byte: CRC fails, record skipped
        data[starts[k] + 8 + 11] ^= 0x5A
    cut = bytes(data[: int(starts[-1]) - 5])
    tlog = Tlog(cut)
    stats = tlog.stats()
    assert stats.truncated_tail_bytes == 8 + len(PACKETS[-1][1]) - 5
    assert stats.bad_crc == 3
    assert stats.good == len(PACKETS) - 4
    assert sum(1 for _ in tlog.messages()) == stats.good


def test_backward_jumps_reported() -> None:
    packets = list(PACKETS[:300])
    packets[100] = (packets[100][0] - 2_000_000, packets[100][1])
    packets[200] = (packets[199][0] - 500, packets[200][1])
    stats = Tlog(_log(packets)).stats()
    assert stats.backward_jumps == 2
    assert stats.largest_backward_jump_us == 2_000_000
    assert stats.good == 300


def test_mavproxy_link_bits_kept_in_time() -> None:
    packets = [(t | 3, p) if i % 2 else (t & ~3 | 1, p) for i, (t, p) in enumerate(PACKETS[:50])]
    tlog = Tlog(_log(packets))
    assert (tlog.time_us & 3).tolist() == [1, 3] * 25


def test_empty_and_tiny_inputs() -> None:
    for data in (b"", b"\x00" * 7, b"\xfe" * 20, _log(PACKETS[:1])[:12]):
        stats = Tlog(data).stats()
        assert stats.good == 0 and stats.first_time_us is None or stats.records <= 1


BASE = _log(PACKETS[:400])


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(edits=st.lists(st.tuples(st.integers(0, len(BASE) - 1), st.sampled_from("fid"),
                                st.binary(min_size=1, max_size=12)), max_size=8),
       cut=st.integers(0, 400))
def test_mutated_logs_never_crash(edits: list[tuple[int, str, bytes]], cut: int) -> None:
    data = bytearray(BASE)
    for pos, op, blob in edits:
        pos = min(pos, len(data))
        if op == "f":
            data[pos:pos + len(blob)] = bytes(a ^ (b | 1) for a, b in
                                              zip(data[pos:pos + len(blob)], blob))
        elif op == "i":
            data[pos:pos] = blob
        else:
            del data[pos:pos + len(blob)]
    data = bytes(data[: max(0, len(data) - cut)])
    tlog = Tlog(data)
    stats = tlog.stats()
    assert stats.good + stats.bad_crc + stats.unknown_msgid == stats.records
    assert stats.records <= 400 + len(edits)
    assert stats.garbage_bytes + stats.truncated_tail_bytes <= len(data)
    assert len(tlog.select("ATTITUDE")) == stats.counts.get("ATTITUDE", 0)
    decoded = sum(1 for _ in tlog.messages())
    assert decoded <= stats.good

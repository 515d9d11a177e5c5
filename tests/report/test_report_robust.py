"""The report's analysis never crashes on damaged, truncated or near-empty logs."""

from __future__ import annotations

import json

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavplan.report.flight import extract_flight
from mavplan.report.summary import summarise
from mavplan.tlog import Tlog
from mavplan.tlog.synthetic import flight_packets
from mavplan.tlog.writer import tlog_bytes

BASE = tlog_bytes(flight_packets(12.0))


@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(start=st.integers(0, len(BASE)), length=st.integers(0, len(BASE)),
       flips=st.lists(st.tuples(st.integers(0, len(BASE) - 1), st.integers(1, 255)),
                      max_size=30))
def test_summary_of_any_damaged_slice(start: int, length: int,
                                      flips: list[tuple[int, int]]) -> None:
    data = bytearray(BASE)
    for pos, mask in flips:
        data[pos] ^= mask
    piece = bytes(data[start:start + length])
    report = summarise(extract_flight(Tlog(piece)), "damaged.tlog")
    json.dumps(report)  # always serialisable
    assert report["link"]["records"] >= report["link"]["good_packets"]
    assert report["flight"]["distance_m"] >= 0.0


def test_log_without_any_vehicle() -> None:
    gcs_only = tlog_bytes((t, p) for t, p in flight_packets(3.0)
                         if p[0] == 0xFD and p[5] == 255)
    report = summarise(extract_flight(Tlog(gcs_only)), "gcs.tlog")
    assert report["vehicle"]["sysid"] is None and report["modes"] == []
    assert report["flight"]["track_samples"] == 0
    assert report["link"]["good_packets"] == 4  # GCS heartbeats at 0, 1, 2, 3 s

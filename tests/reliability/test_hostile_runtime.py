"""Hostile input at run time: resource bombs in tlogs, absurd timestamps in replays, a
simulator given non-finite state, outputs that alias inputs or devices. Each test asserts
the exact counted outcome; none measures wall time (bench/attack_campaign.py does)."""

from __future__ import annotations

import random

import numpy as np

from mavplan.tlog import Tlog
from mavplan.tlog.synthetic import flight_packets
from mavplan.tlog.walk import walk_records
from mavplan.tlog.writer import tlog_bytes

GARBAGE_BYTES = 5_000_000


def _good_prefix(records: int = 50) -> bytes:
    return tlog_bytes(flight_packets(2.0)[:records])


def test_five_megabytes_of_start_markers_after_a_good_log_are_one_counted_skip() -> None:
    # Every byte is a MAVLink 2 start marker, none preceded by a plausible Unix time: the
    # resync used to search to the end of the buffer at every byte (quadratic, > 120 s).
    good = _good_prefix()
    data = good + b"\xfd" * GARBAGE_BYTES
    walk = walk_records(data)
    assert walk.epoch_timestamps
    assert len(walk.offsets) == 50
    assert walk.garbage_bytes + walk.truncated_tail_bytes == GARBAGE_BYTES
    assert walk.resyncs == 1


def test_five_megabytes_of_start_markers_alone_are_walked_as_counted_bad_records() -> None:
    # No plausible time anywhere: timestamps are not Unix times, every marker is a
    # candidate record, and none of them has a good CRC.
    tlog = Tlog(b"\xfd" * GARBAGE_BYTES)
    stats = tlog.stats()
    assert not tlog._walk.epoch_timestamps
    assert stats.good == 0
    assert stats.records == len(tlog) > 0
    assert int(tlog.packet_len.sum()) + 8 * len(tlog) + stats.garbage_bytes \
        + stats.truncated_tail_bytes == GARBAGE_BYTES


def test_alternating_markers_and_random_garbage_between_good_logs_are_counted() -> None:
    rng = random.Random(7)
    noise = bytes(rng.choice((0xFD, 0xFE, rng.randrange(256))) for _ in range(200_000))
    good = _good_prefix()
    data = good + noise + good
    walk = walk_records(data)
    offsets = walk.offsets
    assert walk.epoch_timestamps
    # both good halves are found whole; everything between is garbage or a false record
    assert np.count_nonzero(offsets < len(good)) == 50
    second = len(good) + len(noise) + np.cumsum([0] + [8 + len(p) for _, p in
                                                      flight_packets(2.0)[:49]])
    assert np.isin(second, offsets).all()          # the second log is found record by record
    assert walk.resyncs > 0
    assert 0 < walk.garbage_bytes <= len(noise)

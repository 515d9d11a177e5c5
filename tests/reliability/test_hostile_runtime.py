"""Hostile input at run time: resource bombs in tlogs, absurd timestamps in replays, a
simulator given non-finite state, outputs that alias inputs or devices. Each test asserts
the exact counted outcome; none measures wall time (bench/attack_campaign.py does)."""

from __future__ import annotations

import random

import numpy as np
import pytest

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


# ---------------------------------------------------------------- replay gap policy
from mavplan.tlog.replay import MAX_GAP_S, replay, replay_timeline  # noqa: E402

YEAR_US = 365 * 86_400 * 1_000_000


def _replay_simulated(tlog: Tlog, **kwargs: object) -> tuple[object, list[float]]:
    """Replay on a simulated clock; returns the result and the planned sleeps."""
    now = [0.0]
    sleeps: list[float] = []

    def sleep(s: float) -> None:
        sleeps.append(s)
        now[0] += s

    result = replay(tlog, lambda _: None, clock=lambda: now[0], sleep=sleep, **kwargs)
    return result, sleeps


def test_a_record_31_years_ahead_is_one_compressed_gap_not_a_31_year_wait() -> None:
    packets = flight_packets(2.0)[:200]
    stamps = [t for t, _ in packets]
    stamps[100] += 31 * YEAR_US
    tlog = Tlog(tlog_bytes(zip(stamps, (p for _, p in packets))))
    assert len(tlog) == 200
    result, sleeps = _replay_simulated(tlog)
    assert result.compressed_gaps == 1
    assert result.out_of_order == 99      # everything after it is stamped before it
    normal_s = (stamps[99] - stamps[0]) * 1e-6
    assert result.log_span_s == pytest.approx(normal_s + MAX_GAP_S)
    assert sum(sleeps) == pytest.approx(normal_s + MAX_GAP_S)


def test_shuffled_timestamps_replay_within_the_log_time_range() -> None:
    packets = flight_packets(20.0)
    stamps = [t for t, _ in packets]
    rng = random.Random(3)
    rng.shuffle(stamps)
    tlog = Tlog(tlog_bytes(zip(stamps, (p for _, p in packets))))
    result, sleeps = _replay_simulated(tlog, speed=2.0)
    assert result.sent == len(packets)
    span_s = (max(stamps) - min(stamps)) * 1e-6
    assert sum(sleeps) <= span_s / 2.0 + 1e-9
    assert result.out_of_order > len(packets) // 2
    timeline = replay_timeline(np.asarray(stamps))
    assert (np.diff(timeline.schedule_s) >= 0).all()
    assert (np.diff(timeline.schedule_s) <= MAX_GAP_S).all()

"""Replay: re-emit a tlog's packets with their original spacing × 1/speed.

Pacing is deadline-based: packet k goes out at `start + schedule[k] / speed` where `schedule`
is the log's own time since the first selected packet, so late wake-ups never accumulate as
drift. Only packets with a good CRC are re-emitted, byte for byte.

Gap policy, so that no log, however its timestamps were damaged, plans an endless wait:
- the log clock is the running maximum of the timestamps: a packet stamped earlier than one
  before it (a backward jump, shuffled records) goes out without waiting and the clock does
  not move back; such packets are counted (`out_of_order`);
- a forward gap of that clock longer than `max_gap_s` (default MAX_GAP_S = 10 s of log time:
  a clock jump, a record stamped years ahead, a long pause) is replayed as `max_gap_s` and
  counted (`compressed_gaps`).
So the planned replay never lasts longer than the log's time range, nor than `max_gap_s`
times the number of packets.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mavplan.errors import LinkError
from mavplan.limits import MAX_GAP_S
from mavplan.tlog.reader import Tlog

PEER_WAIT_S = 30.0  # how long a udpin endpoint waits for a peer to send first
LIVE_CHECK_S = 1.2  # wall: how long a udpout port is listened to for a live vehicle first
_INVALID_AUTOPILOT = 8  # MAV_AUTOPILOT_INVALID: a ground station's HEARTBEAT
_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class ReplayResult:
    """sent: packets emitted; log_span_s: log time covered (after the gap policy); wall_s:
    wall time taken; max_late_s: worst lateness of a packet against its deadline;
    compressed_gaps: forward gaps longer than max_gap_s; out_of_order: packets stamped
    earlier than one before them (sent without waiting)."""

    sent: int
    log_span_s: float
    wall_s: float
    max_late_s: float
    compressed_gaps: int = 0
    out_of_order: int = 0


@dataclass(frozen=True)
class ReplayTimeline:
    """schedule_s: (k,) seconds since the first packet, non-decreasing; the counts as in
    ReplayResult."""

    schedule_s: np.ndarray
    compressed_gaps: int
    out_of_order: int


def replay_timeline(time_us: np.ndarray, max_gap_s: float = MAX_GAP_S) -> ReplayTimeline:
    """(k,) µs timestamps -> the replay timeline under the gap policy (module docstring)."""
    if time_us.size == 0:
        return ReplayTimeline(np.zeros(0), 0, 0)
    stamps = time_us.astype(np.int64)
    clock = np.maximum.accumulate(stamps)
    out_of_order = int(np.count_nonzero(stamps[1:] < clock[:-1]))
    steps_s = np.diff(clock) * 1e-6
    long_gaps = steps_s > max_gap_s
    steps_s[long_gaps] = max_gap_s
    return ReplayTimeline(np.concatenate(([0.0], np.cumsum(steps_s))),
                          int(np.count_nonzero(long_gaps)), out_of_order)


def replay_schedule(time_us: np.ndarray, max_gap_s: float = MAX_GAP_S) -> np.ndarray:
    """(k,) µs timestamps -> (k,) seconds since the first, under the gap policy."""
    return replay_timeline(time_us, max_gap_s).schedule_s


def replay(tlog: Tlog, send: Callable[[bytes], object], *, speed: float = 1.0,
           types: Iterable[str] | None = None, sysid: int | None = None,
           progress: Callable[[int, int, float], None] | None = None,
           max_gap_s: float = MAX_GAP_S,
           clock: Callable[[], float] = time.monotonic,
           sleep: Callable[[float], None] = time.sleep) -> ReplayResult:
    """Send each selected packet of `tlog` through `send` at its deadline.

    progress(done, total, log_s) is called at most ~5 times a second and at the end.
    """
    if not (math.isfinite(speed) and speed > 0):
        raise ValueError("speed must be finite and > 0")
    if not (math.isfinite(max_gap_s) and max_gap_s >= 0):
        raise ValueError("max_gap_s must be finite and >= 0")
    rows = tlog.rows(list(types) if types is not None else None, sysid)
    timeline = replay_timeline(tlog.time_us[rows], max_gap_s)
    schedule = timeline.schedule_s
    total = int(rows.size)
    start = clock()
    next_report = start
    max_late = 0.0
    for k in range(total):
        deadline = start + schedule[k] / speed
        now = clock()
        if deadline > now:
            sleep(deadline - now)
        else:
            max_late = max(max_late, now - deadline)
        send(tlog.packet(int(rows[k])))
        if progress is not None and clock() >= next_report:
            progress(k + 1, total, float(schedule[k]))
            next_report = clock() + 0.2
    if progress is not None:
        progress(total, total, float(schedule[-1]) if total else 0.0)
    return ReplayResult(total, float(schedule[-1]) if total else 0.0, clock() - start, max_late,
                        timeline.compressed_gaps, timeline.out_of_order)


def replay_to(tlog: Tlog, url: str, *, speed: float = 1.0, types: Iterable[str] | None = None,
              sysid: int | None = None, progress: Callable[[int, int, float], None] | None = None,
              peer_wait_s: float = PEER_WAIT_S, max_gap_s: float = MAX_GAP_S,
              live_check_s: float = LIVE_CHECK_S) -> ReplayResult:
    """`replay` to a MAVSDK-style endpoint URL (opened as 255/190 and always closed).

    An unknown type or a bad URL is an InputError before anything is sent; a udpin endpoint
    first waits up to `peer_wait_s` for a peer to send (LinkError otherwise). A warning is
    logged when a live vehicle with a system id of the log's vehicles is talking there:
    for udpout, one heard sending to the port within `live_check_s` (while no ground
    station holds the port; 0 skips the check); for udpin, a peer that is such a vehicle."""
    from mavplan.link.endpoints import open_connection, parse_endpoint
    from mavplan.link.live_vehicle import vehicles_sending_to

    for name in types or ():
        tlog.dialect.msgid(name)
    endpoint = parse_endpoint(url)
    recorded = log_vehicle_sysids(tlog, sysid)
    if endpoint.scheme == "udpout" and recorded:
        live = vehicles_sending_to(endpoint, live_check_s, recorded)
        if live and live & recorded:
            _log.warning(_collision(endpoint.url, sorted(live & recorded), "sending to this port"))
    conn = open_connection(endpoint, 255, 190)
    try:
        if endpoint.scheme == "udpin":
            first = _wait_for_peer(conn, endpoint.url, peer_wait_s)
            if _is_vehicle(first) and first.get_srcSystem() in recorded:
                _log.warning(_collision(endpoint.url, [first.get_srcSystem()],
                                        "the peer that answered"))
        return replay(tlog, conn.write, speed=speed, types=types, sysid=sysid, progress=progress,
                      max_gap_s=max_gap_s)
    finally:
        conn.close()


def log_vehicle_sysids(tlog: Tlog, sysid: int | None = None) -> set[int]:
    """System ids of the vehicles in the log (HEARTBEATs with an autopilot), only `sysid`'s
    if given."""
    beats = tlog.select("HEARTBEAT", ["autopilot"], sysid=sysid)
    return {int(s) for s in beats.sysid[beats["autopilot"] != _INVALID_AUTOPILOT]}


def _is_vehicle(message: Any) -> bool:
    """Not a ground station: anything but a HEARTBEAT without an autopilot."""
    return not (message.get_type() == "HEARTBEAT" and message.autopilot == _INVALID_AUTOPILOT)


def _collision(url: str, sysids: list[int], who: str) -> str:
    ids = ", ".join(str(s) for s in sysids)
    return (f"{url}: a live vehicle with system id {ids}, as in the log, is {who}; a ground "
            f"station there sees the replay and the live vehicle as one: replay to a free "
            f"port (e.g. udpout://127.0.0.1:14551) or stop the live vehicle")


def _wait_for_peer(conn: Any, url: str, timeout_s: float) -> Any:
    """A udpin endpoint can only answer once a peer has sent to it. The first sender of a
    packet that parses as MAVLink becomes the peer (mavplan's udpin links learn no address
    from a stray datagram, see `mavplan.link.endpoints`). Returns that packet."""
    from mavplan.link.endpoints import learn_last_sender

    deadline = time.monotonic() + timeout_s
    while True:
        if time.monotonic() > deadline:
            raise LinkError(f"{url}: no peer sent a packet within {timeout_s:.0f} s")
        message = conn.recv_msg()
        if message is not None and message.get_type() != "BAD_DATA":
            learn_last_sender(conn)
            return message
        time.sleep(0.01)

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

import math
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, TextIO

import numpy as np

from mavplan.errors import LinkError
from mavplan.limits import MAX_GAP_S
from mavplan.tlog.reader import Tlog

PEER_WAIT_S = 30.0  # how long a udpin endpoint waits for a peer to send first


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
              peer_wait_s: float = PEER_WAIT_S, max_gap_s: float = MAX_GAP_S) -> ReplayResult:
    """`replay` to a MAVSDK-style endpoint URL (opened as 255/190 and always closed).

    An unknown type or a bad URL is an InputError before anything is sent; a udpin endpoint
    first waits up to `peer_wait_s` for a peer to send (LinkError otherwise)."""
    from mavplan.link.endpoints import open_connection, parse_endpoint

    for name in types or ():
        tlog.dialect.msgid(name)
    endpoint = parse_endpoint(url)
    conn = open_connection(endpoint, 255, 190)
    try:
        if endpoint.scheme == "udpin":
            _wait_for_peer(conn, endpoint.url, peer_wait_s)
        return replay(tlog, conn.write, speed=speed, types=types, sysid=sysid, progress=progress,
                      max_gap_s=max_gap_s)
    finally:
        conn.close()


def _wait_for_peer(conn: Any, url: str, timeout_s: float) -> None:
    """A udpin endpoint can only answer once a peer has sent to it. The first sender of a
    packet that parses as MAVLink becomes the peer (mavplan's udpin links learn no address
    from a stray datagram, see `mavplan.link.endpoints`)."""
    from mavplan.link.endpoints import learn_last_sender

    deadline = time.monotonic() + timeout_s
    while not conn.clients:
        if time.monotonic() > deadline:
            raise LinkError(f"{url}: no peer sent a packet within {timeout_s:.0f} s")
        message = conn.recv_msg()
        if message is not None and message.get_type() != "BAD_DATA":
            learn_last_sender(conn)
        else:
            time.sleep(0.01)


def progress_bar(stream: TextIO = sys.stderr, width: int = 30,
                 log_interval_s: float = 5.0) -> Callable[[int, int, float], None]:
    """A text progress bar `[#####.....] 1234/5678 packets   12.3 s`: redrawn in place on a
    terminal, one line every `log_interval_s` otherwise (logs, pipes)."""
    tty = stream.isatty()
    next_line = [0.0]

    def show(done: int, total: int, log_s: float) -> None:
        finished = done >= total
        if not tty and not finished and time.monotonic() < next_line[0]:
            return
        next_line[0] = time.monotonic() + log_interval_s
        filled = width * done // total if total else width
        bar = f"[{'#' * filled}{'.' * (width - filled)}] {done}/{total} packets {log_s:7.1f} s"
        stream.write(("\r" + bar + ("\n" if finished else "")) if tty else bar + "\n")
        stream.flush()
    return show

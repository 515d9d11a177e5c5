"""Replay: re-emit a tlog's packets with their original spacing × 1/speed.

Pacing is deadline-based: packet k goes out at `start + schedule[k] / speed` where `schedule`
is the log's own time since the first selected packet, so late wake-ups never accumulate as
drift. A timestamp that jumps backwards adds no wait (the log clock is made monotonic by
clipping negative steps to zero). Only packets with a good CRC are re-emitted, byte for byte.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, TextIO

import numpy as np

from mavplan.errors import LinkError
from mavplan.tlog.reader import Tlog

PEER_WAIT_S = 30.0  # how long a udpin endpoint waits for a peer to send first


@dataclass(frozen=True)
class ReplayResult:
    """sent: packets emitted; log_span_s: log time covered; wall_s: wall time taken;
    max_late_s: worst lateness of a packet against its deadline."""

    sent: int
    log_span_s: float
    wall_s: float
    max_late_s: float


def replay_schedule(time_us: np.ndarray) -> np.ndarray:
    """(k,) µs timestamps -> (k,) seconds since the first, monotonic (backward steps add 0)."""
    if time_us.size == 0:
        return np.zeros(0)
    steps = np.clip(np.diff(time_us.astype(np.int64)), 0, None)
    return np.concatenate(([0.0], np.cumsum(steps) * 1e-6))


def replay(tlog: Tlog, send: Callable[[bytes], object], *, speed: float = 1.0,
           types: Iterable[str] | None = None, sysid: int | None = None,
           progress: Callable[[int, int, float], None] | None = None,
           clock: Callable[[], float] = time.monotonic,
           sleep: Callable[[float], None] = time.sleep) -> ReplayResult:
    """Send each selected packet of `tlog` through `send` at its deadline.

    progress(done, total, log_s) is called at most ~5 times a second and at the end.
    """
    if not speed > 0:
        raise ValueError("speed must be > 0")
    rows = tlog.rows(list(types) if types is not None else None, sysid)
    schedule = replay_schedule(tlog.time_us[rows])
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
    return ReplayResult(total, float(schedule[-1]) if total else 0.0, clock() - start, max_late)


def replay_to(tlog: Tlog, url: str, *, speed: float = 1.0, types: Iterable[str] | None = None,
              sysid: int | None = None, progress: Callable[[int, int, float], None] | None = None,
              peer_wait_s: float = PEER_WAIT_S) -> ReplayResult:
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
        return replay(tlog, conn.write, speed=speed, types=types, sysid=sysid, progress=progress)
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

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
from typing import TextIO

import numpy as np

from mavplan.tlog.reader import Tlog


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

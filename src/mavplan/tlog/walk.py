"""Record walk: find every `[8-byte big-endian µs timestamp][MAVLink packet]` record in a buffer.

A tlog has no length field of its own, so the walk follows the packet lengths in the MAVLink
headers (v1 0xFE: 6 + len + 2 bytes; v2 0xFD: 10 + len + 2, + 13 when signed). Where the byte
after a timestamp is not a MAVLink start marker, or the timestamp is not a plausible Unix time,
the walk resynchronises on the next start marker preceded by a plausible timestamp and counts the
skipped bytes as garbage. A record that runs past the end of the buffer is a truncated tail.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAGIC_V1 = 0xFE
MAGIC_V2 = 0xFD
# Plausible tlog timestamps: 2000-01-01 .. 2100-01-01 in µs since the Unix epoch.
EPOCH_MIN_US = 946_684_800_000_000
EPOCH_MAX_US = 4_102_444_800_000_000


# The longest record: 8 timestamp bytes + a signed MAVLink 2 packet with a 255-byte payload.
MAX_RECORD_BYTES = 8 + 10 + 255 + 2 + 13
# How much of a log's start decides whether its timestamps are Unix times.
PROBE_BYTES = 1 << 20


@dataclass(frozen=True)
class WalkResult:
    """offsets: (N,) int64 start of each record (its timestamp); the packet starts at +8.

    consumed: bytes of the buffer the walk has decided (all of it for a final walk); the
    rest starts the next chunk of the same log."""

    offsets: np.ndarray
    garbage_bytes: int
    resyncs: int
    truncated_tail_bytes: int
    epoch_timestamps: bool
    consumed: int = 0


@dataclass
class WalkState:
    """How a walk over consecutive chunks of one log stands between two chunks, so that
    the chunks give exactly the records, garbage and resyncs of one walk over the whole log.

    check_time: timestamps are Unix times (decided once, from the log's first PROBE_BYTES);
    hi0, hi1: top bytes of the last plausible timestamp (-1: none yet); resyncing: the
    previous chunk ended while skipping garbage."""

    check_time: bool
    hi0: int = -1
    hi1: int = -1
    resyncing: bool = False


def _plausible(buf: bytes, start: int) -> bool:
    return EPOCH_MIN_US <= int.from_bytes(buf[start:start + 8], "big") <= EPOCH_MAX_US


def _resync(buf: bytes, start: int, check_time: bool) -> int:
    """First record start >= `start` whose byte 8 is a start marker (and time plausible); -1.

    Scans windows of doubling size with numpy, so one call costs O(distance to the answer)
    (plus at most as much again) and a walk that resynchronises many times stays linear in
    the buffer's size, whatever the bytes (a buffer of start markers is the worst case).
    """
    n = len(buf)
    view = np.frombuffer(buf, dtype=np.uint8)
    lo = start + 8                      # first marker position that can count
    window = 256
    while lo + 8 <= n:
        hi = min(n - 8, lo + window)    # markers at positions [lo, hi] (a record needs 8 more)
        chunk = view[lo:hi + 1]
        markers = np.flatnonzero((chunk == MAGIC_V1) | (chunk == MAGIC_V2)) + lo
        if markers.size:
            if not check_time:
                return int(markers[0]) - 8
            starts = markers - 8
            stamps = np.zeros(starts.size, dtype=np.uint64)
            for k in range(8):          # big-endian 8-byte timestamps, vectorised
                stamps = (stamps << np.uint64(8)) | view[starts + k].astype(np.uint64)
            good = np.flatnonzero((stamps >= EPOCH_MIN_US) & (stamps <= EPOCH_MAX_US))
            if good.size:
                return int(starts[good[0]])
        lo = hi + 1
        window *= 2
    return -1


def _record_end(buf: bytes, start: int) -> int:
    """End of the record at `start` by its MAVLink header (its byte 8 is a start marker)."""
    if buf[start + 8] == MAGIC_V2:
        flags = buf[start + 10] if start + 10 < len(buf) else 0
        return start + 20 + buf[start + 9] + (13 if flags & 1 else 0)
    return start + 16 + buf[start + 9]


def _epoch_timestamps(buf: bytes, candidates: int = 16) -> bool:
    """Whether the log's timestamps are Unix times, for a buffer that does not start with
    a plausible record (garbage first, e.g. a damaged log or a slice cut mid-record): some
    record with a plausible time is followed by another one, or ends the buffer. One such
    record alone proves nothing: 8 random bytes before a marker can look plausible."""
    n = len(buf)
    start = _resync(buf, 0, True)
    for _ in range(candidates):
        if start < 0:
            return False
        end = _record_end(buf, start) if start + 9 < n else n
        if end >= n - 8:
            return True
        if buf[end + 8] in (MAGIC_V1, MAGIC_V2) and _plausible(buf, end):
            return True
        start = _resync(buf, start + 1, True)
    return False


def start_state(probe: bytes) -> WalkState:
    """The walk state at the start of a log whose first bytes (up to PROBE_BYTES) are
    `probe`: whether its timestamps are Unix times."""
    probe = probe[:PROBE_BYTES]
    n = len(probe)
    check_time = n >= 9 and probe[8] in (MAGIC_V1, MAGIC_V2) and _plausible(probe, 0)
    if not check_time and n >= 9:
        # Garbage first (even garbage whose byte 8 looks like a start marker): decide from
        # the first records that look real whether timestamps are Unix times.
        check_time = _epoch_timestamps(probe)
    return WalkState(check_time)


def walk_records(buf: bytes, state: WalkState | None = None, final: bool = True) -> WalkResult:
    """Walk the records of a tlog held in `buf`; never raises on corrupt input.

    For a log read in chunks, pass the same `state` (from `start_state`) for every chunk
    and `final=False` for all but the last: the walk then decides only record starts from
    which a whole record fits in `buf`, and `consumed` says where the next chunk must start
    (the caller prepends `buf[consumed:]` to it). `state` is updated in place."""
    n = len(buf)
    if state is None:
        state = start_state(buf)
    check_time = state.check_time
    offsets: list[int] = []
    append = offsets.append
    garbage = resyncs = truncated = 0
    # Top bytes of the current timestamp: while they stay the same the time is plausible
    # without converting it (they change every 2^48 µs, about 9 years). They start as no
    # byte at all, so the first record's own time is checked too.
    hi0, hi1 = state.hi0, state.hi1
    # Record starts up to `limit` are decided here: all of them for the last chunk (a
    # record needs 8 timestamp bytes + the smallest packet, v1 with an empty payload),
    # else only those whose longest possible record still fits in the buffer.
    limit = n - 16 if final else n - MAX_RECORD_BYTES
    i = 0
    if state.resyncing and not final and limit < 0:
        return WalkResult(np.zeros(0, dtype=np.int64), 0, 0, 0, check_time, 0)
    if state.resyncing:
        # Still skipping garbage: the previous chunk rejected every start before this one.
        state.resyncing = False
        k = _resync(buf, 0, check_time)
        if k < 0 or (not final and k > limit):
            end = n if final else max(limit + 1, 0)
            state.resyncing = not final
            return WalkResult(np.zeros(0, dtype=np.int64), end, 0, 0, check_time, end)
        garbage += k
        i = k
    while i <= limit:
        # Fast path: well-formed records with unchanged timestamp top bytes.
        while i <= limit:
            if check_time and (buf[i + 1] != hi1 or buf[i] != hi0):
                break
            magic = buf[i + 8]
            if magic == MAGIC_V2:
                end = i + 20 + buf[i + 9] + (13 if buf[i + 10] & 1 else 0)
            elif magic == MAGIC_V1:
                end = i + 16 + buf[i + 9]
            else:
                break
            if end > n:
                break
            append(i)
            i = end
        if i > limit:
            break
        # Slow path: a new timestamp range, garbage, or a record running past the end.
        magic = buf[i + 8]
        ok = magic == MAGIC_V2 or magic == MAGIC_V1
        if ok and check_time and (buf[i] != hi0 or buf[i + 1] != hi1):
            ok = _plausible(buf, i)
            if ok:
                hi0, hi1 = buf[i], buf[i + 1]
                continue
        if ok:
            break  # a whole-looking record that runs past the end: truncated tail
        k = _resync(buf, i + 1, check_time)
        resyncs += 1
        if not final and (k < 0 or k > limit):
            # The next start lies beyond what this chunk decides: skip to there and go on
            # resynchronising in the next chunk.
            garbage += limit + 1 - i
            i = limit + 1
            state.resyncing = True
            break
        if k < 0:
            garbage += n - i
            i = n
            break
        garbage += k - i
        i = k
    state.hi0, state.hi1 = hi0, hi1
    if final:
        if i < n:
            truncated = n - i
        consumed = n
    else:
        consumed = i
    return WalkResult(np.asarray(offsets, dtype=np.int64), garbage, resyncs, truncated,
                      check_time, consumed)

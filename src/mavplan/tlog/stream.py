"""Streaming tlog scan: a log of any size in one pass and bounded memory.

The file is read in chunks (`DEFAULT_CHUNK_BYTES`); each chunk is walked (walk.py, its state
carried over so the chunks give exactly the records of one walk over the whole file), indexed
and CRC-checked as a `RecordBlock`, and then dropped. What stays is what the caller asked
for: the scan statistics, the per-source link figures, and the message types it named,
decoded to arrays (only the fields it named). So the memory held is one chunk plus those
arrays, whatever the log's size.

    scan = scan_tlog("flight.tlog", {"GLOBAL_POSITION_INT": ("lat", "lon"), "HEARTBEAT": None})
    scan.stats                      # as Tlog.stats()
    scan.select("GLOBAL_POSITION_INT", sysid=1)
    scan.sources.gaps(1)            # telemetry gaps of system 1
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mavplan.errors import InputError
from mavplan.tlog.dialect import Dialect, load_dialect
from mavplan.tlog.reader import MessageArrays, RecordBlock, ScanStats, StatsCounter, Tlog
from mavplan.tlog.walk import MAX_RECORD_BYTES, PROBE_BYTES, WalkResult, start_state, walk_records

DEFAULT_CHUNK_BYTES = 2 << 20   # held with its index (~6× the chunk) while it is read
MIN_CHUNK_BYTES = 4 * MAX_RECORD_BYTES
GAP_S = 1.0                 # a silence longer than this is a telemetry gap
MAX_GAPS_LISTED = 1000      # gaps kept per system (all are counted)
SOURCES = 256 * 256         # (sysid, compid) pairs


def iter_blocks(path: str | Path, dialect: Dialect,
                chunk_bytes: int = DEFAULT_CHUNK_BYTES) -> Iterator[tuple[RecordBlock, WalkResult]]:
    """The records of the tlog at `path`, one block per chunk read (InputError if the file
    cannot be read). Each block's buffer is its chunk plus less than MAX_RECORD_BYTES carried
    from the one before; nothing else of the file is held (the first PROBE_BYTES are read
    once more, first, to tell whether the timestamps are Unix times)."""
    chunk_bytes = max(int(chunk_bytes), MIN_CHUNK_BYTES)
    try:
        handle = open(path, "rb")
    except OSError as error:
        raise InputError(path, f"cannot read tlog: {error.strerror or error}") from None
    with handle:
        try:
            state = start_state(handle.read(PROBE_BYTES))
            handle.seek(0)
            buf = handle.read(chunk_bytes)
            while True:
                walk = walk_records(buf, state, final=False)
                yield RecordBlock(buf, walk.offsets, dialect), walk
                carry = buf[walk.consumed:]
                buf = b""   # let the chunk go before the next one is read
                more = handle.read(chunk_bytes)
                if not more:
                    walk = walk_records(carry, state, final=True)
                    yield RecordBlock(carry, walk.offsets, dialect), walk
                    return
                buf = carry + more
                del carry, more
        except OSError as error:
            raise InputError(path, f"cannot read tlog: {error.strerror or error}") from None


@dataclass
class SourceFigures:
    """Per-source link figures, accumulated block by block over good records.

    seq_lost / seq_count: (65536,) by sysid·256 + compid: packets lost from MAVLink sequence
    gaps, and packets received. Gaps are per system (any component): silences > GAP_S."""

    seq_lost: np.ndarray = field(default_factory=lambda: np.zeros(SOURCES, dtype=np.int64))
    seq_count: np.ndarray = field(default_factory=lambda: np.zeros(SOURCES, dtype=np.int64))
    _last_seq: np.ndarray = field(default_factory=lambda: np.full(SOURCES, -1, dtype=np.int64))
    _last_time: np.ndarray = field(default_factory=lambda: np.full(256, -1, dtype=np.int64))
    _seen: np.ndarray = field(default_factory=lambda: np.zeros(256, dtype=bool))
    gap_count: np.ndarray = field(default_factory=lambda: np.zeros(256, dtype=np.int64))
    max_gap_us: np.ndarray = field(default_factory=lambda: np.zeros(256, dtype=np.int64))
    _gaps: dict[int, list[tuple[int, int]]] = field(default_factory=dict)

    def add(self, block: RecordBlock, rows: np.ndarray) -> None:
        """Count the good records `rows` of one block (in file order)."""
        if not rows.size:
            return
        key = block.sysid[rows].astype(np.int64) * 256 + block.compid[rows]
        seq = block.seq[rows].astype(np.int64)
        order = np.argsort(key, kind="stable")
        k, s = key[order], seq[order]
        first = np.concatenate([[True], k[1:] != k[:-1]])
        previous = np.concatenate([[-1], s[:-1]])
        previous[first] = self._last_seq[k[first]]
        has = previous >= 0
        step = (s[has] - previous[has] - 1) % 256
        # Steps near 255 are repeats/reorders rather than 255 lost packets.
        self.seq_lost += np.bincount(k[has], weights=np.where(step < 128, step, 0),
                                     minlength=SOURCES).astype(np.int64)
        self.seq_count += np.bincount(k, minlength=SOURCES)
        last = np.concatenate([k[1:] != k[:-1], [True]])
        self._last_seq[k[last]] = s[last]
        self._add_gaps(block.sysid[rows].astype(np.int64), block.time_us[rows])

    def _add_gaps(self, sysid: np.ndarray, time_us: np.ndarray) -> None:
        order = np.argsort(sysid, kind="stable")
        k, t = sysid[order], time_us[order]
        first = np.concatenate([[True], k[1:] != k[:-1]])
        previous = np.concatenate([[0], t[:-1]])
        previous[first] = self._last_time[k[first]]
        has = ~first | self._seen[k]
        gap = np.where(has, t - previous, 0)
        big = np.flatnonzero(gap > GAP_S * 1e6)
        if big.size:
            ids = k[big]
            self.gap_count += np.bincount(ids, minlength=256)
            np.maximum.at(self.max_gap_us, ids, gap[big])
            for sid, start, length in zip(ids.tolist(), previous[big].tolist(),
                                          gap[big].tolist()):
                listed = self._gaps.setdefault(sid, [])
                if len(listed) < MAX_GAPS_LISTED:
                    listed.append((start, length))
        last = np.concatenate([k[1:] != k[:-1], [True]])
        self._last_time[k[last]] = t[last]
        self._seen[k] = True

    def gaps(self, sysid: int) -> list[tuple[int, int]]:
        """(start µs, length µs) of the first MAX_GAPS_LISTED gaps of system `sysid`, in
        order of their start within the log (file order)."""
        return list(self._gaps.get(sysid, []))

    def lost(self, sysid: int, compid: int) -> tuple[int, int]:
        """(packets lost, packets expected) on one source's stream."""
        key = sysid * 256 + compid
        lost = int(self.seq_lost[key])
        return lost, int(self.seq_count[key]) + lost


@dataclass(frozen=True)
class Keep:
    """How a scan keeps one message type.

    fields: wire fields to keep (None: all). At most one of:
    cap: keep the first `cap` records, count the rest (events);
    max_rows: keep every stride-th record, stride a power of two doubled whenever more than
    `max_rows` would be kept (high-rate telemetry: between max_rows/2 and max_rows records,
    evenly spread, whatever the log's length);
    changes: keep a record only where one of these fields differs from the source's
    previous record, with the number of records it stands for (`TlogScan.repeats`).
    """

    fields: Sequence[str] | None = None
    cap: int | None = None
    max_rows: int | None = None
    changes: Sequence[str] | None = None


class _Kept:
    """The decoded records of one message type, block by block, as `Keep` says."""

    def __init__(self, msgid: int, keep: Keep) -> None:
        self.msgid, self.keep = msgid, keep
        self.fields = keep.fields
        self.parts: list[MessageArrays] = []
        self.kept = self.dropped = self.seen = 0
        self.stride = 1
        self.ordinals: list[np.ndarray] = []          # max_rows: ordinal of each kept record
        self.source_ordinals: list[np.ndarray] = []   # changes: ordinal within its source
        self.sources: list[np.ndarray] = []
        if keep.changes is not None:
            self._last = np.zeros(SOURCES, dtype=np.uint64)
            self._has = np.zeros(SOURCES, dtype=bool)
            self._count = np.zeros(SOURCES, dtype=np.int64)

    def add(self, block: RecordBlock, rows: np.ndarray) -> None:
        keep = self.keep
        if keep.cap is not None and self.kept + rows.size > keep.cap:
            room = max(keep.cap - self.kept, 0)
            self.dropped += rows.size - room
            rows = rows[:room]
        if not rows.size:
            return
        if keep.max_rows is not None:
            self._add_decimated(block, rows)
        elif keep.changes is not None:
            self._add_changes(block, rows)
        else:
            self.parts.append(block.decode(rows, self.msgid, self.fields))
            self.kept += rows.size

    def _add_decimated(self, block: RecordBlock, rows: np.ndarray) -> None:
        ordinal = self.seen + np.arange(rows.size)
        self.seen += rows.size
        chosen = ordinal % self.stride == 0
        if chosen.any():
            self.parts.append(block.decode(rows[chosen], self.msgid, self.fields))
            self.ordinals.append(ordinal[chosen])
            self.kept += int(chosen.sum())
        assert self.keep.max_rows is not None
        while self.kept > self.keep.max_rows:
            self.stride *= 2
            self.kept = 0
            for k, (part, ords) in enumerate(zip(self.parts, self.ordinals)):
                mask = ords % self.stride == 0
                self.parts[k], self.ordinals[k] = part.where(mask), ords[mask]
                self.kept += int(mask.sum())

    def _add_changes(self, block: RecordBlock, rows: np.ndarray) -> None:
        assert self.keep.changes is not None
        probe = block.decode(rows, self.msgid, self.keep.changes)
        signature = np.zeros(rows.size, dtype=np.uint64)
        for name in self.keep.changes:   # a hash of the fields: equal fields, equal hash
            value = np.ascontiguousarray(probe[name]).astype(np.uint64)
            signature = (signature * np.uint64(0x100000001B3)) ^ value
        key = block.sysid[rows].astype(np.int64) * 256 + block.compid[rows]
        order = np.argsort(key, kind="stable")
        k, sig = key[order], signature[order]
        first = np.concatenate([[True], k[1:] != k[:-1]])
        group_start = np.flatnonzero(first)
        rank = np.arange(k.size) - np.repeat(group_start, np.diff(np.append(group_start,
                                                                              k.size)))
        previous = np.concatenate([[np.uint64(0)], sig[:-1]])
        previous[first] = self._last[k[first]]
        changed = (sig != previous) | (first & ~self._has[k])
        ordinal = self._count[k] + rank
        last = np.concatenate([k[1:] != k[:-1], [True]])
        self._last[k[last]] = sig[last]
        self._has[k] = True
        self._count[k[last]] += rank[last] + 1
        chosen = np.sort(order[changed])            # back to file order
        if chosen.size:
            position = np.empty(rows.size, dtype=np.int64)
            position[order] = np.arange(rows.size)
            self.parts.append(block.decode(rows[chosen], self.msgid, self.fields))
            self.source_ordinals.append(ordinal[position[chosen]])
            self.sources.append(key[chosen])
            self.kept += chosen.size

    def repeats(self) -> np.ndarray | None:
        """changes: (kept,) how many records each kept one stands for (itself and the
        unchanged ones after it from the same source)."""
        if self.keep.changes is None:
            return None
        if not self.sources:
            return np.zeros(0, dtype=np.int64)
        source = np.concatenate(self.sources)
        ordinal = np.concatenate(self.source_ordinals)
        order = np.argsort(source, kind="stable")
        s, o = source[order], ordinal[order]
        following = np.concatenate([o[1:], [0]])
        last = np.concatenate([s[1:] != s[:-1], [True]])
        following[last] = self._count[s[last]]
        out = np.empty(source.size, dtype=np.int64)
        out[order] = following - o
        return out

    def arrays(self, block: RecordBlock) -> MessageArrays:
        parts, self.parts = self.parts, []
        if not parts:
            return block.decode(np.zeros(0, dtype=np.int64), self.msgid, self.fields)
        if len(parts) == 1:
            return parts[0]
        return MessageArrays(parts[0].name, np.concatenate([p.time_us for p in parts]),
                             np.concatenate([p.sysid for p in parts]),
                             np.concatenate([p.compid for p in parts]),
                             {f: np.concatenate([p.fields[f] for p in parts])
                              for f in parts[0].fields})


@dataclass
class TlogScan:
    """What one streaming pass over a tlog kept (see `scan_tlog`).

    dropped: records not kept by a cap; stride: every stride-th record kept (max_rows);
    repeats: (kept,) records each kept one stands for (changes); chunks: blocks read;
    largest_block_bytes: the largest buffer held at once."""

    source: str | Path | None
    dialect: Dialect
    stats: ScanStats
    sources: SourceFigures
    messages: dict[str, MessageArrays]
    dropped: dict[str, int]
    stride: dict[str, int] = field(default_factory=dict)
    repeats: dict[str, np.ndarray] = field(default_factory=dict)
    chunks: int = 0
    largest_block_bytes: int = 0

    def select(self, name: str, fields: Sequence[str] | None = None, *,
               sysid: int | None = None, compid: int | None = None) -> MessageArrays:
        """The kept records of message type `name` (optionally one source, some fields);
        InputError if the scan did not keep that type."""
        key = self.dialect.names_by_id[self.dialect.msgid(name)]
        if key not in self.messages:
            raise InputError(self.source, f"{key} was not kept by this scan")
        arrays = self.messages[key]
        if sysid is not None or compid is not None:
            mask = np.ones(len(arrays), dtype=bool)
            if sysid is not None:
                mask &= arrays.sysid == sysid
            if compid is not None:
                mask &= arrays.compid == compid
            arrays = arrays.where(mask)
        if fields is not None:
            unknown = [f for f in fields if f not in arrays.fields]
            if unknown:
                raise InputError(None, f"{key} field(s) {', '.join(unknown)} not kept")
            arrays = MessageArrays(arrays.name, arrays.time_us, arrays.sysid, arrays.compid,
                                   {f: arrays.fields[f] for f in fields})
        return arrays


def _scan(blocks: Iterator[tuple[RecordBlock, WalkResult]], dialect: Dialect,
          wanted: Mapping[str, Sequence[str] | None | Keep], caps: Mapping[str, int],
          source: str | Path | None) -> TlogScan:
    kept: dict[str, _Kept] = {}
    for name, how in wanted.items():
        msgid = dialect.msgid(name)
        full = dialect.names_by_id[msgid]
        keep = how if isinstance(how, Keep) else Keep(how)
        if keep.cap is None and (name in caps or full in caps):
            keep = Keep(keep.fields, caps.get(name, caps.get(full)), keep.max_rows,
                        keep.changes)
        names = dialect.payload_dtype(msgid).names or ()
        unknown = [f for f in (*(keep.fields or ()), *(keep.changes or ())) if f not in names]
        if unknown:
            raise InputError(None, f"{full} has no field(s) {', '.join(unknown)}")
        kept[full] = _Kept(msgid, keep)
    counter = StatsCounter(dialect)
    sources = SourceFigures()
    chunks = largest = 0
    for block, walk in blocks:
        chunks += 1
        largest = max(largest, len(block.data))
        counter.add(block, walk)
        good = np.flatnonzero(block.crc_ok)
        sources.add(block, good)
        if kept and good.size:
            ids = block.msgid[good]
            for entry in kept.values():
                entry.add(block, good[ids == entry.msgid])
        del block, walk, good   # hold no chunk while the next one is read
    empty = RecordBlock(b"", np.zeros(0, dtype=np.int64), dialect)
    repeats = {name: r for name, entry in kept.items() if (r := entry.repeats()) is not None}
    return TlogScan(source, dialect, counter.finish(), sources,
                    {name: entry.arrays(empty) for name, entry in kept.items()},
                    {name: entry.dropped for name, entry in kept.items() if entry.dropped},
                    {name: entry.stride for name, entry in kept.items() if entry.stride > 1},
                    repeats, chunks, largest)


def scan_tlog(log: str | Path | Tlog,
              wanted: Mapping[str, Sequence[str] | None | Keep] | None = None,
              *, dialect: str | Dialect = "ardupilotmega", chunk_bytes: int = DEFAULT_CHUNK_BYTES,
              caps: Mapping[str, int] | None = None) -> TlogScan:
    """One pass over a tlog file (streamed in chunks of `chunk_bytes`) or an in-memory
    `Tlog`: scan statistics, per-source link figures, and the message types in `wanted`
    (name -> fields to keep, None for all, or a `Keep`) decoded to arrays, at most
    `caps[name]` records of a type (the rest counted in `dropped`). InputError if the file
    cannot be read or a type or field is unknown."""
    if isinstance(log, Tlog):
        return _scan(iter([(log, log._walk)]), log.dialect, wanted or {}, caps or {}, log.source)
    table = dialect if isinstance(dialect, Dialect) else load_dialect(dialect)
    return _scan(iter_blocks(log, table, chunk_bytes), table, wanted or {}, caps or {}, log)

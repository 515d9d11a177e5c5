"""Fast tlog reader: header index, CRC check and selective numpy decode; pymavlink for the rest.

`Tlog.open(path)` walks the records once (see `walk.py`) and extracts every header field into
numpy arrays. CRCs are checked vectorised (see `crc.py`) against the CRC_EXTRA of the pymavlink
dialect; a packet with a bad CRC or an unknown msgid is skipped and counted, never decoded.
`select(name)` decodes one message type into numpy arrays; `messages()` yields pymavlink message
objects for everything else.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from mavplan.errors import InputError
from mavplan.tlog.crc import crc_extra_step, crc_rows
from mavplan.tlog.dialect import Dialect, load_dialect
from mavplan.tlog.walk import MAGIC_V2, WalkResult, walk_records

SIGNED_FLAG = 0x01


@dataclass(frozen=True)
class MessageArrays:
    """One message type decoded to arrays; all arrays have length k (records kept, in log order).

    time_us: (k,) int64 record timestamp, µs since the Unix epoch (low 2 bits as stored).
    fields: wire field name -> (k,) array (or (k, n) for array fields, bytes for char[n]).
    """

    name: str
    time_us: np.ndarray
    sysid: np.ndarray
    compid: np.ndarray
    fields: dict[str, np.ndarray]

    def __len__(self) -> int:
        return int(self.time_us.shape[0])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.fields[name]

    @property
    def time_s(self) -> np.ndarray:
        """(k,) float64 seconds since the Unix epoch."""
        return self.time_us.astype(np.float64) * 1e-6

    def where(self, mask: np.ndarray) -> MessageArrays:
        return MessageArrays(self.name, self.time_us[mask], self.sysid[mask], self.compid[mask],
                             {k: v[mask] for k, v in self.fields.items()})


@dataclass(frozen=True)
class ScanStats:
    """What a scan found. Counts per type and per version cover packets with a good CRC."""

    records: int
    counts: dict[str, int]
    bad_crc: int
    bad_crc_by_msgid: dict[int, int]
    unknown_msgid: int
    garbage_bytes: int
    resyncs: int
    truncated_tail_bytes: int
    backward_jumps: int
    largest_backward_jump_us: int
    mavlink1: int
    mavlink2: int
    signed: int
    first_time_us: int | None
    last_time_us: int | None
    good_bytes: int = 0     # bytes of the good records, timestamps included
    bytes_scanned: int = 0  # bytes of the log

    def not_a_tlog(self) -> str | None:
        """Why these are not the figures of a tlog (None if they are): nothing in it, no
        MAVLink record with a valid checksum, or too few such records to be more than
        chance in other bytes (under a tenth of them)."""
        if self.bytes_scanned == 0:
            return "an empty file is not a tlog"
        if self.good == 0:
            return ("not a tlog: no MAVLink record with a valid checksum in its "
                    f"{self.bytes_scanned} bytes")
        if self.good_bytes * 10 < self.bytes_scanned:
            return (f"not a tlog: only {self.good_bytes} of its {self.bytes_scanned} bytes "
                    f"are MAVLink records with a valid checksum")
        return None

    @property
    def duration_s(self) -> float:
        if self.first_time_us is None or self.last_time_us is None:
            return 0.0
        return (self.last_time_us - self.first_time_us) * 1e-6

    @property
    def good(self) -> int:
        return self.mavlink1 + self.mavlink2


def gather_rows(data: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """(k, width) uint8: row i holds data[starts[i] : starts[i] + width], zeros past the end.

    Rows come from a strided window view, so no (k, width) index array is ever built (that
    would be 8 bytes per byte gathered)."""
    out = np.zeros((starts.size, width), dtype=np.uint8)
    if width == 0 or starts.size == 0:
        return out
    fits = starts + width <= data.size
    if data.size >= width:
        out[fits] = sliding_window_view(data, width)[starts[fits]]
    for row in np.flatnonzero(~fits):   # only records within `width` bytes of the end
        piece = data[int(starts[row]):]
        out[row, :piece.size] = piece
    return out


class RecordBlock:
    """Header arrays of the records found in one buffer (a whole log, or one chunk of it
    read by `mavplan.tlog.stream`); all arrays (N,), in buffer order.

    offset: record start; time_us: int64 stored timestamp; version: 1 or 2; length: payload
    bytes; incompat: v2 incompat flags (0 for v1); seq, sysid, compid, msgid; packet_len:
    bytes of the MAVLink packet (incl. signature).
    """

    def __init__(self, data: bytes, offsets: np.ndarray, dialect: Dialect) -> None:
        self.data = data
        self.dialect = dialect
        d = np.frombuffer(data, dtype=np.uint8)
        self._bytes = d
        off = offsets
        self.offset = off
        p = off + 8
        n = off.shape[0]
        if n:
            self.time_us = gather_rows(d, off, 8).view(">u8").ravel().astype(np.int64)
        else:
            self.time_us = np.zeros(0, dtype=np.int64)
        v2 = d[p] == MAGIC_V2
        self.version = np.where(v2, 2, 1).astype(np.uint8)
        self.length = d[p + 1].astype(np.int64)
        seq = d[p + 2].copy()
        sysid = d[p + 3].copy()
        compid = d[p + 4].copy()
        msgid = d[p + 5].astype(np.int64)
        incompat = np.zeros(n, dtype=np.uint8)
        q = p[v2]
        incompat[v2] = d[q + 2]
        seq[v2] = d[q + 4]
        sysid[v2] = d[q + 5]
        compid[v2] = d[q + 6]
        msgid[v2] = (d[q + 7].astype(np.int64) | (d[q + 8].astype(np.int64) << 8)
                     | (d[q + 9].astype(np.int64) << 16))
        self.incompat, self.seq, self.sysid, self.compid, self.msgid = (
            incompat, seq, sysid, compid, msgid)
        self.header_len = np.where(v2, 10, 6).astype(np.int64)
        self.signed = v2 & ((incompat & SIGNED_FLAG) != 0)
        self.packet_len = self.header_len + self.length + 2 + np.where(self.signed, 13, 0)
        self._crc_ok: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.offset.shape[0])

    def packet(self, i: int) -> bytes:
        """Raw bytes of record i's MAVLink packet."""
        start = int(self.offset[i]) + 8
        return self.data[start:start + int(self.packet_len[i])]

    def check_crc(self, rows: np.ndarray) -> np.ndarray:
        """(k,) bool: CRC good (and msgid known) for the record indices `rows`."""
        rows = np.asarray(rows, dtype=np.int64)
        ok = np.zeros(rows.shape[0], dtype=bool)
        if not rows.size:
            return ok
        d = self._bytes
        extra = self.dialect.crc_extra(self.msgid[rows])
        p = self.offset[rows] + 8
        span = self.header_len[rows] - 1 + self.length[rows]  # bytes after the marker
        crc_pos = p + 1 + span
        stored = d[crc_pos].astype(np.uint16) | (d[crc_pos + 1].astype(np.uint16) << 8)
        known = extra >= 0
        for width in np.unique(span[known]):
            sel = np.flatnonzero(known & (span == width))
            matrix = gather_rows(d, p[sel] + 1, int(width))
            crc = crc_extra_step(crc_rows(matrix), extra[sel])
            ok[sel] = crc == stored[sel]
        return ok

    @property
    def crc_ok(self) -> np.ndarray:
        """(N,) bool, computed once over the whole buffer."""
        if self._crc_ok is None:
            self._crc_ok = self.check_crc(np.arange(len(self)))
        return self._crc_ok

    def _rows_of(self, msgid: int, sysid: int | None, compid: int | None) -> np.ndarray:
        mask = self.msgid == msgid
        if sysid is not None:
            mask &= self.sysid == sysid
        if compid is not None:
            mask &= self.compid == compid
        rows = np.flatnonzero(mask)
        if self._crc_ok is not None:
            return rows[self._crc_ok[rows]]
        return rows[self.check_crc(rows)]

    def decode(self, rows: np.ndarray, msgid: int, fields: Iterable[str] | None = None
               ) -> MessageArrays:
        """Decode the records `rows` (all of message `msgid`, CRCs checked) into arrays."""
        dtype = self.dialect.payload_dtype(msgid)
        name = self.dialect.names_by_id[msgid]
        wanted = list(fields) if fields is not None else list(dtype.names or ())
        unknown = [f for f in wanted if f not in (dtype.names or ())]
        if unknown:
            raise InputError(None, f"{name} has no field(s) {', '.join(unknown)}")
        size = dtype.itemsize
        start = self.offset[rows] + 8 + self.header_len[rows]
        # MAVLink 2 trims trailing zero bytes and v1 omits extensions: pad back to full size.
        matrix = gather_rows(self._bytes, start, size)
        matrix[np.arange(size) >= self.length[rows][:, None]] = 0
        records = matrix.view(dtype).ravel()
        return MessageArrays(name, self.time_us[rows], self.sysid[rows], self.compid[rows],
                             {f: np.ascontiguousarray(records[f]) for f in wanted})

    def select(self, name: str, fields: Iterable[str] | None = None, *,
               sysid: int | None = None, compid: int | None = None) -> MessageArrays:
        """Decode every good packet of message type `name` into arrays (optionally one source)."""
        msgid = self.dialect.msgid(name)
        return self.decode(self._rows_of(msgid, sysid, compid), msgid, fields)

    def rows(self, types: Iterable[str] | None = None, sysid: int | None = None) -> np.ndarray:
        """Indices of good records, optionally only these message types / source system."""
        mask = self.crc_ok.copy()
        if types is not None:
            ids = [self.dialect.msgid(t) for t in types]
            mask &= np.isin(self.msgid, ids)
        if sysid is not None:
            mask &= self.sysid == sysid
        return np.flatnonzero(mask)


class Tlog(RecordBlock):
    """Index of one whole tlog held in memory (see `RecordBlock` for the arrays); for a log
    of any size read in bounded memory, see `mavplan.tlog.stream.scan_tlog`."""

    def __init__(self, data: bytes, dialect: str | Dialect = "ardupilotmega",
                 source: str | Path | None = None) -> None:
        self.source = source
        self._walk = walk_records(data)
        super().__init__(data, self._walk.offsets,
                         dialect if isinstance(dialect, Dialect) else load_dialect(dialect))

    @classmethod
    def open(cls, path: str | Path, dialect: str | Dialect = "ardupilotmega") -> Tlog:
        """Read a tlog file; InputError if it cannot be read."""
        try:
            data = Path(path).read_bytes()
        except OSError as error:
            raise InputError(path, f"cannot read tlog: {error.strerror or error}") from None
        return cls(data, dialect, source=path)

    def messages(self, types: Iterable[str] | None = None,
                 sysid: int | None = None) -> Iterator[tuple[int, object]]:
        """Yield (time_us, pymavlink message) for good records, decoded by pymavlink.

        Each message also gets `_timestamp` (seconds) and `_link` (the low 2 timestamp bits,
        MAVProxy's link number) as pymavlink's own log reader sets them.
        """
        mav = self.dialect.module.MAVLink(None)
        error = self.dialect.module.MAVError
        for i in self.rows(types, sysid):
            try:
                msg = mav.decode(bytearray(self.packet(int(i))))
            except error:
                continue
            stamp = int(self.time_us[i])
            msg._timestamp = stamp * 1e-6
            msg._link = stamp & 3
            yield stamp, msg

    def stats(self) -> ScanStats:
        counter = StatsCounter(self.dialect)
        counter.add(self, self._walk)
        return counter.finish()


class StatsCounter:
    """ScanStats accumulated block by block (the one implementation of the scan counts)."""

    def __init__(self, dialect: Dialect) -> None:
        self.dialect = dialect
        self.records = self.bad_crc = self.unknown = self.garbage = self.resyncs = 0
        self.truncated = self.back = self.largest_back = self.v1 = self.v2 = 0
        self.signed = self.good_bytes = self.bytes_scanned = 0
        self.counts: dict[int, int] = {}
        self.bad_by_msgid: dict[int, int] = {}
        self.first: int | None = None
        self.last: int | None = None

    def add(self, block: RecordBlock, walk: WalkResult) -> None:
        """Count one block and its walk (`walk.truncated_tail_bytes` only from the last)."""
        self.garbage += walk.garbage_bytes
        self.resyncs += walk.resyncs
        self.truncated += walk.truncated_tail_bytes
        self.bytes_scanned += walk.consumed
        n = len(block)
        if not n:
            return
        ok = block.crc_ok
        known = self.dialect.crc_extra(block.msgid) >= 0
        bad = known & ~ok
        for table, mask in ((self.counts, ok), (self.bad_by_msgid, bad)):
            ids, counts = np.unique(block.msgid[mask], return_counts=True)
            for i, c in zip(ids.tolist(), counts.tolist()):
                table[i] = table.get(i, 0) + c
        stamps = block.time_us
        jumps = np.diff(stamps) if self.last is None else np.diff(stamps, prepend=self.last)
        back = jumps[jumps < 0]
        self.records += n
        self.bad_crc += int(bad.sum())
        self.unknown += int((~known).sum())
        self.back += int(back.size)
        if back.size:
            self.largest_back = max(self.largest_back, int(-back.min()))
        self.v1 += int((ok & (block.version == 1)).sum())
        self.v2 += int((ok & (block.version == 2)).sum())
        self.signed += int((ok & block.signed).sum())
        self.good_bytes += int(block.packet_len[ok].sum()) + 8 * int(ok.sum())
        if self.first is None:
            self.first = int(stamps[0])
        self.last = int(stamps[-1])

    def finish(self) -> ScanStats:
        names = self.dialect.names_by_id
        return ScanStats(
            records=self.records,
            counts={names[i]: c for i, c in sorted(self.counts.items())},
            bad_crc=self.bad_crc, bad_crc_by_msgid=dict(sorted(self.bad_by_msgid.items())),
            unknown_msgid=self.unknown, garbage_bytes=self.garbage, resyncs=self.resyncs,
            truncated_tail_bytes=self.truncated, backward_jumps=self.back,
            largest_backward_jump_us=self.largest_back, mavlink1=self.v1, mavlink2=self.v2,
            signed=self.signed, first_time_us=self.first, last_time_us=self.last,
            good_bytes=self.good_bytes, bytes_scanned=self.bytes_scanned)

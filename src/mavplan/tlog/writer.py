"""tlog writer: `[8-byte big-endian µs timestamp][raw MAVLink packet]` records, as QGC writes.

Durability and "atomic" for a log that grows during a flight:
- the file is created exclusively (`open(..., "xb")`): an existing log is never truncated or
  appended to; writing to an existing path raises FileExistsError;
- every record goes out in one `write()` on an unbuffered file, so the file only ever holds
  whole records (plus at worst a partial last one if the OS dies mid-write, which readers treat
  as a truncated tail); a killed process leaves a log readable to its last record;
- `close()` fsyncs. Writes are serialised by a lock, so a receive thread and a send thread can
  share one writer; records the writer stamps itself (no `time_us`) are stamped under that
  lock and never earlier than the record before them, so its logs' timestamps never go back
  (replay, report and every other reader see the order in which they were logged).

Signing: packets are logged as they went over the wire, signature included, so a replay is
byte-exact; but SETUP_SIGNING (msgid 256, it carries the secret key) is never written, as the
MAVLink signing guide asks of logs (`write` returns False for it and counts it).

Link bits, as MAVProxy stores them: MAVProxy keeps the link number in the low 2 bits of the
timestamp, `(t & ~3) | link` for packets received on link 0..2 and `| 3` for packets it sent.
`write(..., outgoing=True)` sets 3, `outgoing=False` sets `link`; `outgoing=None` (default)
stores the timestamp unchanged, as QGC and Mission Planner do. Readers: pymavlink exposes the
low bits as `msg._link`; QGC and Mission Planner ignore them (±3 µs).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterable
from pathlib import Path
from types import TracebackType

MAGIC_V1 = 0xFE
MAGIC_V2 = 0xFD
LINK_OUTGOING = 3
MSG_ID_SETUP_SIGNING = 256


def packet_length(packet: bytes) -> int:
    """Length a MAVLink packet declares in its header (incl. signature); ValueError if not one."""
    if len(packet) < 8 or packet[0] not in (MAGIC_V1, MAGIC_V2):
        raise ValueError("not a MAVLink packet (no 0xFE/0xFD start marker)")
    if packet[0] == MAGIC_V2:
        return 12 + packet[1] + (13 if packet[2] & 1 else 0)
    return 8 + packet[1]


def _not_before(now_us: int, last_us: int, bits: int | None) -> int:
    """The stamp for a record written now: `now_us`, raised to no earlier than `last_us`;
    with MAVProxy link `bits`, the smallest such value whose low 2 bits are `bits`."""
    stamp = max(now_us, last_us)
    if bits is None:
        return stamp
    stamp = (stamp & ~3) | bits
    return stamp if stamp >= last_us else stamp + 4


def tlog_bytes(records: Iterable[tuple[int, bytes]]) -> bytes:
    """(time_us, packet) records as the bytes of a tlog, in memory (no checks: test logs may be
    damaged on purpose; a file written for keeps goes through `TlogWriter`)."""
    return b"".join(int(t).to_bytes(8, "big") + bytes(p) for t, p in records)


class TlogWriter:
    """Append-only tlog writer; use as a context manager.

    >>> with TlogWriter("flight.tlog") as log:
    ...     log.write(msg.get_msgbuf())            # now, unchanged timestamp
    ...     log.write(sent_bytes, outgoing=True)   # MAVProxy-style direction bit
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file = open(self.path, "xb", buffering=0)
        self._lock = threading.Lock()
        self.records = 0
        self.bytes_written = 0
        self.withheld_setup_signing = 0
        self._last_stamp = 0

    def write(self, packet: bytes, time_us: int | None = None, *,
              outgoing: bool | None = None, link: int = 0) -> bool:
        """Append one record; `time_us` defaults to now (µs since the Unix epoch).

        packet: one whole MAVLink 1 or 2 packet (signature included if signed); ValueError if
        its header length disagrees with its size, so the log always stays walkable.
        Returns False (and writes nothing) for SETUP_SIGNING.
        """
        packet = bytes(packet)
        if packet_length(packet) != len(packet):
            raise ValueError(f"MAVLink packet of {len(packet)} bytes declares "
                             f"{packet_length(packet)}")
        if packet[0] == MAGIC_V2 and packet[7] | packet[8] << 8 | packet[9] << 16 == \
                MSG_ID_SETUP_SIGNING:
            self.withheld_setup_signing += 1
            return False
        if outgoing is not None and not 0 <= link <= 2:
            raise ValueError("MAVProxy link numbers for received packets are 0..2")
        bits = None if outgoing is None else (LINK_OUTGOING if outgoing else link)
        with self._lock:
            if self._file.closed:
                raise ValueError(f"{self.path}: tlog writer is closed")
            if time_us is None:
                # Stamped under the lock, never before the record written last: the receive
                # and send threads share the writer, and a thread stamping a packet and then
                # losing the processor used to write it after a later-stamped one.
                stamp = _not_before(time.time_ns() // 1000, self._last_stamp, bits)
            else:
                stamp = int(time_us) if bits is None else (int(time_us) & ~3) | bits
            record = stamp.to_bytes(8, "big") + packet
            self._file.write(record)
            self._last_stamp = max(self._last_stamp, stamp)
            self.records += 1
            self.bytes_written += len(record)
        return True

    def close(self) -> None:
        with self._lock:
            if not self._file.closed:
                try:
                    os.fsync(self._file.fileno())
                finally:
                    self._file.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

"""MAVLink 2 signing keys: a 32-byte secret stored as 64 hexadecimal characters.

The key comes from `--signing-key FILE` or, failing that, the environment variable
MAVPLAN_SIGNING_KEY (the 64 hex characters themselves, or the path of a key file).
Error messages name the file, never the key.
"""

from __future__ import annotations

import hashlib
import os
import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mavplan.errors import InputError

SIGNING_KEY_ENV = "MAVPLAN_SIGNING_KEY"
KEY_BYTES = 32
_HEX_KEY = re.compile(r"^[0-9a-fA-F]{64}$")
_EPOCH_2015_S = 1420070400


def parse_key_text(text: str, source: str) -> bytes:
    """64 hex characters (surrounding whitespace ignored) -> 32 bytes."""
    stripped = text.strip()
    if not _HEX_KEY.match(stripped):
        raise InputError(source, "signing key must be 64 hexadecimal characters (32 bytes)")
    return bytes.fromhex(stripped)


MAX_KEY_FILE_BYTES = 4096


def load_signing_key(path: str | Path | None = None) -> bytes | None:
    """The key from `path`, else from $MAVPLAN_SIGNING_KEY, else None (no signing)."""
    if path is not None:
        from mavplan.fileio import read_input
        # A key file is 64 hex characters: a regular file of at most 4 KiB (comments, CRLF).
        text = read_input(path, MAX_KEY_FILE_BYTES, "signing key file").decode("ascii", "replace")
        return parse_key_text(text, str(path))
    value = os.environ.get(SIGNING_KEY_ENV)
    if not value:
        return None
    if _HEX_KEY.match(value.strip()):
        return parse_key_text(value, f"${SIGNING_KEY_ENV}")
    if not Path(value).is_file():   # never echo the value: it may be a mistyped key
        raise InputError(f"${SIGNING_KEY_ENV}", "must hold 64 hexadecimal characters or the "
                                                "path of a key file")
    return load_signing_key(value)


def signing_timestamp_now() -> int:
    """The MAVLink signing clock: units of 10 µs since 2015-01-01 00:00 UTC."""
    return int((max(time.time(), _EPOCH_2015_S) - _EPOCH_2015_S) * 100_000)


RADIO_STATUS_ID = 109  # from the radio, which cannot sign


def apply_signing(conn: Any, key: bytes, *, link_id: int, initial_timestamp: int | None,
                  allow_unsigned: Callable[[], bool],
                  stream_timestamps: dict | None = None) -> None:
    """Sign everything `conn` (a mavutil connection) sends; accept only good signatures,
    plus RADIO_STATUS and, while `allow_unsigned()` is true, unsigned packets. The
    timestamp never goes below `initial_timestamp`, and `stream_timestamps` (the last
    timestamp per incoming (link id, system, component) stream) carries the replay
    protection over from a previous connection."""
    timestamp = max(initial_timestamp or 0, signing_timestamp_now())

    def accept_unsigned(_mav: Any, message_id: int) -> bool:
        return allow_unsigned() or message_id == RADIO_STATUS_ID

    conn.setup_signing(key, sign_outgoing=True, allow_unsigned_callback=accept_unsigned,
                       initial_timestamp=timestamp, link_id=link_id)
    mav = conn.mav
    mav.signing.stream_timestamps.update(stream_timestamps or {})
    mav.check_signature = lambda buf, system, component: check_signature(mav, buf, system,
                                                                         component)


_NEW_STREAM_WINDOW = 6_000_000   # 1 min in 10 µs units: how old a new stream may start


def check_signature(mav: Any, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """Accept a signed packet (devguide message_signing.md) without letting a forged one
    touch the replay clocks.

    pymavlink's own check records a packet's timestamp before checking its signature, so
    one forged packet stamped far in the future makes every later genuine packet of that
    (link id, system, component) stream look like a replay. Here the signature comes
    first; the timestamp must then be newer than the stream's last, or, for a new stream,
    at most a minute behind our clock."""
    signing = mav.signing
    if len(msgbuf) < 13 or signing.secret_key is None:
        return False
    digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
    if digest != bytes(msgbuf[-6:]):
        return False
    low, high = mav.mav_sign_unpacker.unpack(msgbuf[-12:-6])
    timestamp = low + (high << 32)
    stream = (msgbuf[-13], src_system, src_component)
    last = signing.stream_timestamps.get(stream)
    if last is not None and timestamp <= last:
        return False
    if last is None and timestamp + _NEW_STREAM_WINDOW < signing.timestamp:
        return False
    signing.stream_timestamps[stream] = timestamp
    signing.timestamp = max(signing.timestamp, timestamp)
    return True

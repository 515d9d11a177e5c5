"""MAVLink 2 signing setup from a key file (64 hex characters = the 32-byte secret).

The key is read from a file so it never appears on a command line; it is never printed.
"""

from __future__ import annotations

import time
from pathlib import Path

# MAVLink signing epoch: 2015-01-01 00:00:00 UTC, in units of 10 µs.
_EPOCH_UNIX_S = 1420070400


class SigningKeyError(ValueError):
    """The key file is missing or does not hold 64 hex characters (message never has the key)."""


def load_key(path: str | Path) -> bytes:
    """Read the 32-byte secret from `path`; raises SigningKeyError without echoing content."""
    try:
        text = Path(path).read_text(encoding="ascii", errors="strict").strip()
    except (OSError, UnicodeDecodeError) as error:
        raise SigningKeyError(f"{path}: cannot read signing key ({type(error).__name__})") from None
    if len(text) != 64:
        raise SigningKeyError(f"{path}: signing key must be 64 hex characters, got {len(text)}")
    try:
        return bytes.fromhex(text)
    except ValueError:
        raise SigningKeyError(f"{path}: signing key is not hexadecimal") from None


def _reject_unsigned(_mav: object, _msg_id: int) -> bool:
    return False


def configure(mav: object, key: bytes, *, sign_outgoing: bool, link_id: int = 0,
              reset_timestamp: bool = True) -> None:
    """Enable signing on a pymavlink MAVLink object; unsigned and bad packets are dropped.

    `reset_timestamp=False` keeps the signing state's clock, for parsers sharing one state.
    """
    signing = mav.signing  # type: ignore[attr-defined]
    signing.secret_key = key
    signing.link_id = link_id
    if reset_timestamp:
        signing.timestamp = int((time.time() - _EPOCH_UNIX_S) * 1e5)
    signing.sign_outgoing = sign_outgoing
    signing.allow_unsigned_callback = _reject_unsigned
    mav.check_signature = lambda buf, src_sys, src_comp: check_signature_strict(  # type: ignore[attr-defined]
        mav, buf, src_sys, src_comp)


def check_signature_strict(mav: object, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
    """Signature check that, unlike pymavlink's, never lets a bad packet move a stream's clock.

    Verifies the SHA-256 signature first, then the per-stream timestamp rules (devguide
    message_signing.md): newer than the stream's last, or a new stream at most 1 min behind.
    """
    import hashlib

    signing = mav.signing  # type: ignore[attr-defined]
    if len(msgbuf) < 13 or signing.secret_key is None:
        return False
    digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
    if digest != bytes(msgbuf[-6:]):
        return False
    tlow, thigh = mav.mav_sign_unpacker.unpack(msgbuf[-12:-6])  # type: ignore[attr-defined]
    timestamp = tlow + (thigh << 32)
    key = (msgbuf[-13], src_system, src_component)
    last = signing.stream_timestamps.get(key)
    if last is not None and timestamp <= last:
        return False
    if last is None and timestamp + 6_000_000 < signing.timestamp:
        return False
    signing.stream_timestamps[key] = timestamp
    signing.timestamp = max(signing.timestamp, timestamp)
    return True

"""MAVLink 2 signing setup from a key file (64 hex characters = the 32-byte secret).

The key is read from a file so it never appears on a command line; it is never printed.

Replay protection across restarts (devguide message_signing.md, "Timestamp handling"): the
vehicle keeps, in a state file (`SigningState`, by default `<key file>.state` for
`python -m sitl`), the newest timestamp it accepted on every stream (link id, system id,
component id) and its own signing clock. It writes the file before it acts on each accepted
signed packet and when it stops, and reads it back when it starts: its clock starts at the
larger of the Unix time and the stored clock, and a stream it has heard before must go on
from its stored timestamp. So a packet captured before a restart stays old after it.
The file holds a fingerprint of the key (never the key): another key starts afresh.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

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


def unix_signing_timestamp() -> int:
    """Now, in the signing clock's units (10 µs since 2015-01-01 UTC)."""
    return int((time.time() - _EPOCH_UNIX_S) * 1e5)


class SigningStateError(ValueError):
    """The state file cannot be read or written (the message never holds the key)."""


class SigningState:
    """The persisted replay-protection state of one key: streams' last timestamps and the
    vehicle's signing clock. `watch` the MAVLink signing objects that share it."""

    _MAX_TEXT = 16 * 1024 * 1024   # a state file is small; a huge one is not ours

    def __init__(self, path: str | Path, key: bytes) -> None:
        self.path = Path(path)
        self.fingerprint = hashlib.sha256(b"mavplan-sitl-signing-state" + key).hexdigest()[:16]
        self.timestamp = 0
        self.streams: dict[tuple[int, int, int], int] = {}
        self._signings: list[Any] = []
        self.writes = 0
        self._load()
        self.save()   # fails now, at start, if the file cannot be written

    def _load(self) -> None:
        try:
            with open(self.path, "rb") as handle:
                text = handle.read(self._MAX_TEXT + 1)
        except FileNotFoundError:
            return
        except OSError as error:
            raise SigningStateError(f"{self.path}: cannot read signing state "
                                    f"({error.strerror or type(error).__name__})") from None
        try:
            if len(text) > self._MAX_TEXT:
                raise ValueError("too large")
            doc = json.loads(text)
            if doc.get("key") != self.fingerprint:
                return                              # another key: nothing to keep
            self.timestamp = int(doc["timestamp"])
            self.streams = {tuple(int(v) for v in k.split(",")): int(t)   # type: ignore[misc]
                            for k, t in doc["streams"].items()}
        except (ValueError, KeyError, TypeError, AttributeError):
            raise SigningStateError(f"{self.path}: not a signing state file") from None

    def watch(self, signing: Any, *, inbound: bool) -> None:
        """Start `signing` (a pymavlink MAVLinkSigning) from the stored state."""
        signing.timestamp = max(unix_signing_timestamp(), self.timestamp + 1,
                                getattr(signing, "timestamp", 0))
        if inbound:
            signing.stream_timestamps.update(self.streams)
        self._signings.append(signing)

    def accepted(self, signing: Any) -> None:
        """Called for every accepted signed packet, before it is acted on."""
        self.streams.update(signing.stream_timestamps)
        self.save()

    def save(self) -> None:
        """Write the state atomically (temporary file beside it, then rename)."""
        for signing in self._signings:
            self.timestamp = max(self.timestamp, int(signing.timestamp))
        doc = {"key": self.fingerprint, "timestamp": self.timestamp,
               "streams": {",".join(map(str, k)): t for k, t in self.streams.items()}}
        folder = self.path.parent if str(self.path.parent) else Path(".")
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", dir=folder)
            try:
                with os.fdopen(fd, "w") as handle:
                    json.dump(doc, handle)
                os.replace(tmp, self.path)
            except BaseException:
                try:
                    os.unlink(tmp)
                except OSError:
                    pass
                raise
        except OSError as error:
            raise SigningStateError(f"{self.path}: cannot write signing state "
                                    f"({error.strerror or type(error).__name__})") from None
        self.writes += 1


def _reject_unsigned(_mav: object, _msg_id: int) -> bool:
    return False


def configure(mav: object, key: bytes, *, sign_outgoing: bool, link_id: int = 0,
              reset_timestamp: bool = True, state: SigningState | None = None) -> None:
    """Enable signing on a pymavlink MAVLink object; unsigned and bad packets are dropped.

    `reset_timestamp=False` keeps the signing state's clock, for parsers sharing one state.
    With `state`, the clock and (for a parser) the streams start from the stored state and
    every accepted packet is stored before it is acted on.
    """
    signing = mav.signing  # type: ignore[attr-defined]
    signing.secret_key = key
    signing.link_id = link_id
    if reset_timestamp:
        signing.timestamp = unix_signing_timestamp()
        if state is not None:
            state.watch(signing, inbound=not sign_outgoing)
    signing.persist = state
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
    persist = getattr(signing, "persist", None)
    if persist is not None:
        try:
            persist.accepted(signing)
        except SigningStateError:
            return False   # a packet whose acceptance cannot be stored is not acted on
    return True

"""Shared helpers for the sitl autopilot tests: an in-process vehicle and bounded waits."""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from sitl.server import Sitl, SitlConfig


@contextlib.contextmanager
def running_sitl(**config: Any) -> Iterator[Sitl]:
    """A vehicle on udpin://127.0.0.1:<free port> (unless endpoints given), always stopped."""
    config.setdefault("endpoints", ["udpin://127.0.0.1:0"])
    with Sitl(SitlConfig(**config)) as sitl:
        yield sitl


def wait_until(predicate: Callable[[], Any], timeout_s: float, step_s: float = 0.02) -> Any:
    """Poll `predicate` until truthy; returns its value or raises AssertionError on timeout."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"condition not met within {timeout_s} s")
        time.sleep(step_s)


class Gcs:
    """A pymavlink ground station (255/190) talking to a vehicle's udpin port."""

    def __init__(self, port: int, *, source_component: int = 190, signing_key: bytes | None = None) -> None:
        import os

        os.environ["MAVLINK20"] = "1"  # pymavlink picks the MAVLink 2 dialect at connect time
        from pymavlink import mavutil

        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                               source_component=source_component, dialect="common")
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True)
        self.mav = self.conn.mav
        self.heartbeat()

    def heartbeat(self) -> None:
        self._last_heartbeat = time.monotonic()
        self.mav.heartbeat_send(6, 8, 0, 0, 0)

    def recv(self, types: str | list[str], timeout_s: float = 2.0, cond: Callable[[Any], bool] | None = None) -> Any:
        """Next message of `types` (satisfying `cond`) within timeout_s, else None."""
        deadline = time.monotonic() + timeout_s
        while True:
            now = time.monotonic()
            left = deadline - now
            if left <= 0:
                return None
            if now - self._last_heartbeat > 1.0:  # a ground station heartbeats at 1 Hz
                self.heartbeat()
            msg = self.conn.recv_match(type=types, blocking=True, timeout=min(left, 0.2))
            if msg is not None and (cond is None or cond(msg)):
                return msg

    def drain(self) -> int:
        """Discard what arrived while nobody read: at a fast simulator speed the socket buffer
        fills within a second or so, and a full buffer drops the next packet (an ACK, say)."""
        count = 0
        deadline = time.monotonic() + 1.0  # bounded even if packets keep arriving
        while time.monotonic() < deadline and self.conn.recv_match(blocking=False) is not None:
            count += 1
        return count

    def command(self, command: int, *params: float, timeout_s: float = 2.0) -> Any:
        p = list(params) + [0.0] * (7 - len(params))
        self.mav.command_long_send(1, 1, command, 0, *p)
        return self.recv("COMMAND_ACK", timeout_s, lambda m: m.command == command)

    def close(self) -> None:
        self.conn.close()


@contextlib.contextmanager
def gcs_for(sitl: Sitl, **kwargs: Any) -> Iterator[Gcs]:
    gcs = Gcs(sitl.ports[0], **kwargs)
    try:
        # the vehicle answers once it has heard us: wait for its first heartbeat
        assert gcs.recv("HEARTBEAT", 3.0) is not None
        yield gcs
    finally:
        gcs.close()


class PacketRecorder:
    """The `writer` of an in-process vehicle: its outgoing packets decoded back, as a ground
    station would see them."""

    def __init__(self) -> None:
        self.parser = mavlink2.MAVLink(None)
        self.messages: list = []

    def write(self, data: bytes) -> None:
        self.messages.extend(self.parser.parse_buffer(data) or [])

    def of(self, kind: str) -> list:
        return [m for m in self.messages if m.get_type() == kind]

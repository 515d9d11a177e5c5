"""A MAVLink session with one vehicle: transport, GCS heartbeat, receive thread,
vehicle discovery, message subscriptions and a raw-bytes hook for logging.

Typical use::

    with Session("udpin://0.0.0.0:14540") as session:
        vehicle = session.wait_vehicle(timeout_s=5.0)     # LinkError if none
        with session.subscribe("COMMAND_ACK") as acks:    # subscribe before sending
            session.send(session.mav.command_long_encode(...))
            ack = acks.get(timeout_s=1.0)                 # LinkTimeout if none

Threads: one background thread receives, dispatches and sends the 1 Hz GCS heartbeat.
`send` may be called from any thread. Subscriptions are thread-safe queues; callbacks
registered with `on_message` run in the receive thread and must be quick.

Once a vehicle is chosen, only its packets (its system id; by default also its component
id) reach subscriptions and the vehicle state (`latest`, `heartbeat`). The raw hook sees
every packet in both directions, as sent or received (signature included).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.endpoints import (DEFAULT_ENDPOINT, Endpoint, learn_last_sender, open_connection,
                                    parse_endpoint)
from mavplan.link.signing import apply_signing
from mavplan.link.subscription import (AUTOPILOT_COMPONENT_ID, LinkTimeout, MessageFilter,
                                       Subscription, TransportLost, Vehicle,
                                       is_vehicle_heartbeat)

__all__ = ["AUTOPILOT_COMPONENT_ID", "LinkTimeout", "RawHook", "Session", "Subscription",
           "Vehicle"]

_log = logging.getLogger(__name__)

RawHook = Callable[[bytes, str], None]
"""Called with (packet bytes, "in" | "out") for every packet; runs in the sending or
receiving thread, so it must not block (the tlog writer appends one record)."""

class Session:
    """One ground-station link to one vehicle. Use as a context manager or call close()."""

    def __init__(self, endpoint: str | Endpoint = DEFAULT_ENDPOINT, *, system_id: int = 255,
                 component_id: int = 190, target_system: int | None = None,
                 signing_key: bytes | None = None, allow_unsigned: bool = False,
                 heartbeat_rate_hz: float = 1.0, raw_hook: RawHook | None = None) -> None:
        self.endpoint = parse_endpoint(endpoint) if isinstance(endpoint, str) else endpoint
        self.system_id = system_id
        self.component_id = component_id
        self.target_system = target_system
        self.allow_unsigned = allow_unsigned
        self.heartbeat_period_s = 1.0 / heartbeat_rate_hz if heartbeat_rate_hz > 0 else 0.0
        self._signing_key = signing_key
        self._signing_link_id = 1
        self._raw_hooks: list[RawHook] = [raw_hook] if raw_hook else []
        self._subscriptions: list[Subscription] = []
        self._callbacks: list[tuple[frozenset[str], Callable[[Any], None]]] = []
        self._latest: dict[str, Any] = {}
        self._lock = threading.RLock()          # subscriptions, callbacks, state
        self._send_lock = threading.Lock()      # the encoder's sequence and signing clock
        self._vehicle: Vehicle | None = None
        self._vehicle_found = threading.Event()
        self._heartbeats_seen: dict[tuple[int, int], tuple[int, int]] = {}
        self._last_heartbeat_monotonic: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._conn: Any | None = None
        self.reconnect_interval_s = 1.0
        self.reconnects = 0
        self.link_down = False
        self.packets_in = 0
        self.packets_out = 0
        self.bad_packets = 0
        self.callback_errors = 0            # exceptions raised by hooks and callbacks
        self.last_callback_error = ""

    # ----------------------------------------------------------------- lifecycle
    def open(self) -> "Session":
        """Open the transport and start the receive/heartbeat thread."""
        if self._conn is not None:
            return self
        self._conn = self._open_transport(initial_timestamp=None)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name=f"mavplan-link {self.endpoint}",
                                        daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread and close the transport. Safe to call twice."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        self._thread = None
        conn, self._conn = self._conn, None
        if conn is not None:
            try:
                conn.close()
            except OSError:
                pass

    def reconnect(self) -> None:
        """Reopen the transport (e.g. after a serial or TCP drop). Signing continues with
        the same key and link id and a timestamp that never goes backwards; the last
        timestamp seen on each incoming stream is kept, so packets captured before the
        reconnect cannot be replayed after it."""
        with self._send_lock:
            old = self._conn
            timestamp = old.mav.signing.timestamp + 1 if old is not None else None
            streams = dict(old.mav.signing.stream_timestamps) if old is not None else {}
            if old is not None:
                try:
                    old.close()
                except (OSError, AttributeError):
                    pass
            self._conn = self._open_transport(initial_timestamp=timestamp,
                                              stream_timestamps=streams)

    def __enter__(self) -> "Session":
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _open_transport(self, initial_timestamp: int | None,
                        stream_timestamps: dict | None = None) -> Any:
        conn = open_connection(self.endpoint, self.system_id, self.component_id)
        conn.mav.set_send_callback(self._on_sent)
        if self.endpoint.scheme == "tcpout":
            # mavutil prints and returns empty reads on EOF; raise so the loop reconnects.
            conn.handle_eof = conn.handle_disconnect = self._transport_lost
        if self._signing_key is not None:
            apply_signing(conn, self._signing_key, link_id=self._signing_link_id,
                          initial_timestamp=initial_timestamp,
                          allow_unsigned=lambda: self.allow_unsigned,
                          stream_timestamps=stream_timestamps)
        return conn

    @staticmethod
    def _transport_lost() -> None:
        raise TransportLost("connection closed by the vehicle")

    @property
    def signing(self) -> bool:
        return self._signing_key is not None

    # ---------------------------------------------------------------- sending
    @property
    def mav(self) -> Any:
        """The pymavlink encoder: build messages with `session.mav.<name>_encode(...)`."""
        if self._conn is None:
            raise LinkError(f"session on {self.endpoint} is not open")
        return self._conn.mav

    def send(self, message: Any) -> None:
        """Send one message (thread-safe); the raw hook sees the packed bytes."""
        conn = self._conn
        if conn is None:
            raise LinkError(f"session on {self.endpoint} is closed")
        with self._send_lock:
            try:
                conn.mav.send(message)
            except OSError as error:
                raise LinkError(f"send on {self.endpoint} failed: {error}") from error

    def _on_sent(self, message: Any) -> None:
        self.packets_out += 1
        self._call_raw_hooks(message.get_msgbuf(), "out")

    def send_heartbeat(self) -> None:
        self.send(self.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                            0, 0, mavlink.MAV_STATE_ACTIVE))

    # ------------------------------------------------------------- raw hooks
    def add_raw_hook(self, hook: RawHook) -> None:
        with self._lock:
            self._raw_hooks.append(hook)

    def remove_raw_hook(self, hook: RawHook) -> None:
        with self._lock:
            if hook in self._raw_hooks:
                self._raw_hooks.remove(hook)

    def _call_raw_hooks(self, packet: bytes, direction: str) -> None:
        for hook in tuple(self._raw_hooks):
            try:
                hook(bytes(packet), direction)
            except Exception as error:  # noqa: BLE001 (a failing recorder must not cut the link)
                self._note_callback_error(error)

    def _note_callback_error(self, error: Exception) -> None:
        self.callback_errors += 1
        self.last_callback_error = repr(error)

    # ---------------------------------------------------------------- vehicle
    def wait_vehicle(self, timeout_s: float = 5.0) -> Vehicle:
        """Block until an autopilot HEARTBEAT (component 1) arrives; LinkError otherwise."""
        if self._conn is None:
            self.open()
        if not self._vehicle_found.wait(timeout_s):
            seen = ", ".join(f"{s}/{c} type {t} autopilot {a}"
                             for (s, c), (t, a) in sorted(self._heartbeats_seen.items()))
            hint = f" (heartbeats seen only from {seen})" if seen else ""
            raise LinkError(f"no vehicle heartbeat on {self.endpoint} within {timeout_s:g} s{hint}")
        assert self._vehicle is not None
        return self._vehicle

    @property
    def vehicle(self) -> Vehicle:
        if self._vehicle is None:
            raise LinkError(f"no vehicle found yet on {self.endpoint}")
        return self._vehicle

    @property
    def autopilot(self) -> Any:
        """The per-autopilot behaviour object (px4.Px4 or ardupilot.ArduPilot)."""
        from mavplan.link.personality import autopilot_for
        return autopilot_for(self)

    def latest(self, message_type: str) -> Any | None:
        """The newest message of this type from the vehicle component (None if none yet)."""
        return self._latest.get(message_type)

    @property
    def heartbeat(self) -> Any:
        message = self._latest.get("HEARTBEAT")
        if message is None:
            raise LinkError(f"no vehicle heartbeat on {self.endpoint}")
        return message

    def heartbeat_age_s(self) -> float:
        """Seconds since the vehicle's last HEARTBEAT (inf before the first)."""
        last = self._last_heartbeat_monotonic
        return float("inf") if last is None else time.monotonic() - last

    # ---------------------------------------------------------- subscriptions
    def subscribe(self, *types: str, condition: MessageFilter | None = None,
                  any_component: bool = False) -> Subscription:
        """Queue future vehicle messages of these types (optionally filtered)."""
        sub = Subscription(self, frozenset(types), condition, any_component)
        with self._lock:
            self._subscriptions.append(sub)
        return sub

    def _remove_subscription(self, sub: Subscription) -> None:
        with self._lock:
            if sub in self._subscriptions:
                self._subscriptions.remove(sub)

    def on_message(self, types: Iterable[str], callback: Callable[[Any], None]) -> Callable[[], None]:
        """Call `callback(msg)` in the receive thread; returns a function that unregisters."""
        entry = (frozenset(types), callback)
        with self._lock:
            self._callbacks.append(entry)

        def unregister() -> None:
            with self._lock:
                if entry in self._callbacks:
                    self._callbacks.remove(entry)
        return unregister

    def wait_message(self, *types: str, timeout_s: float, condition: MessageFilter | None = None,
                     what: str | None = None) -> Any:
        """The next matching vehicle message; LinkTimeout after `timeout_s`."""
        with self.subscribe(*types, condition=condition) as sub:
            return sub.get(timeout_s, what)

    # ------------------------------------------------------------ receive loop
    def _run(self) -> None:
        next_heartbeat = time.monotonic()
        while not self._stop.is_set():
            conn = self._conn
            if conn is None:
                break
            now = time.monotonic()
            if self.heartbeat_period_s and now >= next_heartbeat:
                try:
                    self.send_heartbeat()
                except LinkError:
                    pass
                next_heartbeat = max(next_heartbeat + self.heartbeat_period_s, now)
            try:
                message = conn.recv_msg()
            except (OSError, ValueError) as error:
                if self._stop.is_set():
                    break
                if isinstance(error, TransportLost) or self.endpoint.scheme == "tcpout":
                    self._try_reconnect()
                else:
                    time.sleep(0.05)   # transport hiccup; keep the loop alive
                continue
            if message is None:
                try:
                    conn.select(0.02)
                except (OSError, ValueError):
                    time.sleep(0.02)
                continue
            self._dispatch(message)

    def _try_reconnect(self) -> None:
        """Reopen a dropped stream transport, at most once per `reconnect_interval_s`."""
        self.link_down = True
        if self._stop.wait(self.reconnect_interval_s):
            return
        try:
            self.reconnect()
        except LinkError:
            return
        self.link_down = False
        self.reconnects += 1

    def _dispatch(self, message: Any) -> None:
        message_type = message.get_type()
        if message_type == "BAD_DATA":
            self.bad_packets += 1
            return
        self.packets_in += 1
        self._call_raw_hooks(message.get_msgbuf(), "in")
        source = (message.get_srcSystem(), message.get_srcComponent())
        if source == (self.system_id, self.component_id):
            return
        if self.endpoint.scheme == "udpin" and (self._vehicle is None
                                                or source[0] == self._vehicle.system_id):
            learn_last_sender(self._conn)
        if self._vehicle is None:
            if message_type != "HEARTBEAT" or not is_vehicle_heartbeat(message, source, self.target_system):
                if message_type == "HEARTBEAT":
                    self._heartbeats_seen[source] = (message.type, message.autopilot)
                return
            self._vehicle = Vehicle(source[0], source[1], message.autopilot, message.type)
            _log.debug("vehicle %d/%d (MAV_AUTOPILOT %d, MAV_TYPE %d) on %s", source[0],
                       source[1], message.autopilot, message.type, self.endpoint)
            self._vehicle_found.set()
        vehicle = self._vehicle
        if source[0] != vehicle.system_id:
            return
        own_component = source[1] == vehicle.component_id
        if own_component:
            self._latest[message_type] = message
            if message_type == "HEARTBEAT":
                self._last_heartbeat_monotonic = time.monotonic()
        with self._lock:
            subs = tuple(self._subscriptions)
            callbacks = tuple(self._callbacks)
        for sub in subs:
            if own_component or sub.any_component:
                sub.offer(message)
        if own_component:
            for types, callback in callbacks:
                if message_type in types:
                    try:
                        callback(message)
                    except Exception as error:  # noqa: BLE001 (keep receiving)
                        self._note_callback_error(error)

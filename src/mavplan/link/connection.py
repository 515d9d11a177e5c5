"""A MAVLink connection: transport, GCS heartbeat, receive thread, signing, raw-bytes hook
(the tlog), and routing of every packet to the Vehicle of its system id.

Typical use::

    with Connection("udpin://0.0.0.0:14540") as connection:
        vehicle = connection.wait_vehicle(timeout_s=5.0)          # LinkError if none
        fleet = connection.wait_vehicles({1, 2, 3}, timeout_s=10.0)
        with vehicle.subscribe("COMMAND_ACK") as acks:            # subscribe before sending
            vehicle.send(vehicle.mav.command_long_encode(...))
            ack = acks.get(timeout_s=1.0)                         # LinkTimeout if none

A Vehicle is made on the first autopilot HEARTBEAT (component 1, a real autopilot and
vehicle type) of each system id (only of `target_system`, when one is given; at most
`max_vehicles`, the first heard). From then on
that system's packets reach only that Vehicle: its own component's feed its state
(`latest`, `heartbeat`), callbacks and subscriptions; other components of the system reach
the subscriptions that ask for any component. Packets from systems that are not vehicles
reach nobody, and on udpin only a vehicle's address is sent to. The raw hook sees every packet in both directions, as sent or received
(signature included).

Threads: one background thread receives, dispatches and sends the 1 Hz GCS heartbeat.
`send` may be called from any thread; callbacks run in the receive thread and must be quick.

Transport: by default the endpoint is opened with mavutil; `transport=` takes an open one of
the same shape instead (`mav`, `recv_msg`, `select`, `close`; link.memory_transport), and
`open_polled()` + `poll()` run it with no thread, for a lockstep simulation (campaign/).

Clock: `flight_clock` (link.clock; the wall clock by default) is what every wait on this
connection and its vehicles waits on (subscriptions, commands, the flight's steps). A
polled connection on a `LockstepClock` registers `poll` as the clock's advance hook, so a
wait anywhere receives what the simulated link delivers meanwhile.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Collection
from typing import Any

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.clock import WALL_CLOCK, FlightClock
from mavplan.link.endpoints import (DEFAULT_ENDPOINT, Endpoint, learn_last_sender, open_connection,
                                    parse_endpoint)
from mavplan.link.handover import wire_frame
from mavplan.link.signing import apply_signing
from mavplan.link.subscription import TransportLost, is_vehicle_heartbeat
from mavplan.link.vehicle import Vehicle

__all__ = ["Connection", "RawHook"]

_log = logging.getLogger(__name__)

RawHook = Callable[[bytes, str], None]
"""Called with (packet bytes, "in" | "out") for every packet; runs in the sending or
receiving thread, so it must not block (the tlog writer appends one record)."""


class Connection:
    """One ground-station link, to every vehicle on it. Use as a context manager or call
    close()."""

    def __init__(self, endpoint: str | Endpoint = DEFAULT_ENDPOINT, *, system_id: int = 255,
                 component_id: int = 190, target_system: int | None = None,
                 signing_key: bytes | None = None, allow_unsigned: bool = False,
                 heartbeat_rate_hz: float = 1.0, raw_hook: RawHook | None = None,
                 max_vehicles: int | None = None, transport: Any | None = None,
                 flight_clock: FlightClock = WALL_CLOCK) -> None:
        self.flight_clock = flight_clock
        self.endpoint = parse_endpoint(endpoint) if isinstance(endpoint, str) else endpoint
        # An already open transport in pymavlink's mavfile shape (`mav`, `recv_msg`, `select`,
        # `close`), used instead of opening `endpoint`: e.g. link.memory_transport.
        self._given_transport = transport
        self.system_id = system_id          # the ground station's own ids
        self.component_id = component_id
        self.target_system = target_system  # only this system is a vehicle, if given
        self.max_vehicles = max_vehicles    # systems heard after this many are not vehicles
        self.allow_unsigned = allow_unsigned
        self.heartbeat_period_s = 1.0 / heartbeat_rate_hz if heartbeat_rate_hz > 0 else 0.0
        self._signing_key = signing_key
        self._signing_link_id = 1
        self._raw_hooks: list[RawHook] = [raw_hook] if raw_hook else []
        self._hooks_lock = threading.Lock()
        self._send_lock = threading.Lock()      # the encoder's sequence and signing clock
        self._vehicles: dict[int, Vehicle] = {}
        self._vehicle_heard = threading.Condition()
        self._heartbeats_seen: dict[tuple[int, int], tuple[int, int]] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._conn: Any | None = None
        self._unpoll: Callable[[], None] | None = None
        self._next_heartbeat_s = -math.inf
        self.reconnect_interval_s = 1.0
        self.reconnects = 0
        self.link_down = False
        self.packets_in = 0
        self.packets_out = 0
        self.bad_packets = 0
        self.callback_errors = 0            # exceptions raised by hooks and callbacks
        self.last_callback_error = ""

    # ----------------------------------------------------------------- lifecycle
    def open(self) -> "Connection":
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
        if self._unpoll is not None:
            self._unpoll()
            self._unpoll = None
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

    def __enter__(self) -> "Connection":
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def open_polled(self) -> "Connection":
        """Open the transport without the receive thread: `poll()` does its work (a
        lockstep simulation, where nothing may run on the wall clock). On a clock that
        steps (link.clock.LockstepClock) `poll` runs after each of its steps."""
        if self._conn is None:
            self._conn = self._open_transport(initial_timestamp=None)
            self._unpoll = self.flight_clock.on_advance(self._poll_at)
        return self

    def poll(self) -> int:
        """Receive and dispatch every message the transport has now, and send the GCS
        heartbeat when it is due on the flight clock (after `open_polled`); returns how
        many messages."""
        return self._poll_at(self.flight_clock.now_s())

    def _poll_at(self, now_s: float) -> int:
        """`poll` at flight-clock time `now_s` (the lockstep clock's hook, given its time)."""
        conn = self._conn
        if conn is None:
            return 0
        if now_s >= self._next_heartbeat_s and self.heartbeat_period_s:
            self._next_heartbeat_s = max(self._next_heartbeat_s + self.heartbeat_period_s,
                                         now_s)
            self.send_heartbeat()
        receive, dispatch, count = conn.recv_msg, self._dispatch, 0
        while (message := receive()) is not None:
            dispatch(message)
            count += 1
        return count

    def _open_transport(self, initial_timestamp: int | None,
                        stream_timestamps: dict | None = None) -> Any:
        conn = (self._given_transport if self._given_transport is not None else
                open_connection(self.endpoint, self.system_id, self.component_id))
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
        """The pymavlink encoder: build messages with `connection.mav.<name>_encode(...)`."""
        if self._conn is None:
            raise LinkError(f"connection on {self.endpoint} is not open")
        return self._conn.mav

    def send(self, message: Any) -> None:
        """Send one message (thread-safe); the raw hook sees the packed bytes."""
        conn = self._conn
        if conn is None:
            raise LinkError(f"connection on {self.endpoint} is closed")
        with self._send_lock:
            try:
                conn.mav.send(message)
            except OSError as error:
                raise LinkError(f"send on {self.endpoint} failed: {error}") from error

    def _on_sent(self, message: Any) -> None:
        self.packets_out += 1
        self._call_raw_hooks(message, "out")

    def send_heartbeat(self) -> None:
        self.send(self.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                            0, 0, mavlink.MAV_STATE_ACTIVE))

    # ------------------------------------------------------------- raw hooks
    def add_raw_hook(self, hook: RawHook) -> None:
        with self._hooks_lock:
            self._raw_hooks.append(hook)

    def remove_raw_hook(self, hook: RawHook) -> None:
        with self._hooks_lock:
            if hook in self._raw_hooks:
                self._raw_hooks.remove(hook)

    def _call_raw_hooks(self, message: Any, direction: str) -> None:
        """Hand `message`'s wire bytes to every raw hook (fetched only when there is one;
        made then for a message an in-memory link handed over without its frame)."""
        if not self._raw_hooks:
            return
        try:
            packet = wire_frame(message)
        except Exception as error:  # noqa: BLE001 (as a failing recorder: never cut the link)
            self._note_callback_error(error)
            return
        for hook in tuple(self._raw_hooks):
            try:
                hook(bytes(packet), direction)
            except Exception as error:  # noqa: BLE001 (a failing recorder must not cut the link)
                self._note_callback_error(error)

    def _note_callback_error(self, error: Exception) -> None:
        self.callback_errors += 1
        self.last_callback_error = repr(error)

    # --------------------------------------------------------------- vehicles
    @property
    def vehicles(self) -> dict[int, Vehicle]:
        """The vehicles heard so far, by system id (a copy)."""
        with self._vehicle_heard:
            return dict(self._vehicles)

    def wait_vehicle(self, timeout_s: float = 5.0, system_id: int | None = None) -> Vehicle:
        """The vehicle of `system_id` (default: `target_system`, else the first heard),
        waiting for its HEARTBEAT up to `timeout_s`; LinkError otherwise."""
        wanted = system_id if system_id is not None else self.target_system
        found = self._wait(lambda: self._pick(wanted), timeout_s)
        if found is None:
            raise LinkError(self._nobody_heard(timeout_s, None if wanted is None else {wanted}))
        return found

    def wait_vehicles(self, system_ids: Collection[int], timeout_s: float = 10.0
                      ) -> dict[int, Vehicle]:
        """Every vehicle of `system_ids`, by system id, waiting up to `timeout_s` for all;
        LinkError naming those not heard otherwise."""
        wanted = set(system_ids)
        found = self._wait(lambda: wanted <= self._vehicles.keys() or None, timeout_s)
        if found is None:
            raise LinkError(self._nobody_heard(timeout_s, wanted - self._vehicles.keys()))
        return {system_id: self._vehicles[system_id] for system_id in sorted(wanted)}

    def _pick(self, system_id: int | None) -> Vehicle | None:
        if system_id is not None:
            return self._vehicles.get(system_id)
        return next(iter(self._vehicles.values()), None)

    def _wait(self, found: Callable[[], Any], timeout_s: float) -> Any:
        if self._conn is None:
            self.open()
        if self._thread is None:   # polled: the flight clock's waiting receives
            self.flight_clock.wait_for(lambda: found() is not None, timeout_s, poll_s=0.01)
            return found()
        deadline = time.monotonic() + timeout_s
        with self._vehicle_heard:
            while (result := found()) is None:
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._vehicle_heard.wait(left)
            return result

    def _nobody_heard(self, timeout_s: float, missing: set[int] | None) -> str:
        seen = ", ".join(f"{s}/{c} type {t} autopilot {a}"
                         for (s, c), (t, a) in sorted(self._heartbeats_seen.items()))
        hint = f" (heartbeats seen only from {seen})" if seen else ""
        which = "" if not missing else \
            " from system " + ", ".join(str(system_id) for system_id in sorted(missing))
        return f"no vehicle heartbeat{which} on {self.endpoint} within {timeout_s:g} s{hint}"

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
            # Give the interpreter lock away between messages: a thread waiting for it (the
            # setpoint streamer at its deadline) then runs now, not after the interpreter's
            # switch interval (5 ms, 25 ms of vehicle time at 5x), and nothing process-wide
            # (sys.setswitchinterval) has to change for a flight.
            time.sleep(0)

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
        if self._raw_hooks:
            self._call_raw_hooks(message, "in")
        system_id, component_id = message.get_srcSystem(), message.get_srcComponent()
        if system_id == self.system_id and component_id == self.component_id:
            return
        vehicle = self._vehicles.get(system_id)
        if vehicle is None:
            self._first_heard(message, message_type, (system_id, component_id))
            return
        if self.endpoint.scheme == "udpin":
            learn_last_sender(self._conn)
        vehicle.deliver(message, component_id, self._note_callback_error)

    def _first_heard(self, message: Any, message_type: str, source: tuple[int, int]) -> None:
        """A message of a system that is not a vehicle (yet): its vehicle is made on its
        first vehicle HEARTBEAT, which it is then delivered."""
        if message_type != "HEARTBEAT" or (self.max_vehicles is not None
                                            and len(self._vehicles) >= self.max_vehicles):
            return
        if not is_vehicle_heartbeat(message, source, self.target_system):
            self._heartbeats_seen[source] = (message.type, message.autopilot)
            return
        vehicle = self._add_vehicle(source, message)
        if self.endpoint.scheme == "udpin":
            learn_last_sender(self._conn)
        vehicle.autopilot.request_telemetry()   # once the reply address is known
        vehicle.deliver(message, source[1], self._note_callback_error)

    def _add_vehicle(self, source: tuple[int, int], heartbeat: Any) -> Vehicle:
        vehicle = Vehicle(self, source[0], source[1], heartbeat.autopilot, heartbeat.type)
        _log.debug("vehicle %d/%d (MAV_AUTOPILOT %d, MAV_TYPE %d) on %s", source[0], source[1],
                   heartbeat.autopilot, heartbeat.type, self.endpoint)
        with self._vehicle_heard:
            self._vehicles[source[0]] = vehicle
            self._vehicle_heard.notify_all()
        self._vehicle_added(vehicle)
        return vehicle

    def _vehicle_added(self, vehicle: Vehicle) -> None:
        """Called in the receive thread when a vehicle is first heard (after it is listed,
        before its first message is delivered); subclasses attach what waited for it."""

"""One vehicle heard on a Connection (MAVSDK's System): its identity, its own message
state and subscriptions, and everything that talks to it.

A `Vehicle` is made by the Connection on the first autopilot HEARTBEAT of a system id and
lives as long as the Connection. It holds:

    system_id, component_id          who it is (component 1, the autopilot)
    autopilot_type, vehicle_type     its HEARTBEAT's MAV_AUTOPILOT and MAV_TYPE
    autopilot                        the personality (px4.Px4 / ardupilot.ArduPilot), chosen
                                     once, from that HEARTBEAT
    commands                         its CommandSender (the autopilot's)
    mission                          its MissionClient
    get_param / set_param            its parameters
    clock, telemetry                 its VehicleClock, fed from its time stamps by a
                                     TelemetryWatch (new_clock() starts both afresh)
    flight_clock                     the connection's link.clock.FlightClock: what every
                                     wait about this vehicle waits on
    latest / heartbeat / subscribe   its telemetry and messages (only its own packets reach
    / on_message / wait_message      them: the Connection routes by system and component)

Sending goes through the Connection (`send`, `mav`), which is shared by every vehicle.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Iterable
from typing import Any

from mavplan.errors import LinkError
from mavplan.link.autopilot import Autopilot
from mavplan.link.mission_client import MissionClient
from mavplan.link.pacing import VehicleClock
from mavplan.link.params import get_param, set_param
from mavplan.link.personality import autopilot_class
from mavplan.link.subscription import MessageFilter, Subscription
from mavplan.link.telemetry_watch import TelemetryWatch

__all__ = ["Vehicle"]

_log = logging.getLogger(__name__)


class Vehicle:
    """A vehicle on a connection. Made by `Connection`; do not construct it yourself."""

    def __init__(self, connection: Any, system_id: int, component_id: int,
                 autopilot_type: int, vehicle_type: int) -> None:
        self.connection = connection
        self.system_id = system_id
        self.component_id = component_id
        self.autopilot_type = autopilot_type   # MAV_AUTOPILOT (3 ArduPilot, 12 PX4, 0 generic)
        self.vehicle_type = vehicle_type       # MAV_TYPE
        self._latest: dict[str, Any] = {}
        self._subscriptions: list[Subscription] = []
        self._callbacks: list[tuple[frozenset[str], Callable[[Any], None]]] = []
        # Who takes a message, by its type (made again whenever the lists above change, and
        # replaced whole, so delivery reads them without the lock): for the vehicle's own
        # component (subscriptions, callbacks), and for its system's other components (the
        # subscriptions that take any component's), each in registration order.
        self._routes: dict[str, tuple[tuple[Subscription, ...],
                                      tuple[Callable[[Any], None], ...]]] = {}
        self._other_component_routes: dict[str, tuple[Subscription, ...]] = {}
        self._lock = threading.RLock()
        self._last_heartbeat_monotonic: float | None = None
        self.autopilot: Autopilot = autopilot_class(autopilot_type)(self)
        self.commands = self.autopilot.commands
        self.mission = MissionClient(self)
        self.clock = VehicleClock()
        self.telemetry = TelemetryWatch(self, self.clock, now=self.flight_clock.now_s)

    def __repr__(self) -> str:
        return (f"Vehicle({self.system_id}/{self.component_id} {self.autopilot.name} "
                f"on {self.endpoint})")

    def as_vehicle(self) -> "Vehicle":
        return self

    # ------------------------------------------------------------ the connection
    @property
    def endpoint(self) -> Any:
        return self.connection.endpoint

    @property
    def flight_clock(self) -> Any:
        """The connection's link.clock.FlightClock (time and waiting)."""
        return self.connection.flight_clock

    @property
    def mav(self) -> Any:
        """The connection's encoder: `vehicle.mav.<name>_encode(...)`."""
        return self.connection.mav

    def send(self, message: Any) -> None:
        self.connection.send(message)

    @property
    def gcs_system_id(self) -> int:
        """The ground station's own system id (what replies to us are addressed to)."""
        return int(self.connection.system_id)

    @property
    def gcs_component_id(self) -> int:
        return int(self.connection.component_id)

    # ---------------------------------------------------------------- parameters
    def get_param(self, name: str, **kwargs: Any) -> float:
        return get_param(self, name, **kwargs)

    def set_param(self, name: str, value: float, **kwargs: Any) -> float:
        return set_param(self, name, value, **kwargs)

    # --------------------------------------------------------------------- clock
    def new_clock(self, refit_interval_s: float = 0.05) -> tuple[VehicleClock, TelemetryWatch]:
        """Start the vehicle clock and its telemetry watch afresh (a flight does, so a
        restart seen before it does not stay with the vehicle); the clock's fit is redone
        every `refit_interval_s` (flight-clock seconds) of stamps."""
        self.telemetry.close()
        self.clock = VehicleClock(refit_interval_s=refit_interval_s)
        self.telemetry = TelemetryWatch(self, self.clock, now=self.flight_clock.now_s)
        return self.clock, self.telemetry

    # ----------------------------------------------------------------- telemetry
    def latest(self, message_type: str) -> Any | None:
        """The newest message of this type from the vehicle component (None if none yet)."""
        return self._latest.get(message_type)

    @property
    def heartbeat(self) -> Any:
        message = self._latest.get("HEARTBEAT")
        if message is None:
            raise LinkError(f"no heartbeat from vehicle {self.system_id} on {self.endpoint}")
        return message

    def heartbeat_age_s(self) -> float:
        """Seconds since the vehicle's last HEARTBEAT (inf before the first)."""
        last = self._last_heartbeat_monotonic
        return float("inf") if last is None else self.flight_clock.now_s() - last

    # ------------------------------------------------------------- subscriptions
    def subscribe(self, *types: str, condition: MessageFilter | None = None,
                  any_component: bool = False) -> Subscription:
        """Queue this vehicle's future messages of these types (optionally filtered);
        `any_component` takes them from every component of its system."""
        sub = Subscription(self, frozenset(types), condition, any_component)
        self.adopt_subscription(sub)
        return sub

    def adopt_subscription(self, sub: Subscription) -> None:
        """Deliver to `sub` from now on (it becomes this vehicle's: a Session hands over
        the subscriptions made before the vehicle was heard)."""
        with self._lock:
            sub.hand_to(self)
            self._subscriptions.append(sub)
            self._reroute()

    def _remove_subscription(self, sub: Subscription) -> None:
        with self._lock:
            if sub in self._subscriptions:
                self._subscriptions.remove(sub)
                self._reroute()

    def on_message(self, types: Iterable[str],
                   callback: Callable[[Any], None]) -> Callable[[], None]:
        """Call `callback(msg)` in the receive thread; returns a function that unregisters."""
        entry = (frozenset(types), callback)
        with self._lock:
            self._callbacks.append(entry)
            self._reroute()

        return lambda: self._remove_callback(entry)

    def _remove_callback(self, entry: tuple[frozenset[str], Callable[[Any], None]]) -> None:
        with self._lock:
            if entry in self._callbacks:
                self._callbacks.remove(entry)
                self._reroute()

    def _reroute(self) -> None:
        """Make the delivery tables again from the subscriptions and callbacks (under the
        lock)."""
        subs: dict[str, list[Subscription]] = {}
        other_subs: dict[str, list[Subscription]] = {}
        callbacks: dict[str, list[Callable[[Any], None]]] = {}
        for sub in self._subscriptions:
            for message_type in sub.types:
                subs.setdefault(message_type, []).append(sub)
                if sub.any_component:
                    other_subs.setdefault(message_type, []).append(sub)
        for types, callback in self._callbacks:
            for message_type in types:
                callbacks.setdefault(message_type, []).append(callback)
        self._routes = {message_type: (tuple(subs.get(message_type, ())),
                                       tuple(callbacks.get(message_type, ())))
                        for message_type in subs.keys() | callbacks.keys()}
        self._other_component_routes = {message_type: tuple(found)
                                        for message_type, found in other_subs.items()}

    def wait_message(self, *types: str, timeout_s: float, condition: MessageFilter | None = None,
                     what: str | None = None) -> Any:
        """The next matching message; LinkTimeout after `timeout_s`."""
        with self.subscribe(*types, condition=condition) as sub:
            return sub.get(timeout_s, what)

    # ------------------------------------------------- delivery (receive thread)
    def deliver(self, message: Any, component_id: int,
                on_error: Callable[[Exception], None]) -> None:
        """Take one message of this system (called by the Connection's receive thread):
        its subscriptions first, then its callbacks, each in registration order."""
        message_type = message.get_type()
        if component_id == self.component_id:
            self._latest[message_type] = message
            if message_type == "HEARTBEAT":
                self._last_heartbeat_monotonic = self.flight_clock.now_s()
            route = self._routes.get(message_type)
            if route is None:
                return
            subs, callbacks = route
        else:
            subs = self._other_component_routes.get(message_type, ())
            callbacks = ()
        for sub in subs:
            sub.offer(message)
        for callback in callbacks:
            try:
                callback(message)
            except Exception as error:  # noqa: BLE001 (keep receiving)
                on_error(error)

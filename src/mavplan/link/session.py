"""Session: a Connection and its first Vehicle, for code that talks to one vehicle.

    with Session("udpin://0.0.0.0:14540") as session:
        vehicle = session.wait_vehicle(timeout_s=5.0)     # LinkError if none
        upload_source(session, path)                      # same as upload_source(vehicle, ...)

A Session is a `Connection` limited to one vehicle (the first autopilot heard, or
`target_system`): packets of other systems reach nothing. Its vehicle-level members
(`autopilot`, `latest`, `heartbeat`, `subscribe`, `on_message`, `wait_message`,
`heartbeat_age_s`) are that vehicle's, and every function that takes a Vehicle takes a
Session too (`as_vehicle`). Several vehicles: use `Connection` and its `Vehicle`s.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from typing import Any

from mavplan.errors import LinkError
from mavplan.link.connection import Connection, RawHook
from mavplan.link.endpoints import DEFAULT_ENDPOINT, Endpoint
from mavplan.link.subscription import (AUTOPILOT_COMPONENT_ID, LinkTimeout, MessageFilter,
                                       Subscription)
from mavplan.link.vehicle import Vehicle

__all__ = ["AUTOPILOT_COMPONENT_ID", "Connection", "LinkTimeout", "RawHook", "Session",
           "Subscription", "Vehicle"]


class Session(Connection):
    """A Connection to one vehicle. Use as a context manager or call close()."""

    def __init__(self, endpoint: str | Endpoint = DEFAULT_ENDPOINT, **kwargs: Any) -> None:
        super().__init__(endpoint, max_vehicles=1, **kwargs)
        # Subscriptions and callbacks made before the vehicle is heard wait here for it.
        self._early_lock = threading.Lock()
        self._early_subscriptions: list[Subscription] = []
        self._early_callbacks: list[tuple[frozenset[str], Callable[[Any], None]]] = []

    def _vehicle_added(self, vehicle: Vehicle) -> None:
        with self._early_lock:
            for sub in self._early_subscriptions:
                vehicle.adopt_subscription(sub)
            for types, callback in self._early_callbacks:
                vehicle.on_message(types, callback)
            self._early_subscriptions.clear()
            self._early_callbacks.clear()


    @property
    def vehicle(self) -> Vehicle:
        """The session's vehicle; LinkError before it is heard."""
        found = self._pick(self.target_system)
        if found is None:
            raise LinkError(f"no vehicle found yet on {self.endpoint}")
        return found

    def as_vehicle(self) -> Vehicle:
        return self.vehicle

    @property
    def autopilot(self) -> Any:
        """The vehicle's Autopilot (px4.Px4 or ardupilot.ArduPilot)."""
        return self.vehicle.autopilot

    def latest(self, message_type: str) -> Any | None:
        found = self._pick(self.target_system)
        return found.latest(message_type) if found is not None else None

    @property
    def heartbeat(self) -> Any:
        return self.vehicle.heartbeat

    def heartbeat_age_s(self) -> float:
        found = self._pick(self.target_system)
        return found.heartbeat_age_s() if found is not None else float("inf")

    def subscribe(self, *types: str, condition: MessageFilter | None = None,
                  any_component: bool = False) -> Subscription:
        """The vehicle's subscription; made before the vehicle is heard, it starts with the
        vehicle's first message."""
        with self._early_lock:
            found = self._pick(self.target_system)
            if found is None:
                sub = Subscription(self, frozenset(types), condition, any_component)
                self._early_subscriptions.append(sub)
                return sub
        return found.subscribe(*types, condition=condition, any_component=any_component)

    def _remove_subscription(self, sub: Subscription) -> None:
        with self._early_lock:
            if sub in self._early_subscriptions:
                self._early_subscriptions.remove(sub)

    def on_message(self, types: Iterable[str],
                   callback: Callable[[Any], None]) -> Callable[[], None]:
        """The vehicle's callback; registered before the vehicle is heard, it runs from the
        vehicle's first message."""
        with self._early_lock:
            found = self._pick(self.target_system)
            if found is None:
                entry = (frozenset(types), callback)
                self._early_callbacks.append(entry)

                def unregister() -> None:
                    with self._early_lock:
                        if entry in self._early_callbacks:
                            self._early_callbacks.remove(entry)
                            return
                    if (vehicle := self._pick(self.target_system)) is not None:
                        vehicle._remove_callback(entry)
                return unregister
        return found.on_message(types, callback)

    def wait_message(self, *types: str, timeout_s: float, condition: MessageFilter | None = None,
                     what: str | None = None) -> Any:
        return self.vehicle.wait_message(*types, timeout_s=timeout_s, condition=condition,
                                         what=what)

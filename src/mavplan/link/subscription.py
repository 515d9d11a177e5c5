"""What the Connection and its Vehicles share: which HEARTBEAT is a vehicle's, the timeout
error, message subscriptions, and `as_vehicle` (a Vehicle, or a Session's vehicle)."""

from __future__ import annotations

import queue
from collections.abc import Callable
from typing import Any

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink

MessageFilter = Callable[[Any], bool]

AUTOPILOT_COMPONENT_ID = mavlink.MAV_COMP_ID_AUTOPILOT1
# HEARTBEAT types that are never the vehicle itself.
_NOT_A_VEHICLE = {mavlink.MAV_TYPE_GCS, mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
                  mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_TYPE_ADSB, mavlink.MAV_TYPE_CAMERA}


def is_vehicle_heartbeat(message: Any, source: tuple[int, int],
                         target_system: int | None) -> bool:
    """A HEARTBEAT from an autopilot (component 1, a real autopilot and vehicle type),
    from `target_system` if one is required."""
    if target_system is not None and source[0] != target_system:
        return False
    return (source[1] == AUTOPILOT_COMPONENT_ID
            and message.autopilot != mavlink.MAV_AUTOPILOT_INVALID
            and message.type not in _NOT_A_VEHICLE)


class TransportLost(OSError):
    """The stream transport (TCP) was closed or reset by the peer."""


class LinkTimeout(LinkError):
    """A bounded wait ended with nothing received. Retry loops catch this one."""


MAX_QUEUED = 10_000   # messages a subscription holds before dropping its oldest


def as_vehicle(link: Any) -> Any:
    """The `link.vehicle.Vehicle` that `link` is: a Vehicle itself, or a Session's vehicle
    (LinkError before it is heard)."""
    return link.as_vehicle()


class Subscription:
    """A queue of one vehicle's messages of some types, filled by the receive thread."""

    def __init__(self, owner: Any, types: frozenset[str], condition: MessageFilter | None,
                 any_component: bool) -> None:
        self._owner = owner   # the Vehicle (its _remove_subscription)
        self.types = types
        self.condition = condition
        self.any_component = any_component
        self._queue: queue.Queue[Any] = queue.Queue(MAX_QUEUED)
        self.dropped = 0

    def offer(self, message: Any) -> None:
        if message.get_type() in self.types and (self.condition is None or self.condition(message)):
            # Bounded: a flood nobody reads drops its oldest messages, not the memory.
            while True:
                try:
                    self._queue.put_nowait(message)
                    return
                except queue.Full:
                    try:
                        self._queue.get_nowait()
                        self.dropped += 1
                    except queue.Empty:
                        pass

    def hand_to(self, owner: Any) -> None:
        """Belong to `owner` from now on (a Vehicle taking over a Session's early one)."""
        self._owner = owner

    def get(self, timeout_s: float, what: str | None = None) -> Any:
        """The next message; LinkTimeout naming `what` after `timeout_s` seconds (on the
        owner's flight clock, link.clock)."""
        try:
            return self._owner.flight_clock.take(self._queue, timeout_s)
        except queue.Empty:
            raise LinkTimeout(f"no {what or '/'.join(sorted(self.types))} from the vehicle "
                              f"within {timeout_s:g} s") from None

    def poll(self) -> Any | None:
        """The next queued message, or None if none is queued (never waits)."""
        try:
            return self._queue.get_nowait()
        except queue.Empty:
            return None

    def close(self) -> None:
        self._owner._remove_subscription(self)

    def __enter__(self) -> "Subscription":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

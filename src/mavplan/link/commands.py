"""The MAVLink command protocol: COMMAND_LONG / COMMAND_INT with COMMAND_ACK matching.

A command is re-sent when no ACK arrives within `timeout_s` (COMMAND_LONG increments
`confirmation` on each re-send, as the devguide suggests), up to `retries` times.
IN_PROGRESS stops the re-sending: the sender keeps waiting (re-arming
`in_progress_timeout_s` on each progress ACK) and reports progress through a callback.
Any final result other than ACCEPTED raises CommandError naming command and result.
The whole command is bounded too (a vehicle could report IN_PROGRESS for ever): at most
MAX_PROGRESS_ACKS progress reports, and `max_in_progress_s` seconds beyond twice the
time all sends may take (so a silent vehicle still ends by its retries). Times are on the
vehicle's flight clock (link.clock: the wall clock, or a lockstep simulation's).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.budget import WorkBudget
from mavplan.link.subscription import LinkTimeout, as_vehicle

MAX_PROGRESS_ACKS = 1000
MAX_IN_PROGRESS_S = 120.0

ProgressCallback = Callable[[int], None]
"""Called with the ACK's `progress` (0-100, or 255 when the vehicle does not say)."""

_RESULT_TEXT = {
    mavlink.MAV_RESULT_ACCEPTED: "accepted",
    mavlink.MAV_RESULT_TEMPORARILY_REJECTED: "temporarily rejected (try again later)",
    mavlink.MAV_RESULT_DENIED: "denied",
    mavlink.MAV_RESULT_UNSUPPORTED: "unsupported by the vehicle",
    mavlink.MAV_RESULT_FAILED: "failed",
    mavlink.MAV_RESULT_IN_PROGRESS: "in progress",
    6: "cancelled",  # MAV_RESULT_CANCELLED (not in every dialect)
}


def command_name(command: int) -> str:
    """'MAV_CMD_COMPONENT_ARM_DISARM' for 400; 'command 12345' if unknown."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name if entry is not None else f"command {command}"


def result_name(result: int) -> str:
    entry = mavlink.enums["MAV_RESULT"].get(result)
    return entry.name if entry is not None else f"result {result}"


class CommandError(LinkError):
    """The vehicle answered a command with a result other than ACCEPTED."""

    def __init__(self, command: int, result: int, result_param2: int = 0) -> None:
        self.command = command
        self.result = result
        self.result_param2 = result_param2
        text = _RESULT_TEXT.get(result, result_name(result))
        super().__init__(f"{command_name(command)}: {text} ({result_name(result)})")


@dataclass(frozen=True)
class CommandAck:
    """The final ACK of an accepted command and how many times it was sent."""

    command: int
    result: int
    progress: int
    result_param2: int
    sends: int


class CommandSender:
    """Sends commands to a vehicle (component 1 unless told otherwise); `vehicle` is a
    link.vehicle.Vehicle (or a Session, meaning its vehicle).

    Defaults: 1.0 s per try and 3 retries (4 sends), 3 s per IN_PROGRESS update.
    Parameters given as None are "unset": NaN for PX4, 0 for ArduPilot (its convention).
    `may_send()`, if given, is called before every send and re-send and aborts the command
    by raising (`mavplan fly` uses it so no command goes out once its stream has ended).
    """

    def __init__(self, vehicle: Any, *, timeout_s: float = 1.0, retries: int = 3,
                 in_progress_timeout_s: float = 3.0, max_in_progress_s: float = MAX_IN_PROGRESS_S,
                 may_send: Callable[[], None] | None = None) -> None:
        self.vehicle = as_vehicle(vehicle)
        self.max_in_progress_s = max_in_progress_s
        self.may_send = may_send
        self.timeout_s = timeout_s
        self.retries = retries
        self.in_progress_timeout_s = in_progress_timeout_s
        self._busy: dict[int, threading.Lock] = {}
        self._busy_lock = threading.Lock()

    def long(self, command: int, params: Sequence[float | None] = (), *,
             target_component: int | None = None, timeout_s: float | None = None,
             retries: int | None = None, progress: ProgressCallback | None = None) -> CommandAck:
        """Send COMMAND_LONG with up to 7 params; return the ACCEPTED ack or raise."""
        values = self._params(params, 7)
        vehicle = self.vehicle
        component = vehicle.component_id if target_component is None else target_component

        def encode(confirmation: int) -> Any:
            return vehicle.mav.command_long_encode(vehicle.system_id, component, command,
                                                        min(confirmation, 255), *values)
        return self._run(command, component, encode, timeout_s, retries, progress)

    def int_(self, command: int, *, frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
             params: Sequence[float | None] = (), x: int = 0, y: int = 0, z: float = 0.0,
             current: int = 0, autocontinue: int = 0, target_component: int | None = None,
             timeout_s: float | None = None, retries: int | None = None,
             progress: ProgressCallback | None = None) -> CommandAck:
        """Send COMMAND_INT (params 1-4; x/y int32 deg·1e7 or m·1e4; z float)."""
        values = self._params(params, 4)
        vehicle = self.vehicle
        component = vehicle.component_id if target_component is None else target_component

        def encode(_confirmation: int) -> Any:
            return vehicle.mav.command_int_encode(vehicle.system_id, component, frame, command,
                                                       current, autocontinue, *values, x, y, z)
        return self._run(command, component, encode, timeout_s, retries, progress)

    # ----------------------------------------------------------------------
    def _params(self, params: Sequence[float | None], count: int) -> list[float]:
        if len(params) > count:
            raise ValueError(f"at most {count} params, got {len(params)}")
        unset = self._unset_value()
        padded = list(params) + [None] * (count - len(params))
        return [unset if value is None else float(value) for value in padded]

    def _unset_value(self) -> float:
        autopilot = getattr(self.vehicle, "autopilot", None)   # None while it is being made
        return float(autopilot.unset_param_value) if autopilot is not None else math.nan

    def _send(self, message: Any) -> None:
        if self.may_send is not None:
            self.may_send()
        self.vehicle.send(message)

    def _lock_for(self, command: int) -> threading.Lock:
        with self._busy_lock:
            return self._busy.setdefault(command, threading.Lock())

    def _run(self, command: int, component: int, encode: Callable[[int], Any],
             timeout_s: float | None, retries: int | None,
             progress: ProgressCallback | None) -> CommandAck:
        timeout = self.timeout_s if timeout_s is None else timeout_s
        budget = self.retries if retries is None else retries
        vehicle = self.vehicle

        def matches(ack: Any) -> bool:
            return (ack.command == command
                    and (component == 0 or ack.get_srcComponent() == component)
                    and ack.target_system in (0, vehicle.gcs_system_id)
                    and ack.target_component in (0, vehicle.gcs_component_id))

        name = command_name(command)
        # One command of a given id in flight at a time: their ACKs are indistinguishable.
        with self._lock_for(command), vehicle.subscribe("COMMAND_ACK", condition=matches,
                                                        any_component=True) as acks:
            total = WorkBudget(name, max_sends=budget + 1,
                               max_messages=budget + 1 + MAX_PROGRESS_ACKS,
                               deadline_s=2.0 * timeout * (budget + 1) + 1.0
                               + self.max_in_progress_s,
                               endpoint=vehicle.endpoint, clock=vehicle.flight_clock.now_s)
            sends = 1
            self._send(encode(0))
            wait_s, in_progress = timeout, False
            while True:
                try:
                    ack = acks.get(total.wait_s(wait_s))
                except LinkTimeout:
                    total.remaining_s()   # the wait was cut short by the total bound
                    if in_progress:
                        raise LinkError(f"{name}: vehicle reported IN_PROGRESS, then nothing for "
                                        f"{wait_s:g} s") from None
                    if sends > budget:
                        raise LinkError(f"{name}: no COMMAND_ACK from {vehicle.system_id}/"
                                        f"{component} after {sends} sends, {timeout:g} s each "
                                        f"(on {vehicle.endpoint})") from None
                    self._send(encode(sends))
                    sends += 1
                    continue
                total.message()
                if ack.result == mavlink.MAV_RESULT_IN_PROGRESS:
                    in_progress, wait_s = True, self.in_progress_timeout_s
                    if progress is not None:
                        progress(int(ack.progress))
                    continue
                if ack.result != mavlink.MAV_RESULT_ACCEPTED:
                    raise CommandError(command, ack.result, int(getattr(ack, "result_param2", 0)))
                return CommandAck(command, ack.result, int(getattr(ack, "progress", 0)),
                                  int(getattr(ack, "result_param2", 0)), sends)

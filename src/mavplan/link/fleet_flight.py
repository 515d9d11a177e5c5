"""Fly a compiled fleet (`mavplan fly FLEET.mavplan.json`) over one connection.

Sequence (`fly_fleet`): find every vehicle of the fleet on the connection; run every
vehicle's preflight (health, home, limits, setpoint timeout, plan origin) before arming
any, so a vehicle that should not fly stops the fleet while all are on the ground; take
each off; put each in its setpoint-following mode and wait until all rest at their plans'
starts; pick one common moment and start every plan at it, each vehicle's own clock mapped
to that moment plus the vehicle's scheduled start (the certified schedule, fleet seconds);
stream to all at their plans' rates (one streamer thread each); end each as its mission
says once its plan is flown; then, after LAND or RTL, wait until all have landed.

The plans are flown at their compiled timing (no re-timing to one vehicle's limits: that
would move it off the certified schedule; a plan faster than a vehicle's limits is warned
about).

Safety, the hold-the-others rule: when any vehicle fails once airborne (link lost, restart,
refused command, its failsafe took charge, Ctrl-C, a fault of the ground station), that
vehicle ends as a single flight would (fly_ending), and every other airborne vehicle stops
its stream and is commanded to hold, at once: none keeps flying a schedule whose
separation assumed the lost one was on its track, and none flies blind. Vehicles not yet
airborne are not armed.

One tlog records the connection (every vehicle); the summary is per vehicle.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from mavplan.errors import InputError, LinkError
from mavplan.link.fly import Flight, FlightPhase, FlyOptions
from mavplan.link.flight_summary import FlightSummary
from mavplan.link.flyable import check_flyable
from mavplan.link.landing import wait_landed
from mavplan.mission.model import EndAction
from mavplan.tlog import TlogWriter

__all__ = ["FleetFlightSummary", "fly_fleet"]

POLL_S = 0.02   # wall: how often the fleet loop looks at every stream


@dataclass(frozen=True)
class FleetFlightSummary:
    """Every vehicle's FlightSummary (by system id), the common start moment and the tlog."""

    flights: dict[int, FlightSummary]
    start_wall_s: float           # time.monotonic() of the common start moment (nan if none)
    tlog_path: str | None

    @property
    def completed(self) -> bool:
        return all(summary.completed for summary in self.flights.values())

    @property
    def outcome(self) -> str:
        if self.completed:
            return "completed"
        if any(summary.outcome == "interrupted" for summary in self.flights.values()):
            return "interrupted"
        return "aborted"

    @property
    def headline(self) -> str:
        if self.completed:
            return f"completed: {len(self.flights)} vehicles flew their plans"
        failed = [f"vehicle {system_id} {summary.headline}"
                  for system_id, summary in self.flights.items() if not summary.completed]
        return f"{self.outcome}: " + "; ".join(failed)

    def lines(self) -> list[str]:
        out = [f"fleet: {self.headline}"]
        for system_id, summary in self.flights.items():
            out.append(f"vehicle {system_id}:")
            out.extend("  " + line for line in summary.lines())
        return out

    def to_json(self) -> str:
        flights = {str(system_id): json.loads(summary.to_json())
                   for system_id, summary in self.flights.items()}
        return json.dumps({"outcome": self.outcome, "tlog_path": self.tlog_path,
                           "vehicles": flights}, allow_nan=False, default=_no_nan)


def _no_nan(value: object) -> object:
    raise TypeError(f"not JSON: {value!r}")


class _FleetStop(Exception):
    """One vehicle failed: (its flight, the error)."""

    def __init__(self, flight: Flight, error: BaseException) -> None:
        super().__init__(str(error))
        self.flight, self.error = flight, error


def fly_fleet(connection: Any, fleet: Any, options: FlyOptions = FlyOptions(),
              events: Callable[[str], None] | None = None) -> FleetFlightSummary:
    """Fly `fleet` (mavplan.fleet.compile.FleetPlan) over `connection` (an open
    link.connection.Connection). `options` apply to every vehicle (its `tlog_path` is the
    connection's one tlog; `progress` is not used). Raises InputError for a plan figure out
    of range and LinkError for a vehicle not found or not fit to fly, before anything is
    armed; from the first take-off on, nothing escapes and the summary says how each
    vehicle ended."""
    for vehicle in fleet.vehicles:
        check_flyable(vehicle.plan, f"vehicle {vehicle.system_id}")
    say = events or (lambda _text: None)
    writer = _open_tlog(options.tlog_path)
    errors = [0]

    def record(packet: bytes, direction: str) -> None:
        try:
            writer.write(packet, outgoing=direction == "out")   # type: ignore[union-attr]
        except (OSError, ValueError):   # never let logging stop the receive thread
            errors[0] += 1
    if writer:
        connection.add_raw_hook(record)
    found = False
    try:
        ids = [vehicle.system_id for vehicle in fleet.vehicles]
        say(f"waiting for vehicles {', '.join(map(str, ids))}")
        vehicles = connection.wait_vehicles(ids, options.connect_timeout_s)
        found = True
        flight_options = replace(options, tlog_path=None, progress=None, retime=False,
                                 wait_landed=False)
        flights = {v.system_id: Flight(vehicles[v.system_id], v.plan,
                                       replace(flight_options, events=_prefixed(say, v.system_id)))
                   for v in fleet.vehicles}
        starts_s = {v.system_id: float(v.start_s) for v in fleet.vehicles}
        start_wall_s = _fly(flights, starts_s, options, say)
        summaries = {}
        for system_id, flight in flights.items():
            flight.tlog_path = str(writer.path) if writer else None
            summaries[system_id] = flight.summary()
        return FleetFlightSummary(summaries, start_wall_s,
                                  str(writer.path) if writer else None)
    finally:
        if writer:
            connection.remove_raw_hook(record)
            writer.close()
            if not found:
                writer.path.unlink(missing_ok=True)


def _open_tlog(path: Path | None) -> TlogWriter | None:
    if path is None:
        return None
    try:
        return TlogWriter(path)
    except OSError as error:
        raise InputError(path, f"cannot create the tlog: {error.strerror or error}") from None


def _prefixed(say: Callable[[str], None], system_id: int) -> Callable[[str], None]:
    return lambda text: say(f"vehicle {system_id}: {text}")


def _fly(flights: dict[int, Flight], starts_s: dict[int, float], options: FlyOptions,
         say: Callable[[str], None]) -> float:
    """The fleet's sequence; returns the common start moment (wall, nan if not reached).
    Before any take-off an error propagates (nothing armed); after, it ends in the
    hold-the-others rule."""
    for system_id, flight in flights.items():   # every check before any arming
        try:
            flight.connect()
            flight.preflight()
        except (Exception, KeyboardInterrupt) as error:   # nothing armed: stop, say why
            for other in flights.values():
                other.close()
            if isinstance(error, LinkError):
                raise LinkError(f"vehicle {system_id}: {error}") from None
            raise
    start_wall_s = math.nan
    try:
        try:
            for flight in flights.values():
                _step(flight, flight.take_off)
            for flight in flights.values():
                _step(flight, lambda f=flight: f.switch_mode(wait_for_start=False)
                      or _raise_failsafe(f))
            _wait_all_at_start(flights, options)
            start_wall_s = time.monotonic() + options.settle_s / _slowest_rate(flights)
            for system_id, flight in flights.items():
                # Each vehicle's clock maps the common moment to its own time.
                at_vehicle_s = flight.clock.vehicle_s(start_wall_s) + starts_s[system_id]
                flight.start_plan(at_vehicle_s)
            say("all plans started at one moment")
            _stream_all(flights)
            _land_all(flights, options)
        except KeyboardInterrupt as error:
            raise _FleetStop(next(iter(flights.values())), error) from None
    except _FleetStop as stop:
        _hold_the_others(flights, stop, say)
    finally:
        for flight in flights.values():
            flight.close()
    return start_wall_s


def _step(flight: Flight, action: Callable[[], Any]) -> Any:
    try:
        return action()
    except (Exception, KeyboardInterrupt) as error:
        raise _FleetStop(flight, error) from None


def _raise_failsafe(flight: Flight) -> bool:
    raise LinkError(flight.message)


def _slowest_rate(flights: dict[int, Flight]) -> float:
    return max(min(flight.clock.rate for flight in flights.values()), 1e-3)


def _wait_all_at_start(flights: dict[int, Flight], options: FlyOptions) -> None:
    """Until every vehicle rests at its plan's start, watching every stream."""
    deadline = time.monotonic() + options.takeoff_timeout_s / _slowest_rate(flights) + 5.0
    while True:
        waiting = [system_id for system_id, flight in flights.items()
                   if not _step(flight, lambda f=flight: _checked(f) and f.at_start())]
        if not waiting:
            return
        if time.monotonic() > deadline:
            flight = flights[waiting[0]]
            raise _FleetStop(flight, LinkError(
                f"the vehicle did not reach the plan's start within "
                f"{options.takeoff_timeout_s:g} s"))
        time.sleep(POLL_S)


def _checked(flight: Flight) -> bool:
    if not flight.check():
        raise LinkError(flight.message)   # its failsafe took charge: the others hold
    return True


def _stream_all(flights: dict[int, Flight]) -> None:
    """Watch every stream until every plan is flown, ending each once its own is."""
    streaming = dict(flights)
    while streaming:
        for system_id, flight in list(streaming.items()):
            def look(f: Flight = flight) -> bool:
                _checked(f)
                if f._now_vehicle_s() < f.plan_end_vehicle_s:
                    return False
                f.end()
                return True
            if _step(flight, look):
                del streaming[system_id]
        time.sleep(POLL_S)


def _land_all(flights: dict[int, Flight], options: FlyOptions) -> None:
    """After LAND or RTL, wait (bounded, each) until every such vehicle landed and
    disarmed, so the tlog holds the whole flight."""
    if not options.wait_landed:
        return
    for flight in flights.values():
        if EndAction(flight.plan.end_action) in (EndAction.LAND, EndAction.RTL):
            flight.message += "; " + _step(flight, lambda f=flight: wait_landed(
                f.vehicle, f.autopilot, f.clock, f.watch,
                timeout_vehicle_s=options.landed_timeout_s,
                link_timeout_s=options.link_timeout_s))


def _hold_the_others(flights: dict[int, Flight], stop: _FleetStop,
                     say: Callable[[str], None]) -> None:
    failed = stop.flight
    if failed.airborne:
        failed.fail(stop.error)
    else:
        failed.outcome, failed.message = "aborted", f"{type(stop.error).__name__}: {stop.error}"
    failed_id = failed.vehicle.system_id
    say(f"vehicle {failed_id} {failed.outcome}: holding the others")
    interrupted = isinstance(stop.error, KeyboardInterrupt)
    for flight in flights.values():
        if flight is failed or flight.phase is FlightPhase.DONE:
            continue
        reason = "interrupted by the user" if interrupted else \
            f"vehicle {failed_id} {failed.outcome}"
        if flight.airborne:
            flight.hold(reason, outcome="interrupted" if interrupted else "held")
        else:
            flight.outcome, flight.message = "not flown", f"{reason}: not armed"

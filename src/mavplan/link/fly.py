"""Fly a compiled plan by streaming SET_POSITION_TARGET_LOCAL_NED on the vehicle's clock.

Sequence (`fly_plan`): check the plan's own figures (flyable.py, before connecting); wait
for the vehicle and its telemetry; refuse to start if it is unhealthy, away from the plan's
home or already flying a mission (unless forced); read its limits and re-time the plan to
fit them (preflight.fit_to_vehicle: same path, slower); find where the plan's home lies in
the vehicle's local frame; build the setpoint source and streamer; take off to the plan's
first altitude (per-autopilot sequence in px4.py / ardupilot.py); stream the start point
for the lead-in, switch to the setpoint-following mode (PX4 OFFBOARD, ArduPilot GUIDED),
wait until the vehicle rests at the plan's start, fly the plan, then end as the mission
says (hold, land, RTL) and stop streaming; after LAND or RTL, wait (bounded, landing.py)
until the vehicle has landed and disarmed, so the tlog holds the whole flight.

The sequence is a `Flight`, a state machine through FlightPhase (preflight, take-off,
mode switch, streaming, ending, done) whose steps can also be driven one by one (a fleet
flies several in lockstep, fleet_flight.py).

Safety: from the take-off command on, every exception ends in one place,
`Flight.end_after_failure` (fly_ending.FlightEnding), which stops the stream and, unless the vehicle's failsafe
is in charge, commands hold (land if hold fails); the flight then returns its summary.
Ctrl-C, a refused command and any fault of the ground station itself command hold. A lost
link (telemetry silent past the vehicle's own setpoint timeout, see streamer.py) and a
restart command nothing: the vehicle's failsafe has acted or is about to, and the ground
station, having been blind, does not override it. A mode change the ground station did not
ask for stops the stream too. The streamer never outlives its source, so a dead ground
station also leaves the vehicle's offboard-loss failsafe in charge.

Time: every wait of the sequence is on the link's flight clock (`connection.flight_clock`,
link.clock): the wall clock for `mavplan fly`, or a lockstep simulation's for a campaign
run, whose waits advance the in-process simulator and the simulated link. The same steps
fly both.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

from mavplan.errors import InputError, LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.autopilot import Autopilot, FlightMode
from mavplan.link.clock import FlightClock
from mavplan.link.commands import CommandSender
from mavplan.link.fly_ending import FlightEnding
from mavplan.link.flight_summary import (FlightProgress, FlightRecorder, FlightSummary,
                                         no_track_figures, track_figures)
from mavplan.link.flyable import check_flyable
from mavplan.link.landing import wait_landed
from mavplan.link.pacing import VehicleClock
from mavplan.link.plan_source import PlanSource
from mavplan.link.preflight import (DEFAULT_SETPOINT_TIMEOUT_S, PreflightError,
                                    check_stream_timing, check_vehicle, fit_to_vehicle,
                                    plan_origin_ned, setpoint_timeout_s, wait_telemetry)
from mavplan.link.streamer import LinkLostError, SetpointStreamer
from mavplan.link.timesync import RoundTripMeter
from mavplan.mission.model import EndAction
from mavplan.tlog import TlogWriter

__all__ = ["Flight", "FlightPhase", "FlightProgress", "FlyOptions", "PreflightError", "fly_plan"]


@dataclass(frozen=True)
class FlyOptions:
    """How to fly. Times are vehicle-clock seconds unless they say wall."""

    mode: str = "reference"             # or "guidance"
    force: bool = False                 # skip the health / range / busy checks
    retime: bool = True                 # slow the plan down to the vehicle's limits
    # Wall seconds, from when the vehicle fell silent, to wait for it to be heard again (to
    # tell a lost link from a reboot in the report); also the take-off's silence limit.
    link_timeout_s: float = 3.0
    # How long the vehicle follows a stream that stopped (its COM_OF_LOSS_T / GUID_TIMEOUT);
    # None: read it from the vehicle. Silence this long ends the stream for good.
    setpoint_timeout_s: float | None = None
    latency_lead: bool = True           # compute setpoints ahead by the measured link delay
    connect_timeout_s: float = 10.0     # wall seconds to find the vehicle and its telemetry
    home_range_m: float = 10.0          # max distance between vehicle and plan home
    lead_in_s: float = 1.0              # setpoints streamed before switching mode
    settle_s: float = 0.5               # hold the start after the switch
    end_settle_s: float = 1.0           # hold the last point before the end action
    takeoff_timeout_s: float = 60.0
    takeoff_tolerance_m: float = 0.3
    replan_threshold_m: float = 0.5     # guidance mode
    time_to_go: str = "schedule"        # guidance mode: or "range" (eq 32)
    tlog_path: Path | None = None
    # After a plan that ends in LAND or RTL, keep going (and recording) until the vehicle
    # has landed and disarmed; at most `landed_timeout_s` vehicle seconds (None: the way
    # home and down at slow speeds plus 30 s, see landing.py).
    wait_landed: bool = True
    landed_timeout_s: float | None = None
    progress: Callable[[FlightProgress], None] | None = None
    progress_interval_s: float = 0.25   # wall
    events: Callable[[str], None] | None = None
    # Wall seconds between refits of the vehicle-clock estimate (pacing.VehicleClock); a
    # simulation whose clock rate is exactly 1 can afford fewer.
    clock_refit_interval_s: float = 0.05
    # After a failure that leaves the vehicle's failsafe in charge (link lost, a failsafe),
    # keep listening (and recording) up to this many wall seconds until it has disarmed,
    # so the track and the failsafes say what it did. 0: stop at once.
    watch_after_failure_s: float = 0.0


def fly_plan(link: Any, plan: Any, options: FlyOptions = FlyOptions()) -> FlightSummary:
    """Fly `plan` (mavplan.plan.Plan) on a vehicle and return the summary. `link` is the
    link.vehicle.Vehicle, or a Session / Connection whose vehicle is waited for (up to
    `options.connect_timeout_s`).

    Raises InputError for a plan figure out of range (before connecting), LinkError
    (PreflightError, no vehicle, command refused) before take-off; from the take-off
    command on, nothing escapes: problems end the flight safely and the summary says how
    (outcome "interrupted", "link lost", "vehicle restarted", "failsafe" or "aborted").
    """
    check_flyable(plan)
    return Flight(link, plan, options).run()


class FlightPhase(str, Enum):
    """Where a Flight is; each step moves it on (a failure moves it to ENDING)."""

    PREFLIGHT = "preflight"      # vehicle found, checked, plan fitted, streamer built
    TAKEOFF = "take-off"         # armed and climbing to the plan's first altitude
    MODE_SWITCH = "mode switch"  # streaming the start, offboard, going to the start
    STREAMING = "streaming"      # flying the plan from its start moment
    ENDING = "ending"            # the end action, or the safe stop after a failure
    DONE = "done"                # stopped; `summary()` says how


class Flight(FlightEnding):
    """One vehicle flying one plan. `run()` does it all and returns the summary; a fleet
    drives the steps itself: `connect`, `preflight`, `take_off`, `switch_mode`,
    `start_plan(at_vehicle_s)`, `check()` while streaming, `end`, and on any failure
    after take-off `fail(error)` (explain, safe stop); `close()` then `summary()`.

    `link`: the link.vehicle.Vehicle, or a Session / Connection whose vehicle is waited for;
    every wait is on its connection's flight clock (`flight_clock`, link.clock).
    """

    def __init__(self, link: Any, plan: Any, options: FlyOptions) -> None:
        self.link, self.plan, self.options = link, plan, options
        self.flight_clock: FlightClock = link.flight_clock
        self.phase = FlightPhase.PREFLIGHT
        self.clock = VehicleClock()
        self.source: PlanSource | None = None
        self.streamer: SetpointStreamer | None = None
        self.origin = (0.0, 0.0, 0.0)
        self.outcome, self.message = "completed", "plan flown"
        self.airborne = False   # from the take-off command on, trouble ends in a summary
        self.setpoint_timeout_s = DEFAULT_SETPOINT_TIMEOUT_S   # vehicle s, read before take-off
        self.meter: RoundTripMeter | None = None
        self.retime_factor, self.retime_note = 1.0, ""
        self.wall_start_s = self.flight_clock.now_s()
        self.tlog_errors = 0
        self.tlog_path: str | None = None
        self.recorder: FlightRecorder | None = None

    # ------------------------------------------------------------------ top level
    def run(self) -> FlightSummary:
        writer = None
        if self.options.tlog_path is not None:
            try:
                writer = TlogWriter(self.options.tlog_path)
            except OSError as error:
                raise InputError(self.options.tlog_path, f"cannot create the tlog: "
                                 f"{error.strerror or error}") from None
        self.tlog_errors = 0

        def record(packet: bytes, direction: str) -> None:
            try:
                writer.write(packet, outgoing=direction == "out")   # type: ignore[union-attr]
            except (OSError, ValueError):   # never let logging stop the receive thread
                self.tlog_errors += 1
        hook = record if writer else None
        connection = self.link.connection if hasattr(self.link, "connection") else self.link
        if hook:
            connection.add_raw_hook(hook)
        found = False
        try:
            self.connect()
            found = True
            try:
                try:
                    self._fly()
                except (Exception, KeyboardInterrupt) as error:
                    if not self.airborne:
                        raise   # nothing flown yet: a plain error for the caller
                    self.fail(error)
                self._watch_after_failure()
            finally:
                self.close()
            self.tlog_path = str(writer.path) if writer else None
            return self.summary()
        finally:
            if hook:
                connection.remove_raw_hook(hook)
            if writer:
                writer.close()
                if not found:   # only our own heartbeats: no log of a flight that never was
                    writer.path.unlink(missing_ok=True)

    def _event(self, text: str) -> None:
        if self.options.events:
            self.options.events(text)

    # ------------------------------------------------------------------ the steps
    def connect(self) -> None:
        """Find the vehicle (waiting up to `connect_timeout_s` when given a connection) and
        start watching its clock and telemetry."""
        self.vehicle = (self.link.wait_vehicle(self.options.connect_timeout_s)
                        if hasattr(self.link, "wait_vehicle") else self.link)
        self.autopilot: Autopilot = self.vehicle.autopilot
        self.clock, self.watch = self.vehicle.new_clock(self.options.clock_refit_interval_s)
        self.recorder = FlightRecorder(
            self.vehicle, lambda hb: self.autopilot.decode_mode(hb.base_mode, hb.custom_mode),
            self.autopilot.mode_name)

    def fail(self, error: BaseException) -> None:
        """The one place every failure after take-off ends: stopped safely, reported."""
        self.phase = FlightPhase.ENDING
        self.outcome, self.message = self.end_after_failure(error)
        self.phase = FlightPhase.DONE

    def _watch_after_failure(self) -> None:
        """With `watch_after_failure_s`, after a failure that left the vehicle's failsafe in
        charge: listen until it has disarmed (bounded), so the record shows what it did."""
        if self.options.watch_after_failure_s <= 0 or self.outcome not in ("link lost",
                                                                          "failsafe"):
            return
        try:
            self.flight_clock.wait_for(lambda: not self.autopilot.is_armed(),
                                       self.options.watch_after_failure_s, poll_s=0.05)
        except LinkError:   # whatever the link does now, the flight is over
            pass

    def hold(self, reason: str, outcome: str = "held") -> None:
        """Stop streaming and command hold for a reason outside this flight (a fleet's
        other vehicle failed): the summary's outcome is `outcome`, its message the reason
        and what was done."""
        self.phase = FlightPhase.ENDING
        self.outcome = outcome
        self.message = f"{reason}; {self.safe_stop(try_s=0.5)}"
        self.phase = FlightPhase.DONE

    def close(self) -> None:
        """Stop the stream and everything the flight started (safe to call twice)."""
        if self.streamer is not None:
            self.streamer.stop()
        if self.recorder is not None:
            self.recorder.close()
        if self.meter is not None:
            self.meter.stop()
        self.phase = FlightPhase.DONE

    def _fly(self) -> None:
        self.preflight()
        self.take_off()
        if not self.switch_mode():
            return
        self.start_plan()
        self._monitor(until_vehicle_s=self.plan_end_vehicle_s, phase="flying")
        if self.outcome == "completed":
            self.end()

    def preflight(self) -> None:
        """Everything before take-off (see `_prepare`); the streamer is built, not started."""
        self.phase = FlightPhase.PREFLIGHT
        self._streamer_built = self._prepare()

    def take_off(self) -> None:
        """Arm and climb to the plan's first altitude (nothing when already airborne)."""
        self.phase = FlightPhase.TAKEOFF
        self._takeoff()

    def switch_mode(self, wait_for_start: bool = True) -> bool:
        """Stream the start point for the lead-in, switch to the setpoint-following mode and
        (with `wait_for_start`) fly to the plan's start; False when the vehicle took charge
        (the outcome says how). Without the wait, `at_start()` tells when it is there."""
        self.phase = FlightPhase.MODE_SWITCH
        self.streamer = self._streamer_built.start()
        plan = self.plan
        # Mode commands sent while streaming are never sent, nor re-sent, once the stream
        # has ended: the vehicle may be in its failsafe by then.
        self.streaming_autopilot = self.autopilot.with_commands(
            CommandSender(self.vehicle, may_send=self._stream_alive))
        lead_end = self._now_vehicle_s() + self.options.lead_in_s
        self._monitor(until_vehicle_s=lead_end, phase="lead-in")
        if self.outcome != "completed":
            return False
        self._event(f"switching {self.autopilot.name} to its setpoint-following mode")
        self.recorder.expected_modes = {self.autopilot.current_mode(), FlightMode.OFFBOARD}
        self.streaming_autopilot.start_offboard()
        self.recorder.expected_modes = {FlightMode.OFFBOARD}
        # The plan starts at rest at its first point: get there first (the vehicle's home,
        # where it took off, may be a few metres from the plan's).
        self._start_local = np.add(plan.waypoints_ned_m[0], self.origin)
        if not wait_for_start:
            return True
        self._monitor(until_vehicle_s=self._now_vehicle_s() + self.options.takeoff_timeout_s,
                      phase="to start", done=self.at_start)
        if self.outcome != "completed":
            return False
        if not self.at_start():
            raise LinkError(f"the vehicle did not reach the plan's start within "
                            f"{self.options.takeoff_timeout_s:g} s")
        return True

    def at_start(self) -> bool:
        """At rest at the plan's first point (after `switch_mode`)."""
        return self._at_rest_near(self._start_local)

    def start_plan(self, at_vehicle_s: float | None = None) -> float:
        """Start the plan at vehicle time `at_vehicle_s` (default: after the settle time);
        returns the vehicle time the flight ends (plan end plus the end settle)."""
        assert self.source is not None
        self.phase = FlightPhase.STREAMING
        start = self._now_vehicle_s() + self.options.settle_s if at_vehicle_s is None \
            else at_vehicle_s
        self.source.start_vehicle_s = start
        self.plan_end_vehicle_s = start + self.plan.duration_s + self.options.end_settle_s
        return self.plan_end_vehicle_s

    def check(self) -> bool:
        """One look at the stream: raise on trouble (stream ended, restart); False once the
        vehicle took charge (a failsafe: stream stopped, outcome "failsafe")."""
        assert self.streamer is not None
        self.watch.check_restart()
        if not self.streamer.running:
            raise self.streamer.error or LinkError("setpoint stream ended")
        if self.recorder is not None and self.recorder.uncommanded.is_set():
            self.streamer.stop()
            self.outcome = "failsafe"
            self.message = (f"{self.recorder.failsafes[-1]}: stopped streaming, the "
                            f"vehicle is in charge")
            return False
        return True

    def end(self) -> None:
        """The plan's end action (hold, land, RTL), then stop streaming."""
        self.phase = FlightPhase.ENDING
        self._end_action()
        self.phase = FlightPhase.DONE

    def _prepare(self) -> SetpointStreamer:
        """Everything before take-off: the vehicle checked, its setpoint timeout and limits
        read, the plan fitted to them, the plan's home located, and the setpoint source and
        streamer built (returned, not started): whatever is made from the plan's figures is
        made before anything is armed."""
        options = self.options
        wait_telemetry(self.vehicle, self.clock, options.connect_timeout_s)
        check_vehicle(self.vehicle, self.autopilot, self.plan, home_range_m=options.home_range_m,
                      health_deadline_wall_s=self.wall_start_s + options.connect_timeout_s,
                      force=options.force, warn=self._event)
        if options.setpoint_timeout_s is not None:
            timeout_s, read_from = options.setpoint_timeout_s, "given"
        else:
            timeout_s, read_from = setpoint_timeout_s(self.vehicle, self.autopilot)
        self.setpoint_timeout_s = timeout_s
        self._event(f"vehicle setpoint timeout {timeout_s:g} s ({read_from}): a longer "
                    f"silence ends the stream")
        rate = float(self.plan.stream_rate_hz)
        check_stream_timing(rate, timeout_s, self.watch.stamp_interval_s(), self._event)
        fit = fit_to_vehicle(self.vehicle, self.autopilot, self.plan, retime=options.retime,
                             say=self._event)
        self.plan, self.retime_factor = fit.plan, fit.factor
        self.retime_note = fit.describe() if fit.retimed else ""
        self.origin = plan_origin_ned(self.vehicle, self.autopilot, self.plan.home, self._event)
        if options.latency_lead:   # measuring from now gives it the take-off to settle
            self.meter = RoundTripMeter(self.vehicle).start()   # on the flight clock
        self.source = PlanSource(self.plan, self.origin, mode=self.options.mode,
                                 state=self.recorder.latest_state,
                                 replan_threshold_m=self.options.replan_threshold_m,
                                 on_replan=self._event, time_to_go=self.options.time_to_go)
        return SetpointStreamer(
            mav=self.vehicle.mav, send=self.vehicle.send, clock=self.clock, source=self.source,
            target_system=self.vehicle.system_id, target_component=self.vehicle.component_id,
            rate_hz=rate, watch=self.watch, setpoint_timeout_s=timeout_s,
            max_silence_wall_s=options.link_timeout_s,
            lead_s=self._lead_s if self.meter else None, flight_clock=self.flight_clock)

    def _at_rest_near(self, target: np.ndarray) -> bool:
        here = self.vehicle.latest("LOCAL_POSITION_NED")
        return (math.dist((here.x, here.y, here.z), target) < self.options.takeoff_tolerance_m
                and math.hypot(here.vx, here.vy, here.vz) < 0.3)

    def _monitor(self, until_vehicle_s: float, phase: str,
                 done: Callable[[], bool] | None = None) -> None:
        """Watch the stream until a vehicle time (or `done()`); report progress; raise on
        trouble."""
        next_progress = 0.0
        flight_clock = self.flight_clock
        while self._now_vehicle_s() < until_vehicle_s and not (done and done()):
            if not self.check():
                return
            now = flight_clock.now_s()
            if self.options.progress and now >= next_progress:
                next_progress = now + self.options.progress_interval_s
                self.options.progress(self._progress(phase))
            flight_clock.sleep_s(0.02)

    def _end_action(self) -> None:
        action = EndAction(self.plan.end_action)
        target = {EndAction.HOLD: FlightMode.HOLD, EndAction.LAND: FlightMode.LAND,
                  EndAction.RTL: FlightMode.RTL}[action]
        self.recorder.expected_modes = {FlightMode.OFFBOARD, target}
        self._event(f"plan flown; ending with {action.value}")
        # Keep streaming until the vehicle shows the new mode, so offboard is never lost.
        autopilot = self.streaming_autopilot
        {EndAction.HOLD: autopilot.hold, EndAction.LAND: autopilot.land,
         EndAction.RTL: autopilot.return_to_launch}[action]()
        assert self.source is not None and self.streamer is not None
        if isinstance(self.streamer.error, LinkError):
            raise self.streamer.error   # the mode seen may be the vehicle's failsafe's doing
        self.recorder.expected_modes = {target}
        self.source.stop()
        self.streamer.join(2.0)
        self.message = f"plan flown, vehicle in {action.value}"
        if self.options.wait_landed and action in (EndAction.LAND, EndAction.RTL):
            self._event("waiting for the vehicle to land and disarm")
            self.message += "; " + wait_landed(
                self.vehicle, self.autopilot, self.clock, self.watch,
                timeout_vehicle_s=self.options.landed_timeout_s,
                link_timeout_s=self.options.link_timeout_s)

    def _takeoff(self) -> None:
        extended = self.vehicle.latest("EXTENDED_SYS_STATE")
        in_air = extended is not None and extended.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
        if self.autopilot.is_armed() and in_air:
            self._event("vehicle already airborne: no take-off")
            self.airborne = True
            return
        altitude_m = -float(self.plan.waypoints_ned_m[0][2])
        target_z = self.origin[2] - altitude_m
        self._event(f"arming and taking off to {altitude_m:.1f} m")
        self.airborne = True
        self.autopilot.takeoff(altitude_m)
        wall_timeout = self.options.takeoff_timeout_s / max(self.clock.rate, 1e-3) + 5.0
        flight_clock = self.flight_clock
        deadline = flight_clock.now_s() + wall_timeout
        while True:
            here = self.vehicle.latest("LOCAL_POSITION_NED")
            if abs(here.z - target_z) < self.options.takeoff_tolerance_m and abs(here.vz) < 0.3:
                return
            if flight_clock.now_s() > deadline:
                raise LinkError(f"take-off did not reach {altitude_m:.1f} m within "
                                f"{self.options.takeoff_timeout_s:g} s (at {-here.z:.1f} m)")
            self.watch.check_restart()
            if self.watch.silence_wall_s() > self.options.link_timeout_s:
                raise LinkLostError("link lost during take-off")
            if self.options.progress:
                self.options.progress(FlightProgress("take-off", 0, self.plan.segment_count, 0.0,
                                                     self.plan.duration_s, abs(here.z - target_z),
                                                     0.0))
            flight_clock.sleep_s(0.05)

    # ------------------------------------------------------------------ helpers
    def _stream_alive(self) -> None:
        """Raise why the stream ended, if it has."""
        streamer = self.streamer
        if streamer is not None and not streamer.running:
            raise streamer.error or LinkError("setpoint stream ended")

    def _lead_s(self) -> float:
        assert self.meter is not None
        return self.meter.lead_vehicle_s(self.clock.rate)

    def _now_vehicle_s(self) -> float:
        return self.clock.vehicle_s(self.flight_clock.now_s())

    def _plan_state(self) -> tuple[float, np.ndarray | None]:
        assert self.source is not None
        state = self.recorder.latest_state()
        if state is None:
            return self.source.plan_time_s(self._now_vehicle_s()), None
        t, p, _ = state
        return self.source.plan_time_s(t), np.subtract(p, self.origin)

    def _progress(self, phase: str) -> FlightProgress:
        plan, source = self.plan, self.source
        assert source is not None
        t, p = self._plan_state()
        t_clamped = min(max(t, 0.0), plan.duration_s)
        times = np.asarray(plan.waypoint_times_s)
        upcoming = int(np.searchsorted(times, t_clamped, side="right"))
        target = plan.waypoints_ned_m[min(upcoming, len(times) - 1)]
        ref = source.reference(t_clamped)[0]
        distance = float(np.linalg.norm(p - target)) if p is not None else math.nan
        error = float(np.linalg.norm(p - ref)) if p is not None else math.nan
        # The reading keeps the real plan time (the end settle runs past the end); displays
        # clamp it to the plan's duration.
        return FlightProgress(phase, source.segment_at(t_clamped) + 1, plan.segment_count,
                              max(t, 0.0), plan.duration_s, distance, error)

    def summary(self) -> FlightSummary:
        """What the flight did (after `close()`)."""
        plan, source = self.plan, self.source
        start = source.start_vehicle_s if source is not None else math.inf
        message = self.message
        try:
            figures = track_figures(plan, self.recorder.track_array(), self.origin, start,
                                    self.options.settle_s, source.commanded if source else [])
        except Exception as error:   # the flight is over: report it, without the figures
            figures = no_track_figures()
            message += f" (no tracking figures: {type(error).__name__}: {error})"
        return FlightSummary(
            plan_name=plan.name, mode=self.options.mode, outcome=self.outcome,
            message=message, wall_duration_s=self.flight_clock.now_s() - self.wall_start_s,
            **figures,
            setpoints_sent=self.streamer.sent if self.streamer else 0,
            missed_ticks=self.streamer.missed if self.streamer else 0,
            vehicle_clock_rate=self.clock.rate if self.clock.ready else math.nan,
            failsafes=tuple(self.recorder.failsafes),
            replans=tuple(source.replans if source else ()),
            tlog_path=self.tlog_path, plan_start_vehicle_s=start,
            round_trip_ms=_ms(self.meter.round_trip_s if self.meter else None),
            setpoint_lead_ms=_ms(self.streamer.lead_now_s if self.streamer else None),
            retime_factor=self.retime_factor, retime_note=self.retime_note,
            extra={"tlog_write_errors": float(self.tlog_errors)} if self.tlog_errors else {})


def _ms(seconds: float | None) -> float:
    return seconds * 1000.0 if seconds is not None else math.nan

"""One campaign run: a simulated flight of a plan in given conditions, in lockstep.

The ground station and the simulated PX4 (`sitl`, stepped in this process) meet only on
the wire: MAVLink 2 packets through a `link.memory_transport` link whose latency, jitter
and loss are drawn from the run's seed, on simulated time. One thread does everything in
turn, one 10 ms control period of the simulator at a time (sitl.vehicle.server's
CONTROL_DT_S), so a seed gives the same flight, to the bit, on any machine:

    vehicle: handle the packets due, one control period (500 Hz physics, PX4 cascade,
             failsafes, telemetry)
    ground:  dispatch the packets due (Connection.poll), then its duties due by now:
             GCS heartbeat, TIMESYNC, setpoints, the flight sequence

The ground station's flight sequence is `fly`'s (link/fly.py) driven on simulated time:
read the setpoint timeout and the follow limits, re-time the plan to them
(plan_retime.fit_plan), locate the plan's home (preflight.plan_origin_ned), arm and take off
to the first altitude, stream the start for the lead-in, switch to OFFBOARD, reach the
start, fly the plan, end as the mission says and wait until landed. The setpoints come from
the same parts `fly` streams with: `PlanSource` (reference or guidance law, re-planning),
the `SetpointStreamer` with its lead (TIMESYNC round trip, `RoundTripMeter`) and its
lost-link guard (`LinkLossGuard`), and `FlightRecorder` for the track and the failsafes;
the figures are `track_figures`'s.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from mavplan.campaign.conditions import Conditions
from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.autopilot import FlightMode
from mavplan.link.connection import Connection
from mavplan.link.flight_summary import FlightRecorder, track_figures
from mavplan.link.memory_transport import MEMORY_ENDPOINT, DelayLine, MemoryTransport
from mavplan.link.pacing import DeadlinePacer, VehicleClock
from mavplan.link.plan_source import PlanSource
from mavplan.link.preflight import DEFAULT_SETPOINT_TIMEOUT_S, plan_origin_ned, unhealthy_sensors
from mavplan.link.streamer import LinkLostError, SetpointStreamer
from mavplan.link.telemetry_watch import TelemetryWatch
from mavplan.link.timesync import RoundTripMeter
from mavplan.mission.model import EndAction
from mavplan.plan_retime import FollowLimits, fit_plan

__all__ = ["RunResult", "fence_clearance_m", "fly_run", "fly_seed"]

CONTROL_DT_S = 0.01          # the simulator's control period (sitl.vehicle.server)
# One physics step per 500 Hz rate-loop cycle (PX4's Gazebo worlds and jMAVSim step at 250 Hz;
# `mavplan sitl` keeps 1 kHz): across 20 seeds of the paper mission in 5 m/s wind and gusts
# the tracking figures move by at most 0.3 mm RMS, 0.7 mm max (bench/bench_sim_step.py: the
# simulator core's period costs ~8 % less).
PHYSICS_RATE_HZ = 500.0
LEAD_IN_S, SETTLE_S, END_SETTLE_S = 1.0, 0.5, 1.0       # as FlyOptions' defaults
TAKEOFF_TIMEOUT_S, TOLERANCE_M, REST_M_S = 60.0, 0.3, 0.3
LANDED_TIMEOUT_S = 180.0     # simulated seconds after LAND / RTL to be down and disarmed
AFTER_FAILURE_S = 30.0       # simulated seconds the vehicle is watched after the stream ends
COMMAND_RETRY_S = 1.0
# Simulated seconds each ground step before take-off may take: generous, so a slow, lossy
# link still gets to fly (the figures in flight are what a campaign is for); they cost
# little, the vehicle being on the ground.
PREFLIGHT_TIMEOUT_S = 30.0


@dataclass(frozen=True)
class RunResult:
    """The figures of one run. Distances in metres, times in simulated seconds.

    outcome: "completed", "failsafe" (the vehicle took charge), "link lost" (the ground
    station stopped streaming, blind), "not flown" (it never got to stream) or "error" (a
    step timed out after the stream started, or a fault: the message says which);
    rms / max tracking error over the plan's time; worst_waypoint_miss_m: the largest
    closest approach to a mission waypoint; min_fence_clearance_m: the flown track's least
    clearance to the plan's fences and ceiling (inf when the plan has none, negative
    outside); plan_flown_s: plan time flown; flight_s: simulated time of the whole run;
    failsafes: the warnings and uncommanded mode changes seen; wall_s: wall time taken.
    """

    conditions: Conditions
    outcome: str
    message: str
    rms_tracking_error_m: float = math.nan
    max_tracking_error_m: float = math.nan
    worst_waypoint_miss_m: float = math.nan
    min_fence_clearance_m: float = math.inf
    plan_flown_s: float = 0.0
    flight_s: float = 0.0
    failsafes: tuple[str, ...] = ()
    setpoints_sent: int = 0
    packets_lost: int = 0
    retime_factor: float = 1.0
    wall_s: float = 0.0

    @property
    def seed(self) -> int:
        return self.conditions.seed

    def figures(self) -> dict[str, Any]:
        """The deterministic figures (everything but the wall time), as one table row."""
        row: dict[str, Any] = dict(self.conditions.as_row())
        values = asdict(self)
        values.pop("conditions")
        values.pop("wall_s")
        values["failsafes"] = " | ".join(self.failsafes)
        values["failsafe_count"] = len(self.failsafes)
        row.update(values)
        return row


class _VehicleWriter:
    """The simulated vehicle's outgoing file: packets enter the downlink at sim time."""

    def __init__(self, run: "_LockstepRun") -> None:
        self.run = run

    def write(self, data: bytes) -> None:
        self.run.downlink.put(data, self.run.now_s)


@dataclass
class _Stream:
    streamer: SetpointStreamer
    pacer: DeadlinePacer
    live: bool = True


class _LockstepRun:
    """The vehicle, the link and the ground station of one run (see the module docstring)."""

    def __init__(self, plan: Any, conditions: Conditions, mode: str) -> None:
        from sitl.personalities import personality
        from sitl.vehicle.geo import Home
        from sitl.vehicle.transport import make_parser_factory
        from sitl.core.sim import Simulator
        from sitl.core.wind import WindParams

        self.plan, self.conditions, self.mode = plan, conditions, mode
        self.period = 0
        self.now_s = 0.0
        rng = np.random.default_rng(np.random.SeedSequence([conditions.seed, 0x11AC]))
        delay = (conditions.latency_ms / 1000.0, conditions.jitter_ms / 1000.0, conditions.loss)
        self.uplink, self.downlink = DelayLine(rng, *delay), DelayLine(rng, *delay)
        px4 = personality("px4")
        autopilot_class, param_class = px4.vehicle, px4.params
        wind = WindParams(steady_ned_m_s=tuple(conditions.wind_ned_m_s),
                          turbulence_w20_m_s=conditions.gusts_w20_m_s)
        home = Home(plan.home.lat_deg, plan.home.lon_deg, plan.home.alt_m)
        self.sim_vehicle = autopilot_class(
            Simulator(wind=wind, seed=conditions.seed, rate_hz=PHYSICS_RATE_HZ),
            _VehicleWriter(self), home=home, sysid=1, params=param_class())
        self._vehicle_parser = make_parser_factory(None)()
        self._steps = int(round(CONTROL_DT_S * PHYSICS_RATE_HZ))
        transport = MemoryTransport(lambda: self.now_s, uplink=self.uplink,
                                    downlink=self.downlink)
        self.connection = Connection(MEMORY_ENDPOINT, transport=transport,
                                     heartbeat_rate_hz=0).open_polled()
        self.vehicle: Any = None
        self.stream: _Stream | None = None
        self.meter: RoundTripMeter | None = None
        self.recorder: FlightRecorder | None = None
        self.params: dict[str, float] = {}
        self._next_heartbeat_s = 0.0
        self._next_timesync_s = 0.0

    # ----------------------------------------------------------------- the clock
    def step(self) -> None:
        """One control period of both ends; raises what the stream raises."""
        ap = self.sim_vehicle
        for packet in self.uplink.take(self.now_s):
            for message in self._vehicle_parser.parse_buffer(packet) or ():
                try:
                    ap.handle(message, (message.get_srcSystem(), message.get_srcComponent()))
                except Exception as error:  # noqa: BLE001 (as the simulator's loop: never stop the vehicle)
                    ap.record_handler_error(f"{type(error).__name__}: {error}")
        ap.tick(CONTROL_DT_S, self._steps)
        ap.protocol.poll()
        self.period += 1
        self.now_s = self.period * CONTROL_DT_S
        self.connection.poll()
        if self.now_s >= self._next_heartbeat_s:
            self._next_heartbeat_s += 1.0
            self.connection.send_heartbeat()
        if self.meter is not None and self.now_s >= self._next_timesync_s:
            self._next_timesync_s += 0.25
            self.meter.poll()
        if self.stream is not None and self.stream.live:
            self._stream_due()

    def _stream_due(self) -> None:
        stream = self.stream
        assert stream is not None
        clock = stream.streamer.clock
        while stream.live and clock.wall_s(stream.pacer.deadline_s) <= self.now_s:
            if not stream.streamer.tick(stream.pacer.deadline_s):
                stream.live = False
                break
            stream.pacer.advance(clock.vehicle_s(self.now_s))
        if stream.live and self.recorder is not None and self.recorder.uncommanded.is_set():
            stream.live = False
            raise _VehicleTookCharge(self.recorder.failsafes[-1])

    def until(self, done: Callable[[], bool], *, timeout_s: float, what: str,
              resend: Callable[[], None] | None = None, every_s: float = COMMAND_RETRY_S) -> None:
        """Step until `done()`, calling `resend()` now and every `every_s` (a lossy link
        loses commands and their ACKs: the vehicle's state has the last word); LinkError
        naming `what` after `timeout_s` simulated seconds."""
        deadline = self.now_s + timeout_s
        next_send = self.now_s
        while not done():
            if self.now_s >= deadline:
                raise LinkError(f"{what} within {timeout_s:g} s")
            if resend is not None and self.now_s >= next_send:
                resend()
                next_send = self.now_s + every_s
            self.step()

    def run_for(self, seconds: float, done: Callable[[], bool] = lambda: False) -> None:
        end = self.now_s + seconds
        while self.now_s < end and not done():
            self.step()

    # -------------------------------------------------------------- ground station
    def command(self, command: int, *params: float) -> None:
        values = list(params) + [0.0] * (7 - len(params))
        self.vehicle.send(self.vehicle.mav.command_long_encode(
            self.vehicle.system_id, self.vehicle.component_id, command, 0, *values))

    def read_param(self, name: str) -> float | None:
        self.until(lambda: name in self.params, timeout_s=PREFLIGHT_TIMEOUT_S,
                   what=f"no {name}",
                   resend=lambda: self.vehicle.send(self.vehicle.mav.param_request_read_encode(
                       self.vehicle.system_id, self.vehicle.component_id, name.encode(), -1)),
                   every_s=0.5)
        return self.params.get(name)

    def _on_param(self, message: Any) -> None:
        name = message.param_id
        name = name if isinstance(name, str) else bytes(name).decode("ascii", "replace")
        self.params[name.rstrip("\x00")] = float(message.param_value)

    def armed(self) -> bool:
        return bool(self.vehicle.heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)

    def set_mode(self, mode: FlightMode, what: str, timeout_s: float = 10.0) -> None:
        autopilot = self.vehicle.autopilot
        main, sub = autopilot.mode_command_params(mode)

        def send() -> None:
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            if self.armed():
                base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            self.command(mavlink.MAV_CMD_DO_SET_MODE, base, main, sub)
        self.until(lambda: autopilot.current_mode() == mode, timeout_s=timeout_s,
                   what=f"the vehicle did not show {what}", resend=send)


class _VehicleTookCharge(Exception):
    """An uncommanded mode change while streaming: the vehicle's failsafe is in charge."""


def fly_run(plan: Any, conditions: Conditions, mode: str = "reference") -> RunResult:
    """Fly `plan` (mavplan.plan.Plan) once in `conditions` (lockstep, simulated time) and
    return its figures. Never raises for what happens in flight: the outcome says it."""
    wall_start = time.perf_counter()
    run = _LockstepRun(plan, conditions, mode)
    outcome, message, flown_plan, origin, start_s = "not flown", "", plan, (0.0, 0.0, 0.0), math.inf
    factor = 1.0
    try:
        flown_plan, origin, factor = _preflight(run)
        start_s = _fly(run, flown_plan, origin)
        outcome, message = "completed", f"plan flown, {EndAction(plan.end_action).value} done"
    except _VehicleTookCharge as charge:
        outcome, message = "failsafe", f"{charge}: stopped streaming, the vehicle is in charge"
        _watch_after(run)
    except LinkLostError as error:
        outcome, message = "link lost", str(error)
        _watch_after(run)
    except LinkError as error:
        outcome = "not flown" if run.stream is None else "error"
        message = str(error)
        if run.stream is not None:
            _watch_after(run)
    except Exception as error:  # noqa: BLE001 (one run's fault is its outcome, not the campaign's end)
        outcome, message = "error", f"{type(error).__name__}: {error}"
    finally:
        run.connection.close()
    source = run.stream.streamer.source if run.stream is not None else None
    if source is not None and math.isfinite(source.start_vehicle_s):
        start_s = source.start_vehicle_s
    return _result(run, flown_plan, origin, start_s, outcome, message, factor,
                   time.perf_counter() - wall_start)


def _preflight(run: _LockstepRun) -> tuple[Any, tuple[float, float, float], float]:
    """Find the vehicle and its telemetry, read its setpoint timeout and limits, fit the
    plan, locate its home: (plan to fly, plan home in local NED, re-time factor)."""
    run.until(lambda: bool(run.connection.vehicles), timeout_s=PREFLIGHT_TIMEOUT_S,
              what="no vehicle heartbeat")
    vehicle = run.vehicle = run.connection.vehicles[1]
    vehicle.on_message(["PARAM_VALUE"], run._on_param)
    autopilot = vehicle.autopilot
    vehicle.telemetry.close()   # its wall-clock watch: this run's clock is simulated
    # Refit every 0.2 s, not 0.05: on simulated time the rate is exactly 1 and the fit only
    # follows the link's delay, which is drawn anew per packet anyway (a tenth of the cost).
    run.clock = VehicleClock(refit_interval_s=0.2)
    run.watch = TelemetryWatch(vehicle, run.clock, now=lambda: run.now_s)
    run.recorder = FlightRecorder(vehicle, lambda hb: autopilot.decode_mode(hb.base_mode,
                                                                            hb.custom_mode),
                                  autopilot.mode_name)
    needed = ("SYS_STATUS", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "HEARTBEAT")
    run.until(lambda: all(vehicle.latest(t) is not None for t in needed) and run.clock.ready,
              timeout_s=PREFLIGHT_TIMEOUT_S, what="no telemetry")
    run.until(lambda: not unhealthy_sensors(vehicle), timeout_s=PREFLIGHT_TIMEOUT_S,
              what="the vehicle's sensors were not healthy (GPS fix, pre-arm checks)")
    run.setpoint_timeout_s = DEFAULT_SETPOINT_TIMEOUT_S
    if autopilot.setpoint_timeout_param:
        value = run.read_param(autopilot.setpoint_timeout_param)
        if value is not None and math.isfinite(value) and value > 0:
            run.setpoint_timeout_s = value
    values, sources = {}, {}
    for param in autopilot.follow_limit_params:
        if param.quantity in values:
            continue
        value = run.read_param(param.name) * param.to_si
        top = 90.0 if param.quantity == "tilt_deg" else math.inf
        if math.isfinite(value) and 0.0 < value < top:
            values[param.quantity], sources[param.quantity] = value, param.name
    fit = fit_plan(run.plan, FollowLimits(values, sources))
    run.until(lambda: vehicle.latest("HOME_POSITION") is not None,
              timeout_s=PREFLIGHT_TIMEOUT_S,
              what="no HOME_POSITION",
              resend=lambda: run.command(mavlink.MAV_CMD_REQUEST_MESSAGE,
                                         mavlink.MAVLINK_MSG_ID_HOME_POSITION), every_s=0.5)
    origin = plan_origin_ned(vehicle, autopilot, fit.plan.home, lambda text: None)
    return fit.plan, origin, fit.factor


def _fly(run: _LockstepRun, plan: Any, origin: tuple[float, float, float]) -> float:
    """Take off, stream, fly, end; returns the vehicle time of plan t = 0."""
    vehicle, recorder = run.vehicle, run.recorder
    autopilot = vehicle.autopilot
    altitude_m = -float(plan.waypoints_ned_m[0][2])
    target_z = origin[2] - altitude_m
    run.until(lambda: run.params.get("MIS_TAKEOFF_ALT") == np.float32(altitude_m),
              timeout_s=PREFLIGHT_TIMEOUT_S, what="MIS_TAKEOFF_ALT not set", every_s=0.5,
              resend=lambda: vehicle.send(vehicle.mav.param_set_encode(
                  vehicle.system_id, vehicle.component_id, b"MIS_TAKEOFF_ALT", altitude_m,
                  mavlink.MAV_PARAM_TYPE_REAL32)))

    def here() -> Any:
        return vehicle.latest("LOCAL_POSITION_NED")

    def climbed() -> bool:
        return abs(here().z - target_z) < TOLERANCE_M and abs(here().vz) < REST_M_S

    def take_off() -> None:
        if not run.armed():
            run.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        if autopilot.current_mode() is not FlightMode.TAKEOFF:
            nan = autopilot.unset_param_value
            run.command(mavlink.MAV_CMD_NAV_TAKEOFF, *([nan] * 7))
    recorder.expected_modes = set()
    run.until(climbed, timeout_s=TAKEOFF_TIMEOUT_S, what=f"take-off did not reach "
              f"{altitude_m:.1f} m", resend=take_off)
    # The stream: the same source, streamer, lead and guard as `fly`.
    run.meter = RoundTripMeter(vehicle, clock_ns=lambda: int(round(run.now_s * 1e9)))
    vehicle.on_message(["TIMESYNC"], run.meter.handle_message)
    source = PlanSource(plan, origin, mode=run.mode, state=recorder.latest_state)
    streamer = SetpointStreamer(
        mav=vehicle.mav, send=vehicle.send, clock=run.clock, source=source,
        target_system=vehicle.system_id, target_component=vehicle.component_id,
        rate_hz=float(plan.stream_rate_hz), watch=run.watch,
        setpoint_timeout_s=run.setpoint_timeout_s, max_silence_wall_s=3.0,
        lead_s=lambda: run.meter.lead_vehicle_s(run.clock.rate), now=lambda: run.now_s)
    pacer = DeadlinePacer(1.0 / float(plan.stream_rate_hz), run.clock.vehicle_s(run.now_s))
    run.stream = _Stream(streamer, pacer)
    run.run_for(LEAD_IN_S)
    # PX4 holds once its take-off is done: the heartbeat saying so may still be on its way.
    recorder.expected_modes = {autopilot.current_mode(), FlightMode.HOLD, FlightMode.OFFBOARD}
    run.set_mode(FlightMode.OFFBOARD, "OFFBOARD")
    recorder.expected_modes = {FlightMode.OFFBOARD}
    start = np.add(plan.waypoints_ned_m[0], origin)

    def at_start() -> bool:
        p = here()
        return (math.dist((p.x, p.y, p.z), start) < TOLERANCE_M
                and math.hypot(p.vx, p.vy, p.vz) < REST_M_S)
    run.until(at_start, timeout_s=TAKEOFF_TIMEOUT_S, what="the vehicle did not reach the "
              "plan's start")
    start_s = run.clock.vehicle_s(run.now_s) + SETTLE_S
    source.start_vehicle_s = start_s
    end_s = start_s + plan.duration_s + END_SETTLE_S
    run.run_for(math.inf, done=lambda: run.clock.vehicle_s(run.now_s) >= end_s)
    action = EndAction(plan.end_action)
    target = {EndAction.HOLD: FlightMode.HOLD, EndAction.LAND: FlightMode.LAND,
              EndAction.RTL: FlightMode.RTL}[action]
    recorder.expected_modes = {FlightMode.OFFBOARD, target}
    run.set_mode(target, action.value)
    recorder.expected_modes = {target}
    source.stop()
    run.run_for(1.0, done=lambda: not run.stream.live)
    if action in (EndAction.LAND, EndAction.RTL):
        recorder.expected_modes = {target, FlightMode.HOLD}   # PX4 holds once disarmed
        run.until(lambda: not run.armed(), timeout_s=LANDED_TIMEOUT_S,
                  what=f"not landed and disarmed after {action.value}")
    return start_s


def _watch_after(run: _LockstepRun) -> None:
    """After the stream ended on trouble: let the vehicle's failsafe play out (bounded), so
    the failsafes and the track say what it did."""
    if run.stream is not None:
        run.stream.live = False
    if run.vehicle is None:
        return
    try:
        run.run_for(AFTER_FAILURE_S, done=lambda: not run.armed())
    except LinkError:
        pass


def fence_clearance_m(airspace: Any, positions_ned_m: np.ndarray) -> float:
    """Least clearance (m) of positions `(N, 3)` (local NED from the plan's home) to the
    airspace's fences and ceiling: distance to the boundary, negative on the wrong side;
    inf when there is nothing to clear (or no position). The certificate's own exact
    distance for a sampled track (`certify.track_clearances`, as `report --plan` uses)."""
    from mavplan.certify import track_clearances

    p = np.asarray(positions_ned_m, dtype=float).reshape(-1, 3)
    fences = track_clearances(airspace, np.zeros(len(p)), p)
    return min((f.clearance_m for f in fences), default=math.inf)


def _result(run: _LockstepRun, plan: Any, origin: Any, start_s: float, outcome: str,
            message: str, factor: float, wall_s: float) -> RunResult:
    recorder = run.recorder
    track = recorder.track_array() if recorder is not None else np.zeros((0, 7))
    source = run.stream.streamer.source if run.stream is not None else None
    figures = track_figures(plan, track, origin, start_s, SETTLE_S,
                            source.commanded if source is not None else [])
    misses = [m for m in figures["waypoint_miss_m"] if math.isfinite(m)]
    flown = track[:, 1:4] - np.asarray(origin, dtype=float) if len(track) else track[:, 1:4]
    return RunResult(
        conditions=run.conditions, outcome=outcome, message=message,
        rms_tracking_error_m=float(figures["rms_tracking_error_m"]),
        max_tracking_error_m=float(figures["max_tracking_error_m"]),
        worst_waypoint_miss_m=max(misses) if misses else math.nan,
        min_fence_clearance_m=fence_clearance_m(plan.airspace, flown),
        plan_flown_s=float(figures["duration_s"]), flight_s=run.now_s,
        failsafes=tuple(recorder.failsafes) if recorder is not None else (),
        setpoints_sent=run.stream.streamer.sent if run.stream is not None else 0,
        packets_lost=run.uplink.dropped + run.downlink.dropped, retime_factor=float(factor),
        wall_s=wall_s)


def fly_seed(plan: Any, spec: Any, seed: int, mode: str = "reference") -> RunResult:
    """The run of this seed: its conditions drawn from `spec` (conditions.ConditionSpec),
    then flown (`fly_run`). The unit of work every backend sends."""
    return fly_run(plan, spec.draw(seed), mode)

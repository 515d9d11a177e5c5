"""One campaign run: `fly`'s own Flight, flown against the in-process simulated PX4 (or
ArduPilot) in lockstep simulated time.

The ground station and the simulated vehicle (`sitl`, stepped in this process) meet only
on the wire: MAVLink 2 packets through a `link.memory_transport` link whose latency,
jitter and loss are drawn from the run's seed, on simulated time. Both ends being in this
process, each packet travels as the message its receiver would decode from its bytes
(link.handover: the same values, header and counters, without the packing and CRC). Time is a
`link.clock.LockstepClock`: whenever the flight waits (for a telemetry message, an ACK, the
next moment of its sequence), the clock advances the world one 10 ms control period
(sitl.vehicle.server's CONTROL_DT_S) at a time:

    vehicle: handle the packets due, one control period (200 Hz physics, PX4 cascade,
             failsafes, telemetry)
    ground:  the polled Connection receives what is due and sends its GCS heartbeat; the
             setpoint streamer and the TIMESYNC meter do what is due (their clock hooks)

One thread does all of it in turn, so a seed gives the same flight, to the bit, on any
machine. The flight is `link.fly.Flight`, exactly as `mavplan fly` runs it (preflight,
re-timing to the vehicle's limits, take-off, lead-in, OFFBOARD, the plan, the end action,
the landed wait; the setpoint source, lead, guidance law and lost-link guard), with
campaign options (`run_options`); the figures are its summary's.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from mavplan.campaign.conditions import Conditions
from mavplan.errors import LinkError
from mavplan.link.clock import LockstepClock
from mavplan.link.connection import Connection
from mavplan.link.fly import Flight, FlyOptions
from mavplan.link.handover import hand_over
from mavplan.link.memory_transport import (MEMORY_ENDPOINT, DelayLine, MemoryTransport,
                                           OutageSchedule, receive)

__all__ = ["CAMPAIGN_LOOP_RATES", "LoopRates", "RunResult", "fence_clearance_m", "fly_run",
           "fly_seed", "run_options"]

CONTROL_DT_S = 0.01          # the simulator's control period (sitl.vehicle.server)


@dataclass(frozen=True)
class LoopRates:
    """The simulated vehicle's physics step and controller loop rates (Hz). The rate loop
    runs every k-th physics step, the attitude and position loops every k-th rate-loop
    cycle, each k whole (sitl.core.params.ControllerParams), and the physics steps a
    whole number of times per 10 ms control period."""

    physics_hz: float
    rate_loop_hz: float
    attitude_loop_hz: float
    position_loop_hz: float

    def __post_init__(self) -> None:
        steps = CONTROL_DT_S * self.physics_hz
        if not steps >= 1 or abs(steps - round(steps)) > 1e-9:
            raise ValueError(f"{self.physics_hz:g} Hz physics is not a whole number of "
                             f"steps per {CONTROL_DT_S * 1000:g} ms control period")

    @property
    def steps_per_period(self) -> int:
        """Physics steps per control period."""
        return int(round(CONTROL_DT_S * self.physics_hz))


# A campaign's: physics and rate loop at 200 Hz (one step per rate-loop cycle), attitude on
# every cycle, position at PX4's 100 Hz. `mavplan sitl` steps 1 kHz physics under PX4's
# 500 Hz rate loop and 250 Hz attitude loop; PX4's Gazebo worlds and jMAVSim step at 250 Hz,
# which is not a whole number of steps per control period. Across 20 seeds of the paper
# mission in 5 m/s wind and gusts the figures stay within a millimetre of `sitl`'s rates
# (bench/bench_campaign_fidelity.py). A run costs ~13 % less CPU than at the 500 Hz physics
# campaigns used before (50x -> 57x real time per CPU second, alternating runs of fly_seed).
CAMPAIGN_LOOP_RATES = LoopRates(200.0, 200.0, 200.0, 100.0)
PHYSICS_RATE_HZ = CAMPAIGN_LOOP_RATES.physics_hz
# Simulated seconds to find the vehicle, its telemetry and its health: generous, so a slow,
# lossy link still gets to fly (the figures in flight are what a campaign is for); they
# cost little, the vehicle being on the ground.
CONNECT_TIMEOUT_S = 30.0
AFTER_FAILURE_S = 30.0       # simulated seconds the vehicle's failsafe is watched
# Re-fit the vehicle clock every 0.2 s, not 0.05: on simulated time its rate is exactly 1
# and the fit only follows the link's delay, drawn anew per packet anyway.
CLOCK_REFIT_S = 0.2
# On a link whose delay does not vary (no jitter) the fit has nothing to follow: each refit
# finds the line the first ones found, so once a second is enough (the fit is ~8 % of a
# run at 0.2 s). The figures agree within micrometres (the refits the vehicle clock's slip
# check triggers fall elsewhere in the window; tests/campaign/test_campaign_run.py).
CLOCK_REFIT_STEADY_S = 1.0


def run_options(mode: str = "reference", steady_link: bool = False) -> FlyOptions:
    """The FlyOptions of a campaign run: `fly`'s defaults but for the generous connect
    time, the vehicle watched after a failure and the cheaper clock refit (cheaper still
    on a `steady_link`, one without jitter)."""
    return FlyOptions(mode=mode, connect_timeout_s=CONNECT_TIMEOUT_S,
                      watch_after_failure_s=AFTER_FAILURE_S,
                      clock_refit_interval_s=CLOCK_REFIT_STEADY_S if steady_link
                      else CLOCK_REFIT_S)


@dataclass(frozen=True)
class RunResult:
    """The figures of one run. Distances in metres, times in simulated seconds.

    outcome: the flight's (link.fly.Flight): "completed", "failsafe" (the vehicle took
    charge), "link lost" (the ground station stopped streaming, blind), "aborted" (a step
    failed after take-off: held), "vehicle restarted"; or "not flown" (a step failed
    before take-off) or "error" (a fault of the run itself): the message says which;
    rms / max tracking error over the plan's time; worst_waypoint_miss_m: the largest
    closest approach to a mission waypoint; min_fence_clearance_m: the flown track's least
    clearance to the plan's fences and ceiling (inf when the plan has none, negative
    outside); plan_flown_s: plan time flown; flight_s: simulated time of the whole run;
    failsafes: the warnings and uncommanded mode changes seen; link_down_s: simulated
    seconds the link was down (its outages); wall_s: wall time taken.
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
    link_down_s: float = 0.0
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


AUTOPILOTS = ("px4", "ardupilot")   # the simulator's personalities (sitl.personalities)


class _SimulatedVehicle:
    """The simulated vehicle of one run (`autopilot`: a sitl personality) and both
    directions of its link; `advance()` is one control period of it (the lockstep clock's
    world)."""

    def __init__(self, plan: Any, conditions: Conditions, autopilot: str = "px4",
                 loop_rates: LoopRates = CAMPAIGN_LOOP_RATES,
                 hand_over_messages: bool = True) -> None:
        from sitl.core.params import ControllerParams
        from sitl.core.sim import Simulator
        from sitl.core.wind import WindParams
        from sitl.personalities import personality
        from sitl.vehicle.geo import Home
        from sitl.vehicle.transport import make_parser_factory

        rng = np.random.default_rng(np.random.SeedSequence([conditions.seed, 0x11AC]))
        self.outages = None
        if conditions.outage_rate_per_min > 0:   # its own stream: the spells alone
            self.outages = OutageSchedule(
                np.random.default_rng(np.random.SeedSequence([conditions.seed, 0x0A7E])),
                conditions.outage_rate_per_min / 60.0, conditions.outage_mean_s)
        delay = (conditions.latency_ms / 1000.0, conditions.jitter_ms / 1000.0, conditions.loss)
        self.uplink = DelayLine(rng, *delay, outages=self.outages)
        self.downlink = DelayLine(rng, *delay, outages=self.outages)
        # Long enough for any flight of the plan and its landing; every wait is bounded
        # anyway, this only guarantees the run ends.
        self.clock = LockstepClock(self.advance, period_s=CONTROL_DT_S,
                                   max_s=max(3600.0, 4.0 * float(plan.duration_s) + 900.0))
        kind = personality(autopilot)
        wind = WindParams(steady_ned_m_s=tuple(conditions.wind_ned_m_s),
                          turbulence_w20_m_s=conditions.gusts_w20_m_s)
        home = Home(plan.home.lat_deg, plan.home.lon_deg, plan.home.alt_m)
        self.vehicle = kind.vehicle(
            Simulator(controller=ControllerParams(
                          rate_rate_hz=loop_rates.rate_loop_hz,
                          attitude_rate_hz=loop_rates.attitude_loop_hz,
                          position_rate_hz=loop_rates.position_loop_hz),
                      wind=wind, seed=conditions.seed, rate_hz=loop_rates.physics_hz),
            self, home=home, sysid=1, params=kind.params())
        self._parser = make_parser_factory(None)()
        self._steps = loop_rates.steps_per_period
        # messages cross the link as objects (module docstring); False: as their bytes
        self._hand_over = hand_over_messages
        self._ground_parser: Any = None     # the ground station's, once connected

    def write(self, data: bytes) -> None:
        """The vehicle's outgoing file: packets enter the downlink at simulated time."""
        self.downlink.put(data, self.clock.now_s())

    def send_message(self, mav: Any, message: Any) -> bool:
        """The vehicle's send seam (sitl.vehicle.vehicle.Vehicle.send): `message` from its
        encoder `mav` enters the downlink as what the ground station's parser would decode
        of it; False (nothing sent) when it must go as bytes."""
        parser = self._ground_parser
        return parser is not None and hand_over(mav, message, parser, self._put_downlink)

    def _put_downlink(self, message: Any) -> None:
        self.downlink.put_message(message, self.clock.now_s())

    def advance(self) -> None:
        vehicle = self.vehicle
        for packet in self.uplink.take(self.clock.now_s()):
            for message in receive(self._parser, packet):
                try:
                    vehicle.handle(message, (message.get_srcSystem(),
                                             message.get_srcComponent()))
                except Exception as error:  # noqa: BLE001 (as the simulator's loop: never stop the vehicle)
                    vehicle.record_handler_error(f"{type(error).__name__}: {error}")
        vehicle.tick(CONTROL_DT_S, self._steps)
        vehicle.protocol.poll()

    def down_s(self, until_s: float) -> float:
        """Simulated seconds the link was down before `until_s`."""
        if self.outages is None:
            return 0.0
        return sum(min(end, until_s) - start for start, end in self.outages.spells_until(until_s))

    def connect(self) -> Connection:
        """The ground station's end: a polled Connection on the run's clock."""
        transport = MemoryTransport(self.clock.now_s, uplink=self.uplink,
                                    downlink=self.downlink,
                                    peer_parser=self._parser if self._hand_over else None)
        if self._hand_over:
            self._ground_parser = transport.parser
        return Connection(MEMORY_ENDPOINT, transport=transport,
                          flight_clock=self.clock).open_polled()


def fly_run(plan: Any, conditions: Conditions, mode: str = "reference",
            autopilot: str = "px4", options: FlyOptions | None = None,
            loop_rates: LoopRates = CAMPAIGN_LOOP_RATES) -> RunResult:
    """Fly `plan` (mavplan.plan.Plan) once in `conditions` (lockstep, simulated time) with
    `fly`'s Flight against the simulated `autopilot` (AUTOPILOTS) and return its figures.
    `options`: the flight's (default `run_options(mode)`, steady when the link has no
    jitter); `loop_rates`: the simulated vehicle's. Never raises for what happens in
    flight: the outcome says it."""
    if autopilot not in AUTOPILOTS:
        raise ValueError(f"autopilot must be one of {', '.join(AUTOPILOTS)}, not {autopilot!r}")
    wall_start = time.perf_counter()
    world = _SimulatedVehicle(plan, conditions, autopilot, loop_rates)
    connection = world.connect()
    if options is None:
        options = run_options(mode, steady_link=conditions.jitter_ms == 0)
    flight = Flight(connection, plan, options)
    summary = None
    try:
        summary = flight.run()
        outcome, message = summary.outcome, summary.message
    except LinkError as error:   # before take-off: nothing was flown
        outcome, message = "not flown", str(error)
    except Exception as error:  # noqa: BLE001 (one run's fault is its outcome, not the campaign's end)
        outcome, message = "error", f"{type(error).__name__}: {error}"
    finally:
        connection.close()
    lost = world.uplink.dropped + world.downlink.dropped
    flight_s = world.clock.now_s()
    down_s = world.down_s(flight_s)
    wall_s = time.perf_counter() - wall_start
    if summary is None:
        return RunResult(conditions=conditions, outcome=outcome, message=message,
                         flight_s=flight_s, packets_lost=lost, link_down_s=down_s,
                         wall_s=wall_s)
    recorder = flight.recorder
    track = recorder.track_array() if recorder is not None else np.zeros((0, 7))
    flown = track[:, 1:4] - np.asarray(flight.origin, dtype=float)
    return RunResult(
        conditions=conditions, outcome=outcome, message=message,
        rms_tracking_error_m=float(summary.rms_tracking_error_m),
        max_tracking_error_m=float(summary.max_tracking_error_m),
        worst_waypoint_miss_m=float(summary.max_waypoint_miss_m),
        min_fence_clearance_m=fence_clearance_m(flight.plan.airspace, flown),
        plan_flown_s=float(summary.duration_s), flight_s=flight_s,
        failsafes=tuple(summary.failsafes), setpoints_sent=summary.setpoints_sent,
        packets_lost=lost, link_down_s=down_s, retime_factor=float(summary.retime_factor),
        wall_s=wall_s)


def fence_clearance_m(airspace: Any, positions_ned_m: np.ndarray) -> float:
    """Least clearance (m) of positions `(N, 3)` (local NED from the plan's home) to the
    airspace's fences and ceiling: distance to the boundary, negative on the wrong side;
    inf when there is nothing to clear (or no position). The certificate's own exact
    distance for a sampled track (`certify.track_clearances`, as `report --plan` uses)."""
    from mavplan.certify import track_clearances

    p = np.asarray(positions_ned_m, dtype=float).reshape(-1, 3)
    fences = track_clearances(airspace, np.zeros(len(p)), p)
    return min((f.clearance_m for f in fences), default=math.inf)


def fly_seed(plan: Any, spec: Any, seed: int, mode: str = "reference",
             autopilot: str = "px4") -> RunResult:
    """The run of this seed: its conditions drawn from `spec` (conditions.ConditionSpec),
    then flown (`fly_run`). The unit of work every backend sends."""
    return fly_run(plan, spec.draw(seed), mode, autopilot)

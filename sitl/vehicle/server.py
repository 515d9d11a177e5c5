"""The event loop: lockstep physics on simulated time, paced to K× the wall clock.

Control periods of CONTROL_DT_S simulated seconds run back to back; before each one the
loop serves the sockets until the period's wall-clock deadline t0 + sim_time / K (absolute
deadlines, so the pace never drifts). When the machine cannot keep up the loop runs flat
out and re-bases the deadline instead of bursting to catch up: at most MAX_CATCH_UP_S of
simulated time runs in a burst, so a stall of the machine slips the vehicle's clock, as a
lockstep simulator does, rather than flying it a second ahead of its setpoints. `speed=0` means as fast as
possible. Sockets are served between periods, so clients with wall-clock timeouts (MAVSDK:
0.5 s) are answered promptly at any speed.
"""

from __future__ import annotations

import math
import select
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

from sitl.core.sim import Simulator
from sitl.core.wind import WindParams

from .defaults import DEFAULT_ENDPOINTS
from .fleet import DEFAULT_SPACING_M, Router, check_fleet, vehicle_home, vehicle_seed
from .geo import Home
from .params import ParamStore
from .transport import Endpoint, Link, make_parser_factory, parse_endpoint

CONTROL_DT_S = 0.01          # autopilot period (100 Hz), simulated seconds
PHYSICS_RATE_HZ = 1000.0
SIGNING_STATE_SAVE_S = 10.0  # wall seconds between saves of the signing clock (devguide: ≤ 60)
# Simulated seconds behind schedule before re-basing the pace: far below any setpoint timeout
# (PX4's COM_OF_LOSS_T, ArduPilot's GUID_TIMEOUT) and a few control periods of tracking.
MAX_CATCH_UP_S = 0.05
# Vehicle `index` of a fleet booted index × this many seconds before the first: their
# time_boot_ms differ, as a real fleet's do, so a ground station must map each clock.
FLEET_BOOT_STAGGER_S = 7.25
DEFAULT_HOME = Home(47.397742, 8.545594, 488.0)   # PX4 SITL's default home (Zurich)


@dataclass
class SitlConfig:
    """Everything `python -m sitl` takes on its command line."""

    endpoints: list[str] = field(default_factory=lambda: list(DEFAULT_ENDPOINTS))
    home: Home = DEFAULT_HOME
    speed: float = 1.0
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gusts_m_s: float = 0.0
    seed: int = 0
    sysid: int = 1
    params: dict[str, float] = field(default_factory=dict)
    signing_key: bytes | None = field(default=None, repr=False)
    # replay protection across restarts (sitl.vehicle.signing.SigningState); None: in memory
    signing_state_path: str | None = None
    physics_rate_hz: float = PHYSICS_RATE_HZ   # must be a multiple of the 500 Hz rate loop
    autopilot: str = "px4"                     # personality: "px4" or "ardupilot" (Copter)
    vehicles: int = 1                          # system ids sysid..sysid+vehicles-1 (sitl.vehicle.fleet)
    spacing_m: float = DEFAULT_SPACING_M       # east, between consecutive vehicles' homes


class SimulatedVehicle(Protocol):
    """What the loop asks of a personality's vehicle (sitl.px4.autopilot.Autopilot,
    sitl.ardupilot.copter.Copter): it is built from a Simulator and the outgoing encoder's
    `file`, steps on simulated time and handles decoded messages."""

    sysid: int
    protocol: Any          # sitl.vehicle.mission.MissionProtocol (polled between periods)
    LABEL: str

    @property
    def now_s(self) -> float: ...

    def tick(self, dt_s: float, steps: int) -> None: ...

    def handle(self, msg: Any, src: tuple[int, int]) -> None: ...

    def record_handler_error(self, text: str) -> None: ...


class VehicleFactory(Protocol):
    def __call__(self, sim: Simulator, writer: Any, *, home: Home, sysid: int,
                 params: Any, signing_key: bytes | None,
                 signing_state: Any) -> SimulatedVehicle: ...


@dataclass(frozen=True)
class Personality:
    """An autopilot personality: its vehicle class and its parameter table class."""

    name: str
    vehicle: VehicleFactory
    params: type[ParamStore]


class _Fanout:
    """The `file` of the outgoing encoder: every packet goes to every link."""

    def __init__(self, links: list[Link]) -> None:
        self.links = links
        self.sent_packets = 0

    def write(self, data: bytes) -> None:
        self.sent_packets += 1
        for link in self.links:
            link.send(data)


class Server:
    """Simulated vehicles (one by default) on MAVLink; run in the foreground (`run`) or a thread.

    The vehicles are those of `personality` (sitl.personalities picks one by name: sitl.server.Sitl).

    `autopilots` holds every vehicle, in system-id order; `autopilot` is the first. All of them
    step in one loop on one simulated clock and share the links.
    """

    def __init__(self, config: SitlConfig, personality: Personality) -> None:
        if not (config.speed >= 0.0 and math.isfinite(config.speed)):
            raise ValueError("--speed must be a finite number ≥ 0")
        if not 1 <= config.sysid <= 254:
            raise ValueError("--sysid must be within 1..254")
        if not all(math.isfinite(v) for v in (*config.wind_ned_m_s, config.gusts_m_s)):
            raise ValueError("--wind and --gusts must be finite")
        check_fleet(config.sysid, config.vehicles, config.spacing_m)
        self.config = config
        endpoints: list[Endpoint] = [parse_endpoint(u) for u in config.endpoints]
        autopilot_class, param_class = personality.vehicle, personality.params
        wind = _wind_params(config)
        self.links: list[Link] = []
        self.signing_state = None
        if config.signing_key is not None and config.signing_state_path is not None:
            from .signing import SigningState
            self.signing_state = SigningState(config.signing_state_path, config.signing_key)
        try:
            make_parser = make_parser_factory(config.signing_key, self.signing_state)
            for ep in endpoints:
                self.links.append(Link(ep, make_parser))
        except OSError:
            self.close()
            raise
        self._fanout = _Fanout(self.links)
        self.autopilots: list[Any] = [
            autopilot_class(Simulator(wind=wind, seed=vehicle_seed(config.seed, index),
                                      rate_hz=config.physics_rate_hz),
                            self._fanout, home=vehicle_home(config.home, index, config.spacing_m),
                            sysid=config.sysid + index, params=param_class(config.params),
                            signing_key=config.signing_key, signing_state=self.signing_state)
            for index in range(config.vehicles)]
        for index, autopilot in enumerate(self.autopilots):
            autopilot.boot_offset_s = index * FLEET_BOOT_STAGGER_S
        self.autopilot = self.autopilots[0]
        self.router = Router(self.autopilots)
        self._steps = int(round(CONTROL_DT_S * config.physics_rate_hz))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.lag_rebases = 0
        self.loop_errors = 0
        self.last_loop_error = ""
        self.wall_elapsed_s = 0.0
        self.lock = threading.Lock()   # held while the loop mutates state; tests read under it

    # -- information ---------------------------------------------------------------------------
    @property
    def ports(self) -> list[int]:
        """Bound local port of every link, in --mavlink order (useful with port 0)."""
        return [link.bound_port for link in self.links]

    def status_line(self) -> str:
        h = self.config.home
        eps = ", ".join(f"{link.endpoint.scheme}://{link.endpoint.host}:"
                        + (f"{link.endpoint.port}" if link.endpoint.scheme == "udpout" else f"{link.bound_port}")
                        for link in self.links)
        speed = "max" if self.config.speed == 0 else f"{self.config.speed:g}x"
        signed = ", signed" if self.config.signing_key is not None else ""
        n, first = self.config.vehicles, self.config.sysid
        who = (f"{self.autopilot.LABEL} sysid {first}" if n == 1 else
               f"{n} vehicles ({self.autopilot.LABEL}), sysids {first}..{first + n - 1}")
        spaced = "" if n == 1 else f" (then every {self.config.spacing_m:g} m east)"
        return (f"sitl: {who} on {eps}; home {h.lat_deg:.7f},"
                f"{h.lon_deg:.7f},{h.alt_m:.1f}{spaced}; speed {speed}{signed}")

    # -- lifecycle -------------------------------------------------------------------------------
    def start(self) -> "Server":
        """Run the loop in a daemon thread; `stop()` ends it."""
        self._thread = threading.Thread(target=self.run, name="sitl", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout_s)
        self.close()

    def close(self) -> None:
        for link in self.links:
            link.close()
        self._save_signing_state()

    def _save_signing_state(self) -> None:
        if self.signing_state is None:
            return
        from .signing import SigningStateError
        lock = getattr(self, "lock", None)
        if lock is None:        # construction failed before the loop existed
            return
        try:
            with lock:
                self.signing_state.save()
        except SigningStateError as error:
            self.loop_errors += 1
            self.last_loop_error = str(error)

    def __enter__(self) -> "Server":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    # -- inbound ---------------------------------------------------------------------------------
    def feed(self, data: bytes, address: Any = ("127.0.0.1", 9), link_index: int = 0) -> int:
        """Hand raw bytes to a link's parser as if they came from `address`; returns msgs handled."""
        with self.lock:
            msgs = self.links[link_index].feed(data, address)
            for msg, _peer in msgs:
                self._handle(msg)
        return len(msgs)

    def _handle(self, msg: Any) -> None:
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        for ap in self.router.recipients(msg, src):
            try:
                ap.handle(msg, src)
            except Exception as error:  # noqa: BLE001 (a hostile field must never stop the vehicle)
                ap.record_handler_error(f"{msg.get_type()}: {error!r}")

    def _serve(self, timeout_s: float) -> None:
        socks = [s for link in self.links for s in link.sockets()]
        try:
            readable, _, _ = select.select(socks, [], [], max(0.0, timeout_s))
        except (OSError, ValueError):
            readable = []
        for sock in readable:
            for link in self.links:
                if sock in link.sockets():
                    with self.lock:
                        for msg, _peer in link.poll(sock):
                            self._handle(msg)
                    break
        with self.lock:
            for ap in self.autopilots:
                ap.protocol.poll()

    # -- the loop ----------------------------------------------------------------------------------
    def run(self) -> None:
        speed = self.config.speed
        ap = self.autopilot
        wall0 = time.monotonic()
        sim0 = ap.now_s
        start_wall = wall0
        next_state_save = wall0 + SIGNING_STATE_SAVE_S
        try:
            while not self._stop.is_set():
                if self.signing_state is not None and time.monotonic() >= next_state_save:
                    next_state_save = time.monotonic() + SIGNING_STATE_SAVE_S
                    self._save_signing_state()   # the vehicle's own clock, as the devguide asks
                if speed > 0:
                    deadline = wall0 + (ap.now_s + CONTROL_DT_S - sim0) / speed
                    while True:
                        remaining = deadline - time.monotonic()
                        if remaining <= 0 or self._stop.is_set():
                            break
                        self._serve(min(remaining, 0.05))
                    if -remaining * speed > MAX_CATCH_UP_S:
                        wall0, sim0 = time.monotonic(), ap.now_s
                        self.lag_rebases += 1
                    if remaining < 0:
                        self._serve(0.0)
                else:
                    self._serve(0.0)
                with self.lock:
                    for vehicle in self.autopilots:   # one clock: every vehicle steps each period
                        self._tick(vehicle)
        finally:
            self.wall_elapsed_s = time.monotonic() - start_wall

    def _tick(self, vehicle: SimulatedVehicle) -> None:
        try:
            vehicle.tick(CONTROL_DT_S, self._steps)
        except Exception as error:  # noqa: BLE001 (keep flying and heartbeating; record it)
            self.loop_errors += 1
            prefix = f"sysid {vehicle.sysid}: " if len(self.autopilots) > 1 else ""
            self.last_loop_error = f"{prefix}{type(error).__name__}: {error}"
            if self.loop_errors == 1:
                import traceback
                self.last_loop_error += "\n" + traceback.format_exc()


def _wind_params(config: SitlConfig) -> WindParams:
    fields = WindParams.__dataclass_fields__
    kwargs: dict[str, Any] = {}
    if "steady_ned_m_s" in fields:
        kwargs["steady_ned_m_s"] = tuple(config.wind_ned_m_s)
    if config.gusts_m_s > 0 and "turbulence_w20_m_s" in fields:
        kwargs["turbulence_w20_m_s"] = config.gusts_m_s
    return WindParams(**kwargs)

"""Reliability campaign: mission transfers and flights under injected faults, as a table.

    python bench/reliability.py                      # every scenario, 20 runs each
    python bench/reliability.py --runs 5 --scenario cut --scenario kill -o table.md

Each run gets a seed (relay randomness and simulator turbulence seed: `--seed0` + run
index), printed in the table, so any run can be repeated. Traffic goes through the seeded
lossy relay (tests/link/lossy_relay.py) on 127.0.0.1; vehicles are the built-in simulator
(`python -m sitl`, in a child process for flights, in-process for mission transfers so its
stored mission can be read directly). The relay works on the wall clock while the simulator
runs K times faster, so latencies and cuts are given in the vehicle's time and divided by K
on the relay. "Lost" counts what must never happen: a corrupted or partial mission on the
vehicle, a setpoint streamed blindly after a cut, an unreadable tlog record, an unreported
restart, a vehicle left flying without a ground station.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import select
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "link"))

from lossy_relay import Impairment, LossyRelay  # noqa: E402
from link_mission_samples import survey  # noqa: E402

from mavplan.demo import vehicle_params_for  # noqa: E402
from mavplan.errors import LinkError  # noqa: E402

SET_POSITION_TARGET_LOCAL_NED = 84
MODE_COMMAND_IDS = {11, 75, 76}   # SET_MODE, COMMAND_INT, COMMAND_LONG
FAULT_MISSION = """\
name: fault-box
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
frame: local
waypoints:
  - {north_m: 0, east_m: 0, alt_m: 10}
  - {north_m: 40, east_m: 0, alt_m: 12}
  - {north_m: 40, east_m: 40, alt_m: 12}
  - {north_m: 0, east_m: 40, alt_m: 10}
limits: {horizontal_speed_m_s: 8.0, vertical_speed_m_s: 2.0,
         horizontal_acceleration_m_s2: 4.0, vertical_acceleration_m_s2: 3.0}
end: land
"""
OFFBOARD_LOSS = {"COM_OF_LOSS_T": 1.0, "COM_OBL_ACT": 0.0}   # 1 s (vehicle time), then Land


@dataclass
class RunResult:
    """One run: passed, what was lost (empty: nothing) and the figures worth printing."""

    seed: int
    passed: bool
    lost: list[str] = field(default_factory=list)
    detail: str = ""
    figures: dict[str, float] = field(default_factory=dict)


# --------------------------------------------------------------------------- vehicles
@dataclass
class Vehicle:
    """A `python -m sitl` child with a flight port and an observer port (both udpin)."""

    process: subprocess.Popen[str]
    ports: list[int]

    def url(self, index: int = 0) -> str:
        return f"udpout://127.0.0.1:{self.ports[index]}"

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait(5.0)

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(5.0)
        for stream in (self.process.stdout, self.process.stderr):
            if stream:
                stream.close()


def start_vehicle(plan: Any, *, speed: float, seed: int, port: int = 0,
                  params: dict[str, float] | None = None) -> Vehicle:
    """Start the simulator at `plan`'s home with limits that let it follow the plan."""
    home = plan.home
    command = [sys.executable, "-m", "sitl", "--speed", f"{speed:g}", "--seed", str(seed),
               "--mavlink", f"udpin://127.0.0.1:{port}", "--mavlink", "udpin://127.0.0.1:0",
               "--home", f"{home.lat_deg!r},{home.lon_deg!r},{home.alt_m!r}"]
    for name, value in {**vehicle_params_for(plan), **OFFBOARD_LOSS, **(params or {})}.items():
        command += ["--param", f"{name}={value:g}"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    assert process.stdout is not None
    ready, _, _ = select.select([process.stdout], [], [], 15.0)
    ports = [int(p) for p in re.findall(r"udpin://[0-9.]+:(\d+)",
                                        process.stdout.readline() if ready else "")]
    if len(ports) != 2:
        process.kill()
        raise LinkError(f"the simulator did not start: {process.communicate(timeout=5)[1]}")
    return Vehicle(process, ports)


class Observer:
    """An unimpaired second link to the vehicle (system 250): what the vehicle really did.

    `events` holds (wall s, text) for mode and armed changes, landed-state changes and
    STATUSTEXT lines, in arrival order."""

    def __init__(self, vehicle: Vehicle) -> None:
        from mavplan.link.session import Session
        self.session = Session(vehicle.url(1), system_id=250).open()
        self.session.wait_vehicle(10.0)
        self.events: list[tuple[float, str]] = []
        self._last: dict[str, Any] = {}
        self._lock = threading.Lock()
        px4 = self.session.autopilot
        self._unregister = [
            self.session.on_message(("HEARTBEAT",), lambda m: self._change(
                "mode", px4.mode_name(m.base_mode, m.custom_mode),
                "armed", bool(m.base_mode & 128))),
            self.session.on_message(("EXTENDED_SYS_STATE",), lambda m: self._change(
                "landed", {1: "on ground", 2: "in air", 3: "taking off", 4: "landing"}
                .get(m.landed_state, str(m.landed_state)))),
            self.session.on_message(("STATUSTEXT",), lambda m: self._note(
                "text " + str(m.text).rstrip("\x00")))]

    def _change(self, *pairs: Any) -> None:
        for key, value in zip(pairs[::2], pairs[1::2]):
            if self._last.get(key) != value:
                self._last[key] = value
                self._note(f"{key} {value}")

    def _note(self, text: str) -> None:
        with self._lock:
            self.events.append((time.monotonic(), text))

    def last(self, key: str) -> Any:
        """The latest "mode", "armed" or "landed" value seen (None before the first)."""
        return self._last.get(key)

    def seen(self, text: str, after_s: float = -math.inf) -> float | None:
        """Wall time of the first event containing `text` after `after_s` (None if none)."""
        with self._lock:
            return next((t for t, e in self.events if t >= after_s and text in e), None)

    def wait(self, text: str, timeout_s: float, after_s: float = -math.inf) -> float | None:
        deadline = time.monotonic() + timeout_s
        while (when := self.seen(text, after_s)) is None and time.monotonic() < deadline:
            time.sleep(0.02)
        return when

    def close(self) -> None:
        for unregister in self._unregister:
            unregister()
        self.session.close()


@contextlib.contextmanager
def flight_rig(plan: Any, speed: float, seed: int) -> Iterator[tuple[Vehicle, Observer]]:
    vehicle = start_vehicle(plan, speed=speed, seed=seed)
    observer = None
    try:
        observer = Observer(vehicle)
        yield vehicle, observer
    finally:
        if observer is not None:
            observer.close()
        vehicle.stop()


def fault_plan(work_dir: Path) -> Any:
    from mavplan.compiler import compile_mission
    from mavplan.mission import load_mission
    path = work_dir / "fault-box.yaml"
    path.write_text(FAULT_MISSION)
    return compile_mission(load_mission(path))


def setpoints_after(relay: LossyRelay, wall_s: float) -> int:
    """Setpoint datagrams the ground station sent at or after `wall_s`."""
    return sum(1 for r in list(relay.log) if r.direction == "up" and r.wall_s >= wall_s
               and SET_POSITION_TARGET_LOCAL_NED in r.message_ids)


# --------------------------------------------------------------------------- missions
def _wire(items: Any) -> list[Any]:
    """Items (mavplan MissionItem or the simulator's stored items) at wire precision."""
    from types import SimpleNamespace

    from mavplan.link.mission_wire import WireItem, decode_item
    out = []
    for item in items:
        if isinstance(item.x, int):   # the simulator stores MISSION_ITEM_INT fields
            item = decode_item(SimpleNamespace(**vars(item), get_type=lambda: "MISSION_ITEM_INT"))
        out.append(WireItem.of(item))
    return out


def mission_transfer(seed: int, work_dir: Path, *, loss: float = 0.3, count: int = 200,
                     item_timeout_s: float = 0.02, timeout_s: float = 0.2) -> RunResult:
    """Upload `count` items over an old 12-item mission, then download, through `loss` each
    way. The vehicle's stored mission is read in-process every few ms during the transfer:
    it must always be the whole old or the whole new mission."""
    from mavplan.link.mission_client import MissionClient
    from mavplan.link.session import Session
    from sitl.autopilot import Sitl, SitlConfig
    old, new = survey(12, lat0=47.3960), survey(count)
    old_wire, new_wire = _wire(old), _wire(new)
    result = RunResult(seed, passed=False)
    sitl = Sitl(SitlConfig(endpoints=["udpin://127.0.0.1:0"], speed=0.2, seed=seed)).start()
    seen_other: list[int] = []
    done = threading.Event()

    def stored() -> list[Any]:
        with sitl.lock:
            return list(sitl.autopilot.protocol.plans[0])

    def watch() -> None:   # never a partial or mixed mission, at any instant
        last = None
        while not done.wait(0.005):
            with sitl.lock:
                plan = sitl.autopilot.protocol.plans[0]
            if plan is not last:
                last = plan
                if _wire(plan) not in (old_wire, new_wire):
                    seen_other.append(len(plan))
    try:
        with LossyRelay(("127.0.0.1", sitl.ports[0]), seed=seed) as relay, \
                Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
            session.wait_vehicle(5.0)
            client = MissionClient(session, item_timeout_s=item_timeout_s, timeout_s=timeout_s)
            client.upload(old)   # before the impairment
            watcher = threading.Thread(target=watch, daemon=True)
            watcher.start()
            relay.up = Impairment(loss=loss)
            relay.down = Impairment(loss=loss)
            started = time.monotonic()
            errors = []
            try:
                upload = client.upload(new)
                if not upload.verified:
                    errors.append("upload not verified")
            except LinkError as error:
                errors.append(f"upload: {error}")
            result.figures["upload_s"] = time.monotonic() - started
            on_vehicle = _wire(stored())
            if not errors and on_vehicle != new_wire:
                result.lost.append("upload reported verified but the vehicle holds another "
                                   "mission")
            started = time.monotonic()
            try:
                down = client.download()
                if _wire(down.items) != on_vehicle:
                    result.lost.append("download differs from the vehicle's stored mission")
            except LinkError as error:
                errors.append(f"download: {error}")
            result.figures["download_s"] = time.monotonic() - started
            done.set()
            watcher.join(2.0)
            result.figures["dropped"] = relay.stats["up"].dropped + relay.stats["down"].dropped
    finally:
        done.set()
        sitl.stop()
    if seen_other:
        result.lost.append(f"the vehicle held a partial/mixed mission ({seen_other[0]} items)")
    final = "new" if on_vehicle == new_wire else "old" if on_vehicle == old_wire else "other"
    result.passed = not result.lost
    result.detail = (f"vehicle holds the {final} mission; "
                     + ("; ".join(errors) if errors else "uploaded, verified, downloaded"))
    result.figures["failed_cleanly"] = float(bool(errors))
    return result


# --------------------------------------------------------------------------- flights
def fly_lossy(seed: int, work_dir: Path, *, speed: float = 5.0, loss: float = 0.1,
              latency_s: float = 0.05, jitter_s: float = 0.02,
              latency_lead: bool = True) -> RunResult:
    """Fly the plan through `loss` each way and latency_s ± jitter_s (vehicle time);
    `latency_lead` False flies without computing setpoints ahead by the measured delay."""
    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.session import Session
    plan = fault_plan(work_dir)
    rule = Impairment(loss=loss, latency_s=(latency_s - jitter_s) / speed,
                      jitter_s=2 * jitter_s / speed)
    with flight_rig(plan, speed, seed) as (vehicle, _observer), \
            LossyRelay(("127.0.0.1", vehicle.ports[0]), up=rule, down=rule, seed=seed) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        summary = fly_plan(session, plan, FlyOptions(tlog_path=work_dir / f"lossy-{seed}.tlog",
                                                     latency_lead=latency_lead))
        dropped = relay.stats["up"].dropped + relay.stats["down"].dropped
    result = RunResult(seed, passed=summary.completed, detail=summary.headline,
                       figures={"rms_m": summary.rms_tracking_error_m,
                                "max_m": summary.max_tracking_error_m, "dropped": dropped,
                                "round_trip_ms": summary.round_trip_ms,
                                "lead_ms": summary.setpoint_lead_ms})
    if not summary.completed:
        result.lost.append(f"flight {summary.outcome}")
    if not math.isfinite(summary.rms_tracking_error_m):
        result.lost.append("no tracking error")
        result.passed = False
    return result


def link_cut(seed: int, work_dir: Path, *, speed: float = 5.0, cut_s: float = 3.0) -> RunResult:
    """Cut the link both ways for `cut_s` (vehicle time) a seeded moment into the plan;
    `fly` runs with its default options.

    Checked: the vehicle's offboard-loss failsafe acted (seen on the observer link); the
    ground station reported the loss, sent no setpoint after the cut ended and no command
    after it began (it leaves the vehicle's failsafe landing alone)."""
    import random

    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.session import Session
    plan = fault_plan(work_dir)
    cut_at_s = random.Random(seed).uniform(1.0, plan.duration_s - 5.0)
    with flight_rig(plan, speed, seed) as (vehicle, observer), \
            LossyRelay(("127.0.0.1", vehicle.ports[0]), seed=seed, record=True) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        def progress(reading: Any) -> None:
            if reading.phase == "flying" and reading.plan_time_s >= cut_at_s and not relay.cuts:
                relay.cut(cut_s / speed)
        summary = fly_plan(session, plan, FlyOptions(
            progress=progress, progress_interval_s=0.01, tlog_path=work_dir / f"cut-{seed}.tlog"))
        returned = time.monotonic()
        if not relay.cuts:
            return RunResult(seed, False, [f"no cut: flight {summary.outcome}"], summary.headline)
        cut_start, cut_end = relay.cuts[0]
        failsafe = observer.wait("Failsafe: offboard control lost", 5.0, after_s=cut_start)
        landing = observer.wait("mode AUTO.LAND", 2.0, after_s=cut_start)
        time.sleep(max(0.0, cut_end + 1.0 / speed - time.monotonic()))
        blind = setpoints_after(relay, cut_end)
        commands = sum(1 for r in list(relay.log) if r.direction == "up"
                       and r.wall_s >= cut_start and set(r.message_ids) & MODE_COMMAND_IDS)
        last_setpoint = max((r.wall_s for r in relay.log if r.direction == "up"
                             and SET_POSITION_TARGET_LOCAL_NED in r.message_ids), default=math.nan)
        final_mode = observer.last("mode")
    result = RunResult(seed, passed=False, detail=f"cut at plan t={cut_at_s:.1f} s; "
                       f"{summary.headline}; vehicle then in {final_mode}")
    if failsafe is None or landing is None:
        result.lost.append("no offboard-loss failsafe")
    if summary.outcome not in ("link lost", "failsafe"):
        result.lost.append(f"not reported (outcome {summary.outcome})")
    if blind:
        result.lost.append(f"{blind} setpoints streamed after the cut")
    if commands or final_mode != "AUTO.LAND":
        result.lost.append(f"failsafe landing overridden ({commands} commands, vehicle in "
                           f"{final_mode})")
    result.passed = not result.lost
    result.figures = {"stopped_s": (last_setpoint - cut_start) * speed,
                      "returned_s": (returned - cut_start) * speed,
                      "failsafe_s": ((failsafe or math.nan) - cut_start) * speed,
                      "blind_setpoints": float(blind), "commands": float(commands)}
    return result


def link_dropout(seed: int, work_dir: Path, *, speed: float = 5.0,
                 dropout_s: float = 0.5) -> RunResult:
    """Cut the link both ways for `dropout_s` (vehicle time, under the vehicle's 1 s
    setpoint timeout) a seeded moment into the plan: the flight must ride it out."""
    import random

    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.session import Session
    plan = fault_plan(work_dir)
    cut_at_s = random.Random(seed).uniform(1.0, plan.duration_s - 3.0)
    with flight_rig(plan, speed, seed) as (vehicle, observer), \
            LossyRelay(("127.0.0.1", vehicle.ports[0]), seed=seed) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        def progress(reading: Any) -> None:
            if reading.phase == "flying" and reading.plan_time_s >= cut_at_s and not relay.cuts:
                relay.cut(dropout_s / speed)
        summary = fly_plan(session, plan, FlyOptions(progress=progress, progress_interval_s=0.01))
        failsafe = observer.seen("Failsafe: offboard control lost")
    result = RunResult(seed, passed=False, detail=f"dropout at plan t={cut_at_s:.1f} s; "
                       f"{summary.headline}", figures={"rms_m": summary.rms_tracking_error_m,
                                                       "max_m": summary.max_tracking_error_m})
    if not relay.cuts:
        result.lost.append("no dropout")
    if not summary.completed:
        result.lost.append(f"flight {summary.outcome}")
    if failsafe is not None:
        result.lost.append("vehicle failsafe")
    result.passed = not result.lost
    return result


def check_tlog(path: Path) -> tuple[int, float, list[str]]:
    """(complete records, Unix time of the last one, problems): every record but a partial
    last one must be whole and CRC-good, read alike by mavplan.tlog and pymavlink."""
    from pymavlink import mavutil

    from mavplan.tlog import Tlog
    log = Tlog.open(path, "common")
    stats = log.stats()
    problems = []
    if stats.garbage_bytes or stats.resyncs:
        problems.append(f"{stats.garbage_bytes} unreadable bytes")
    if stats.bad_crc or stats.unknown_msgid:
        problems.append(f"{stats.bad_crc + stats.unknown_msgid} corrupt records")
    reader = mavutil.mavlink_connection(str(path), dialect="common")
    try:
        count = 0
        while reader.recv_msg() is not None:
            count += 1
    finally:
        reader.close()
    if count != stats.good:
        problems.append(f"pymavlink read {count} messages, mavplan.tlog {stats.good}")
    last_s = (stats.last_time_us or 0) * 1e-6
    return stats.good, last_s, problems


def gcs_killed(seed: int, work_dir: Path, *, speed: float = 5.0,
               kill_after_s: float | None = None) -> RunResult:
    """SIGKILL a `mavplan fly` process a seeded moment into the plan: the vehicle must land
    and disarm by its own failsafe; the tlog must read to its last record."""
    import random

    from mavplan.plan import save_plan
    plan = fault_plan(work_dir)
    plan_path = save_plan(plan, work_dir / f"fault-box-{seed}.mavplan.json")
    tlog = work_dir / f"killed-{seed}.tlog"
    if kill_after_s is None:
        kill_after_s = random.Random(seed).uniform(1.0, plan.duration_s)
    result = RunResult(seed, passed=False)
    with flight_rig(plan, speed, seed) as (vehicle, observer):
        fly = subprocess.Popen([sys.executable, "-m", "mavplan", "fly", str(plan_path),
                                "--connect", vehicle.url(0), "--tlog", str(tlog), "--quiet"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            offboard = observer.wait("mode OFFBOARD", 30.0)
            if offboard is None:
                return RunResult(seed, False, ["never reached offboard"], "")
            time.sleep(kill_after_s / speed)
            fly.send_signal(signal.SIGKILL)
            killed, killed_unix_s = time.monotonic(), time.time()
            fly.wait(5.0)
        finally:
            if fly.poll() is None:
                fly.kill()
                fly.wait(5.0)
        failsafe = observer.wait("Failsafe: offboard control lost", 3.0 + 5.0 / speed, killed)
        landed = observer.wait("landed on ground", 5.0 + 60.0 / speed, killed)
        disarmed = observer.wait("armed False", 3.0 + 10.0 / speed, killed)
    if failsafe is None:
        result.lost.append("no offboard-loss failsafe")
    if landed is None or disarmed is None:
        result.lost.append("vehicle did not land and disarm")
    if not tlog.is_file():
        result.lost.append("no tlog")
        return result
    records, last_s, problems = check_tlog(tlog)
    result.lost += [f"tlog: {p}" for p in problems]
    if killed_unix_s - last_s > 0.5:   # telemetry arrives at 50+ Hz: nothing held back
        result.lost.append(f"tlog ends {killed_unix_s - last_s:.1f} s before the kill")
    result.passed = not result.lost
    result.detail = (f"killed {kill_after_s:.1f} s after offboard; tlog {records} records")
    result.figures = {"failsafe_s": ((failsafe or math.nan) - killed) * speed,
                      "disarmed_s": ((disarmed or math.nan) - killed) * speed,
                      "records": float(records), "tlog_gap_s": killed_unix_s - last_s}
    return result


def vehicle_restart(seed: int, work_dir: Path, *, speed: float = 5.0,
                    restart_at_s: float | None = None) -> RunResult:
    """Kill the simulator a seeded moment (or `restart_at_s`) into the plan and start a new
    one on the same port: the ground station must report a restart and stop; the new vehicle
    stays on the ground, disarmed."""
    import random

    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.session import Session
    plan = fault_plan(work_dir)
    if restart_at_s is None:
        restart_at_s = random.Random(seed).uniform(1.0, plan.duration_s - 2.0)
    vehicles = [start_vehicle(plan, speed=speed, seed=seed)]
    rebooted: list[float] = []
    try:
        with LossyRelay(("127.0.0.1", vehicles[0].ports[0]), seed=seed, record=True) as relay, \
                Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
            def progress(reading: Any) -> None:
                if reading.phase == "flying" and reading.plan_time_s >= restart_at_s \
                        and not rebooted:
                    vehicles[0].kill()
                    rebooted.append(time.monotonic())
                    vehicles.append(start_vehicle(plan, speed=speed, seed=seed,
                                                  port=vehicles[0].ports[0]))
            summary = fly_plan(session, plan, FlyOptions(progress=progress,
                                                         progress_interval_s=0.01))
            returned = time.monotonic()
            late = setpoints_after(relay, returned)
        after = None
        if len(vehicles) == 2:
            observer = Observer(vehicles[1])
            time.sleep(0.5)
            after = {key: observer.last(key) for key in ("mode", "armed", "landed")}
            observer.close()
    finally:
        for vehicle in vehicles:
            vehicle.stop()
    result = RunResult(seed, passed=False, detail=f"restart at plan t={restart_at_s:.1f} s; "
                       f"{summary.headline}")
    if summary.outcome != "vehicle restarted" or "stopped streaming" not in summary.message:
        result.lost.append(f"restart not reported (outcome {summary.outcome})")
    if late:
        result.lost.append(f"{late} setpoints after the flight ended")
    if after is None or after.get("armed") or after.get("landed") != "on ground":
        result.lost.append(f"new vehicle not idle on the ground ({after})")
    result.passed = not result.lost
    if rebooted:
        result.figures = {"noticed_wall_s": returned - rebooted[0]}
    return result


# --------------------------------------------------------------------------- campaign
@dataclass(frozen=True)
class Scenario:
    title: str
    conditions: str
    run: Callable[[int, Path], RunResult]
    figures: Callable[[list[RunResult]], str]


def _median(results: list[RunResult], key: str) -> float:
    values = sorted(r.figures[key] for r in results
                    if key in r.figures and math.isfinite(r.figures[key]))
    return values[len(values) // 2] if values else math.nan


def _largest(results: list[RunResult], key: str) -> float:
    values = [r.figures[key] for r in results if math.isfinite(r.figures.get(key, math.nan))]
    return max(values) if values else math.nan


SCENARIOS: dict[str, Scenario] = {
    "mission": Scenario(
        "mission upload + download, 200 items",
        "30 % loss each way over an old 12-item mission; client item timeout 0.02 s, "
        "transaction 0.2 s, 5 retries (loopback); stored mission read in-process every 5 ms",
        mission_transfer,
        lambda rs: (f"{sum(1 for r in rs if not r.figures.get('failed_cleanly'))} verified, "
                    f"{sum(1 for r in rs if r.figures.get('failed_cleanly'))} failed with a "
                    f"clear error; upload median {_median(rs, 'upload_s'):.1f} s, download "
                    f"{_median(rs, 'download_s'):.1f} s")),
    "clean": Scenario(
        "`fly` on a clean link (baseline)",
        "relay in the path, no loss, no added latency, 5x",
        lambda seed, work: fly_lossy(seed, work, loss=0.0, latency_s=0.0, jitter_s=0.0),
        lambda rs: (f"tracking error RMS median {_median(rs, 'rms_m'):.3f} m, worst max "
                    f"{_largest(rs, 'max_m'):.3f} m")),
    "lossy": Scenario(
        "`fly` under loss and latency",
        "10 % loss each way, latency 50 ± 20 ms of vehicle time (10 ± 4 ms wall at 5x)",
        fly_lossy,
        lambda rs: (f"tracking error RMS median {_median(rs, 'rms_m'):.3f} m, worst max "
                    f"{_largest(rs, 'max_m'):.3f} m; round trip median "
                    f"{_median(rs, 'round_trip_ms'):.0f} ms wall, setpoints computed "
                    f"{_median(rs, 'lead_ms'):.0f} ms (vehicle) ahead")),
    "lossy-nolead": Scenario(
        "`fly` under loss and latency, no lead (baseline)",
        "as above, with setpoints computed for the estimated vehicle time now "
        "(`FlyOptions(latency_lead=False)`)",
        lambda seed, work: fly_lossy(seed, work, latency_lead=False),
        lambda rs: (f"tracking error RMS median {_median(rs, 'rms_m'):.3f} m, worst max "
                    f"{_largest(rs, 'max_m'):.3f} m")),
    "cut": Scenario(
        "3 s link cut mid-flight",
        "both ways, 3 s of vehicle time (0.6 s wall at 5x); `fly` defaults; vehicle "
        "COM_OF_LOSS_T 1 s, COM_OBL_ACT Land",
        link_cut,
        lambda rs: (f"vehicle failsafe {_median(rs, 'failsafe_s'):.1f} s, ground station "
                    f"stopped streaming {_median(rs, 'stopped_s'):.1f} s after the cut began "
                    f"(median, vehicle time); setpoints after the cut: "
                    f"{_largest(rs, 'blind_setpoints'):.0f}; commands after the cut began: "
                    f"{_largest(rs, 'commands'):.0f}; the vehicle kept landing")),
    "dropout": Scenario(
        "0.5 s link dropout mid-flight",
        "both ways, 0.5 s of vehicle time (0.1 s wall at 5x), under the vehicle's 1 s "
        "COM_OF_LOSS_T; `fly` defaults",
        link_dropout,
        lambda rs: (f"flight completed without a failsafe; tracking error RMS median "
                    f"{_median(rs, 'rms_m'):.3f} m, worst max {_largest(rs, 'max_m'):.3f} m")),
    "kill": Scenario(
        "ground station killed mid-flight",
        "SIGKILL of `mavplan fly` at a seeded moment, 5x; COM_OF_LOSS_T 1 s, Land",
        gcs_killed,
        lambda rs: (f"failsafe {_median(rs, 'failsafe_s'):.1f} s, disarmed on the ground "
                    f"{_median(rs, 'disarmed_s'):.1f} s after the kill (median, vehicle time); "
                    f"every tlog read to its last record, which is at most "
                    f"{_largest(rs, 'tlog_gap_s') * 1000:.0f} ms (wall) before the kill")),
    "restart": Scenario(
        "vehicle restarted mid-flight",
        "simulator killed and started again on the same port at a seeded moment, 5x "
        "(the new vehicle is up about 0.3 s wall, 1.5 s vehicle time, later)",
        vehicle_restart,
        lambda rs: (f"reported and stopped {_median(rs, 'noticed_wall_s'):.1f} s (wall, "
                    f"median) after the kill, including the new vehicle's start-up")),
}


def run_one(name: str, seed: int, keep: Path | None = None) -> RunResult:
    """One run of a scenario in a fresh temporary directory; a crash is a failed run. The
    files of a failed run (tlogs, plan) are copied to `keep`/NAME-SEED when given."""
    import shutil
    with tempfile.TemporaryDirectory(prefix=f"mavplan-{name}-") as work:
        try:
            result = SCENARIOS[name].run(seed, Path(work))
        except Exception as error:  # noqa: BLE001 (the table must show it, not stop)
            result = RunResult(seed, False, [f"run failed: {type(error).__name__}: {error}"])
        if keep is not None and not result.passed:
            shutil.copytree(work, keep / f"{name}-{seed}", dirs_exist_ok=True)
        return result


def _seeds(seeds: list[int]) -> str:
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))) and len(seeds) > 2:
        return f"{seeds[0]}–{seeds[-1]}"
    return ", ".join(map(str, seeds))


def table(results: dict[str, list[RunResult]], command: str) -> str:
    """The Markdown reliability table."""
    lines = ["| Scenario | Conditions | Runs | Passed | Lost | Figures | Seeds |",
             "|---|---|---|---|---|---|---|"]
    for name, runs in results.items():
        scenario = SCENARIOS[name]
        lost = [f"seed {r.seed}: {', '.join(r.lost)}" for r in runs if r.lost]
        lines.append(f"| {scenario.title} | {scenario.conditions} | {len(runs)} | "
                     f"{sum(r.passed for r in runs)} | {'; '.join(lost) or 'nothing'} | "
                     f"{scenario.figures(runs)} | {_seeds([r.seed for r in runs])} |")
    lines += ["", f"Measured with `{command}`."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=20, help="runs per scenario (20)")
    parser.add_argument("--scenario", action="append", choices=list(SCENARIOS),
                        help="scenario to run (repeatable; default all)")
    parser.add_argument("--seed0", type=int, default=1, help="seed of the first run (1)")
    parser.add_argument("-o", "--output", type=Path, help="also write the table (Markdown)")
    parser.add_argument("--keep", type=Path, metavar="DIR",
                        help="copy the files (tlogs) of failed runs to DIR/SCENARIO-SEED")
    args = parser.parse_args(argv)
    command = "python bench/reliability.py " + " ".join(argv if argv is not None else
                                                        sys.argv[1:])
    results: dict[str, list[RunResult]] = {}
    for name in args.scenario or list(SCENARIOS):
        results[name] = []
        for seed in range(args.seed0, args.seed0 + args.runs):
            started = time.monotonic()
            result = run_one(name, seed, args.keep)
            results[name].append(result)
            print(f"{name:8s} seed {seed:3d} {'pass' if result.passed else 'FAIL'} "
                  f"({time.monotonic() - started:4.1f} s) {result.detail}"
                  + (f" LOST: {', '.join(result.lost)}" if result.lost else ""), flush=True)
    text = table(results, command.strip())
    print("\n" + text, end="")
    if args.output:
        from mavplan.fileio import write_atomic
        write_atomic(args.output, text)
    return 0 if all(r.passed for rs in results.values() for r in rs) else 1


if __name__ == "__main__":
    os.environ.setdefault("MAVLINK20", "1")
    # On SIGTERM unwind through the finally blocks, so no simulator is left running.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    sys.exit(main())

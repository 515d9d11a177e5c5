"""The reliability campaign's rig: simulator children with an observer link, the fault
mission, and what a run returns (see bench/reliability.py)."""

from __future__ import annotations

import contextlib
import math
import re
import select
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "link"))

from lossy_relay import LossyRelay  # noqa: E402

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

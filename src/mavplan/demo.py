"""`mavplan demo`: the whole ground-station flow against the built-in simulator.

Starts `python -m sitl` as a child process (it is always stopped again), compiles the
paper's three-section mission, uploads it, flies it by streaming setpoints, records the
tlog and writes the summary and a plot of the planned against the flown path.
"""

from __future__ import annotations

import math
import re
import select
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mavplan.errors import InputError, LinkError
from mavplan.fileio import Output, check_outputs, write_outputs
from mavplan.mission.model import GeodeticPoint

DEMO_MISSION = "paper_three_sections.yaml"
_PORT = re.compile(r"udpin://[0-9.]+:(\d+)")


def example_mission_path(name: str = DEMO_MISSION) -> Path:
    """An example mission shipped with mavplan (package data `mavplan/missions/`, the
    checkout's missions/ folder), found with importlib.resources wherever mavplan is
    installed and whatever the current directory. InputError if it is not there."""
    from importlib.resources import files

    resource = files("mavplan").joinpath("missions", name)
    path = resource if isinstance(resource, Path) else Path(str(resource))
    if not path.is_file():
        raise InputError(path, "the example mission is not installed with mavplan (reinstall "
                         "it, or give a mission with --mission)")
    return path


def default_mission_path() -> Path:
    """The paper's three-section mission, as shipped with mavplan."""
    return example_mission_path(DEMO_MISSION)


@dataclass
class SitlProcess:
    """A running `python -m sitl` child listening on loopback; `url` is how to reach it."""

    process: subprocess.Popen[str]
    port: int

    @property
    def url(self) -> str:
        return f"udpout://127.0.0.1:{self.port}"

    def kill(self) -> None:
        """Kill at once (the simulated vehicle dies mid-air)."""
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait(5.0)

    def stop(self, timeout_s: float = 5.0) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout_s)
        if self.process.stdout:
            self.process.stdout.close()

    def __enter__(self) -> "SitlProcess":
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def start_sitl(*, speed: float = 5.0, home: GeodeticPoint | None = None,
               wind_ned_m_s: tuple[float, float, float] | None = None, gusts_m_s: float = 0.0,
               seed: int = 0, params: dict[str, float] | None = None, port: int = 0,
               timeout_s: float = 15.0, autopilot: str = "px4", vehicles: int = 1,
               spacing_m: float | None = None) -> SitlProcess:
    """Start the simulator on loopback (`port` 0: a free one) with the `autopilot`
    personality ("px4" or "ardupilot"), `vehicles` of them (system ids 1..vehicles, homes
    `spacing_m` apart eastwards, the simulator's default if None); LinkError if it does not
    come up."""
    command = [sys.executable, "-m", "sitl", "--speed", f"{speed:g}",
               "--mavlink", f"udpin://127.0.0.1:{port}", "--seed", str(seed)]
    if autopilot != "px4":
        command += ["--autopilot", autopilot]
    if vehicles != 1:
        command += ["--vehicles", str(vehicles)]
    if spacing_m is not None:
        command += ["--spacing", f"{spacing_m!r}"]
    if home is not None:
        command += ["--home", f"{home.lat_deg!r},{home.lon_deg!r},{home.alt_m!r}"]
    if wind_ned_m_s is not None:
        command += ["--wind", ",".join(f"{w:g}" for w in wind_ned_m_s)]
    if gusts_m_s:
        command += ["--gusts", f"{gusts_m_s:g}"]
    for name, value in (params or {}).items():
        command += ["--param", f"{name}={value:g}"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert process.stdout is not None
    ready, _, _ = select.select([process.stdout], [], [], timeout_s)
    line = process.stdout.readline() if ready else ""
    match = _PORT.search(line)
    if not match:
        process.kill()
        _, err = process.communicate(timeout=5.0)
        raise LinkError(f"the simulator did not start: {(err or line).strip() or 'no output'}")
    return SitlProcess(process, int(match.group(1)))


def vehicle_params_for(plan: Any, autopilot: str = "px4") -> dict[str, float]:
    """Vehicle parameters for `plan` on the `autopilot` personality ("px4": MPC_*;
    "ardupilot": ardupilot_params_for).

    PX4 speed, acceleration and tilt limits (MPC_*) that let the vehicle follow the plan
    with margin, so `fly` need not slow it down, and a take-off at the plan's climb rate.

    PX4's defaults cap the descent at 1.5 m/s; a plan compiled for 2 m/s would be re-timed
    to fit (or, with --no-retime, clipped)."""
    if autopilot == "ardupilot":
        return ardupilot_params_for(plan)
    limits = plan.limits
    return {"MPC_XY_VEL_MAX": max(12.0, 1.25 * limits.horizontal_speed_m_s),
            "MPC_ACC_HOR": max(3.0, 1.25 * limits.effective_horizontal_acceleration_m_s2),
            "MPC_Z_VEL_MAX_UP": max(3.0, 1.25 * limits.vertical_speed_m_s),
            "MPC_Z_VEL_MAX_DN": max(1.5, 1.25 * limits.vertical_speed_m_s),
            "MPC_TILTMAX_AIR": max(45.0, limits.tilt_max_deg + 10.0),
            # take off as fast as the plan climbs (PX4's default is 1.5 m/s)
            "MPC_TKO_SPEED": max(1.5, limits.vertical_speed_m_s)}


def ardupilot_params_for(plan: Any) -> dict[str, float]:
    """The same margins in ArduCopter's parameters and units (cm/s, cm/s², centidegrees),
    within ArduPilot's ranges (AC_WPNav.cpp: WPNAV_SPEED ≤ 2000, WPNAV_SPEED_DN ≤ 500,
    WPNAV_ACCEL ≤ 500; Parameters.cpp: ANGLE_MAX ≤ 8000)."""
    limits = plan.limits
    return {"WPNAV_SPEED": min(2000.0, max(1200.0, 125.0 * limits.horizontal_speed_m_s)),
            "WPNAV_ACCEL": min(500.0, max(300.0, 125.0 * limits.effective_horizontal_acceleration_m_s2)),
            "WPNAV_SPEED_UP": min(1000.0, max(300.0, 125.0 * limits.vertical_speed_m_s)),
            "WPNAV_SPEED_DN": min(500.0, max(150.0, 125.0 * limits.vertical_speed_m_s)),
            "ANGLE_MAX": min(8000.0, max(4500.0, 100.0 * (limits.tilt_max_deg + 10.0)))}


@dataclass(frozen=True)
class DemoResult:
    summary: Any            # FlightSummary
    out_dir: Path
    plan_path: Path
    tlog_path: Path
    plot_path: Path
    summary_path: Path
    uploaded_items: int


def run_demo(out_dir: str | Path, *, speed: float = 5.0, mission_path: str | Path | None = None,
             mode: str = "reference", wind_ned_m_s: tuple[float, float, float] | None = None,
             gusts_m_s: float = 0.0, progress: Callable[[Any], None] | None = None,
             events: Callable[[str], None] | None = None, autopilot: str = "px4") -> DemoResult:
    """Compile, start the simulator, upload, fly, record; write the results to `out_dir`."""
    from mavplan.compiler import compile_mission
    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.mission_client import MissionClient
    from mavplan.link.session import Session
    from mavplan.mission import load_mission
    from mavplan.plan import plan_to_json

    if not speed > 0:
        raise InputError(None, f"--speed must be > 0, got {speed:g}")
    say = events or (lambda _text: None)
    mission_file = Path(mission_path) if mission_path else default_mission_path()
    plan = compile_mission(load_mission(mission_file))
    out = Path(out_dir)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    plan_out = Output(out / f"{plan.name}.mavplan.json", "--out")
    tlog_path = out / f"{plan.name}-{stamp}.tlog"
    summary_path = out / f"{plan.name}-{stamp}.summary.txt"
    plot_path = out / f"{plan.name}-{stamp}.png"
    results = [Output(summary_path, "--out"), Output(summary_path.with_suffix(".json"), "--out"),
               Output(plot_path, "--out")]
    # every output is checked before the first is written and before the simulator starts
    check_outputs([plan_out, Output(tlog_path, "--out", new_only=True), *results],
                  [mission_file], create_folders=True)
    write_outputs([(plan_out, plan_to_json(plan))], [mission_file], create_folders=True)
    plan_path = plan_out.path
    say(f"compiled {mission_file}: {plan.segment_count} segments, {plan.duration_s:.1f} s "
        f"-> {plan_path}")
    with start_sitl(speed=speed, home=plan.home, wind_ned_m_s=wind_ned_m_s,
                    gusts_m_s=gusts_m_s, params=vehicle_params_for(plan, autopilot),
                    autopilot=autopilot) as sitl:
        say(f"simulator running at {speed:g}x on {sitl.url}")
        with Session(sitl.url) as session:
            session.wait_vehicle(timeout_s=10.0)
            items = [item for item in plan.items if item.mission_type == 0]
            uploaded = MissionClient(session).upload(items, home=plan.home) if items else None
            say(f"uploaded and verified {len(items)} mission items")
            summary = fly_plan(session, plan, FlyOptions(mode=mode, tlog_path=tlog_path,
                                                         progress=progress, events=events))
    write_outputs(list(zip(results, ("\n".join(summary.lines()) + "\n", summary.to_json() + "\n",
                                     planned_vs_flown_png(plan, summary.track)))),
                  [mission_file, tlog_path])
    return DemoResult(summary, out, plan_path, tlog_path, plot_path, summary_path,
                      uploaded.item_count if uploaded else 0)


def planned_vs_flown_png(plan: Any, track: np.ndarray | None) -> bytes:
    """Top view and height against time of the plan and the flown track (PNG bytes)."""
    from matplotlib.figure import Figure

    from mavplan.report.plots import png_bytes

    samples = plan.sample(20.0)
    fig = Figure(figsize=(11, 5))
    top, side = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    top.plot(samples.position_ned_m[:, 1], samples.position_ned_m[:, 0], label="planned", lw=2)
    top.plot(plan.waypoints_ned_m[:, 1], plan.waypoints_ned_m[:, 0], "o", label="waypoints")
    side.plot(samples.time_s, -samples.position_ned_m[:, 2], label="planned", lw=2)
    if track is not None and len(track):
        top.plot(track[:, 2], track[:, 1], "--", label="flown")
        side.plot(track[:, 0], -track[:, 3], "--", label="flown")
    top.set_xlabel("east (m)")
    top.set_ylabel("north (m)")
    top.set_aspect("equal", adjustable="datalim")
    top.set_title(f"{plan.name}: planned vs flown")
    side.set_xlabel("plan time (s)")
    side.set_ylabel("height above home (m)")
    for ax in (top, side):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best")
    fig.tight_layout()
    return png_bytes(fig)


def format_figures(summary: Any) -> str:
    """One line of the headline figures (for the README and test output)."""
    worst = summary.max_waypoint_miss_m
    return (f"RMS tracking {summary.rms_tracking_error_m:.3f} m, max "
            f"{summary.max_tracking_error_m:.3f} m, worst waypoint miss "
            f"{worst if math.isfinite(worst) else float('nan'):.3f} m, energy "
            f"{summary.energy_m2_s3:.1f} m^2/s^3, {summary.duration_s:.1f} s plan in "
            f"{summary.wall_duration_s:.1f} s wall")

"""Fly compiled missions against the built-in simulator (a child process) at speed ≥ 5."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from mavplan.compiler import compile_mission
from mavplan.demo import SitlProcess, format_figures, run_demo, start_sitl, vehicle_params_for
from mavplan.link.fly import FlyOptions, fly_plan
from mavplan.link.session import Session
from mavplan.mission import load_mission
from mavplan.mission.geodesy import geodetic_to_ned, ned_to_geodetic
from mavplan.mission.model import GeodeticPoint
from mavplan.plan import load_plan

SPEED = 5.0

SHORT_MISSION = """
name: wind-box
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
frame: local
waypoints:
  - {north_m: 0, east_m: 0, alt_m: 10}
  - {north_m: 40, east_m: 0, alt_m: 15}
  - {north_m: 40, east_m: 40, alt_m: 15}
limits: {horizontal_speed_m_s: 8.0, vertical_speed_m_s: 2.0,
         horizontal_acceleration_m_s2: 4.0, vertical_acceleration_m_s2: 3.0}
end: hold
"""


class SitlFlights:
    """Starts one simulator per flight and always stops it."""

    def __init__(self, tmp_path: Path) -> None:
        self.tmp_path = tmp_path
        self.started: list[SitlProcess] = []

    def start(self, plan, *, speed: float = SPEED, **kwargs) -> SitlProcess:
        sitl = start_sitl(speed=speed, params=vehicle_params_for(plan), **kwargs)
        self.started.append(sitl)
        return sitl

    def fly(self, plan, *, speed: float = SPEED, mode: str = "reference",
            wind: tuple[float, float, float] | None = None, gusts: float = 0.0,
            home: GeodeticPoint | None = None, **options):
        sitl = self.start(plan, speed=speed, wind_ned_m_s=wind, gusts_m_s=gusts,
                          home=home or plan.home)
        tlog = self.tmp_path / f"{plan.name}-{mode}-{len(self.started)}.tlog"
        try:
            with Session(sitl.url) as session:
                summary = fly_plan(session, plan, FlyOptions(mode=mode, tlog_path=tlog, **options))
        finally:
            sitl.stop()
        return summary

    def close(self) -> None:
        for sitl in self.started:
            sitl.stop()


@pytest.fixture
def flights(tmp_path):
    runner = SitlFlights(tmp_path)
    try:
        yield runner
    finally:
        runner.close()


def tlog_counts(path: str) -> dict[str, int]:
    """Message counts of a tlog read with pymavlink (the reference reader)."""
    log = mavutil.mavlink_connection(path, dialect="common")
    counts: dict[str, int] = {}
    while (message := log.recv_msg()) is not None:
        counts[message.get_type()] = counts.get(message.get_type(), 0) + 1
    return counts


def check_tracked_within_10_cm(plan, summary, speed: float) -> None:
    print(f"\n{plan.name} at {speed:g}x, no wind: {format_figures(summary)}")
    print("  waypoint misses (m):", " ".join(f"{m:.3f}" for m in summary.waypoint_miss_m))
    assert summary.completed, summary.message
    assert summary.vehicle_clock_rate == pytest.approx(speed, rel=0.02)
    assert summary.duration_s == pytest.approx(plan.duration_s, abs=0.1)
    assert summary.rms_tracking_error_m <= 0.10
    assert len(summary.waypoint_miss_m) == len(plan.mission_waypoint_index)
    assert max(summary.waypoint_miss_m) <= 0.2
    # Energy of what was commanded matches the plan's exact ∫‖a‖²dt (reference mode).
    assert summary.energy_m2_s3 == pytest.approx(plan.metrics.energy_m2_s3, rel=0.02)
    counts = tlog_counts(summary.tlog_path)
    assert counts["SET_POSITION_TARGET_LOCAL_NED"] == summary.setpoints_sent
    assert counts["LOCAL_POSITION_NED"] > 0.9 * summary.track_samples


def test_demo_flies_the_paper_mission_within_10_cm_and_writes_its_results(tmp_path,
                                                                          missions_dir) -> None:
    events: list[str] = []
    result = run_demo(tmp_path / "demo", speed=SPEED,
                      mission_path=missions_dir / "paper_three_sections.yaml",
                      events=events.append)
    plan = load_plan(result.plan_path)
    check_tracked_within_10_cm(plan, result.summary, SPEED)
    assert result.uploaded_items == len(plan.items)
    assert any("uploaded and verified" in e for e in events)
    assert result.plot_path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "tracking error RMS" in result.summary_path.read_text()
    saved = json.loads(result.summary_path.with_suffix(".json").read_text())
    assert saved["outcome"] == "completed" and len(saved["waypoint_miss_m"]) == 10
    # fly waits for the landing, so the tlog holds it
    assert result.summary.message.startswith("plan flown, vehicle in land; landed and "
                                             "disarmed ")


def test_campus_loop_is_tracked_within_10_cm_without_wind(flights, missions_dir) -> None:
    """The vehicle's home is 5 m from the plan's: the plan is flown where it was planned."""
    speed = 6.0
    plan = compile_mission(load_mission(missions_dir / "campus_loop.waypoints"))
    home = plan.home
    vehicle_home = GeodeticPoint(*ned_to_geodetic(4.0, 3.0, 0.0, home))
    summary = flights.fly(plan, speed=speed, home=vehicle_home)
    check_tracked_within_10_cm(plan, summary, speed)
    # GLOBAL_POSITION_INT, taken back to the plan's home, agrees with the mapped track.
    log = mavutil.mavlink_connection(summary.tlog_path, dialect="common")
    fixes = []
    while (m := log.recv_match(type="GLOBAL_POSITION_INT")) is not None:
        fixes.append((m.time_boot_ms / 1000.0, m.lat / 1e7, m.lon / 1e7, m.alt / 1000.0))
    t, lat, lon, alt = np.asarray(fixes).T
    north, east, down = geodetic_to_ned(lat, lon, alt, home)
    track = summary.track
    inside = (track[:, 0] > 0) & (track[:, 0] < plan.duration_s)
    when = track[inside, 0] + summary.plan_start_vehicle_s
    offset = np.hypot(np.interp(when, t, north) - track[inside, 1],
                      np.interp(when, t, east) - track[inside, 2])
    assert np.percentile(offset, 95) < 0.15    # GLOBAL_POSITION_INT is in 1e-7 deg (1 cm)


def test_wind_and_gusts_reference_against_guidance(flights, tmp_path) -> None:
    path = tmp_path / "wind-box.yaml"
    path.write_text(SHORT_MISSION)
    plan = compile_mission(load_mission(path))
    wind = (3.0, 4.0, 0.0)  # 5 m/s from the south-west
    figures = {}
    for mode in ("reference", "guidance"):
        summary = flights.fly(plan, mode=mode, wind=wind, gusts=7.7, replan_threshold_m=0.5)
        figures[mode] = summary
        print(f"\n5 m/s wind + gusts (W20 7.7 m/s), {mode}: {format_figures(summary)}"
              f"; re-plans {len(summary.replans)}")
        assert summary.completed, summary.message
        assert math.isfinite(summary.rms_tracking_error_m)
        assert max(summary.waypoint_miss_m) < 2.0
    reference, guidance = figures["reference"], figures["guidance"]
    print(f"guidance / reference RMS tracking error: "
          f"{guidance.rms_tracking_error_m / reference.rms_tracking_error_m:.2f}")
    # The optimal law corrects towards the reference: never much worse than feed-forward.
    assert guidance.rms_tracking_error_m <= 1.5 * reference.rms_tracking_error_m + 0.05

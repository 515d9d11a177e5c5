"""`fly` of a plan that ends in LAND keeps recording until the vehicle has landed and
disarmed (bounded); `wait_landed=False` (`--no-wait-landed`) stops at the LAND command."""

from __future__ import annotations

from pathlib import Path

from mavplan.compiler import compile_mission
from mavplan.demo import start_sitl, vehicle_params_for
from mavplan.link.fly import FlyOptions, fly_plan
from mavplan.link.session import Session
from mavplan.mission import load_mission
from mavplan.report.flight import extract_flight, scan_for_report
from mavplan.report.summary import summarise

HOP = """
name: hop
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
frame: local
waypoints:
  - {north_m: 0, east_m: 0, alt_m: 6}
  - {north_m: 15, east_m: 0, alt_m: 6}
limits: {horizontal_speed_m_s: 6.0, vertical_speed_m_s: 2.0,
         horizontal_acceleration_m_s2: 3.0, vertical_acceleration_m_s2: 2.0}
end: land
"""


def _fly(tmp_path: Path, name: str, **options: object):  # type: ignore[no-untyped-def]
    (tmp_path / "hop.yaml").write_text(HOP)
    plan = compile_mission(load_mission(tmp_path / "hop.yaml"))
    tlog = tmp_path / f"{name}.tlog"
    with start_sitl(speed=8.0, home=plan.home, params=vehicle_params_for(plan)) as sitl:
        with Session(sitl.url) as session:
            summary = fly_plan(session, plan, FlyOptions(tlog_path=tlog, **options))
    flight = extract_flight(scan_for_report(tlog))
    return summary, flight, summarise(flight, str(tlog))


def test_the_log_holds_the_landing(tmp_path: Path) -> None:
    summary, flight, report = _fly(tmp_path, "waited")
    assert summary.completed, summary.message
    assert "plan flown, vehicle in land; landed and disarmed" in summary.message
    assert [a["armed"] for a in report["arming"]] == [False, True, False]
    # the last position logged is on the ground, and the timestamps never went back
    assert abs(flight.track.altitude_rel_m[-1]) < 0.3
    assert report["link"]["backward_jumps"] == 0
    assert "LAND" in report["modes_seen"]
    # PX4's Hold after the disarm is the vehicle's own, not an uncommanded failsafe
    assert not any("not commanded" in text for text in summary.failsafes), summary.failsafes


def test_no_wait_landed_stops_at_the_land_command(tmp_path: Path) -> None:
    summary, flight, report = _fly(tmp_path, "quick", wait_landed=False)
    assert summary.completed, summary.message
    assert summary.message == "plan flown, vehicle in land"
    # still armed and in the air when the log ends
    assert report["arming"][-1]["armed"] is True
    assert flight.track.altitude_rel_m[-1] > 3.0
    assert report["link"]["backward_jumps"] == 0


def test_a_landing_that_takes_too_long_ends_the_wait(tmp_path: Path) -> None:
    summary, flight, _ = _fly(tmp_path, "bounded", landed_timeout_s=1.0)
    assert summary.completed, summary.message
    assert summary.message.endswith("not landed and disarmed within 1 s: stopped waiting "
                                    "(and recording)")


def test_a_restart_while_landing_is_a_restart_not_a_landing(tmp_path: Path) -> None:
    """The simulator is killed and started anew on the same port once fly waits for the
    landing: the new vehicle is disarmed on the ground, which must not pass for a landing."""
    import sys

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    from reliability_rig import start_vehicle

    (tmp_path / "hop.yaml").write_text(HOP)
    plan = compile_mission(load_mission(tmp_path / "hop.yaml"))
    vehicles = [start_vehicle(plan, speed=8.0, seed=3)]
    try:
        def event(text: str) -> None:
            if text.startswith("waiting for the vehicle to land"):
                vehicles[0].kill()
                vehicles.append(start_vehicle(plan, speed=8.0, seed=3,
                                              port=vehicles[0].ports[0]))
        with Session(vehicles[0].url()) as session:
            summary = fly_plan(session, plan, FlyOptions(events=event))
    finally:
        for vehicle in vehicles:
            vehicle.stop()
    assert len(vehicles) == 2
    assert summary.outcome == "vehicle restarted", summary.message
    assert "landed and disarmed" not in summary.message

"""`mavplan report --plan` on a tlog written by `fly` against the built-in simulator agrees with
the flight's own summary."""

from __future__ import annotations


import pytest

from mavplan.compiler import compile_mission
from mavplan.demo import start_sitl, vehicle_params_for
from mavplan.link.fly import FlyOptions, fly_plan
from mavplan.link.session import Session
from mavplan.mission import load_mission
from mavplan.plan import save_plan
from mavplan.report.build import build_report
from mavplan.tlog import Tlog

BOX = """
name: box
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
frame: local
waypoints:
  - {north_m: 0, east_m: 0, alt_m: 5}
  - {north_m: 25, east_m: 0, alt_m: 8}
  - {north_m: 25, east_m: 25, alt_m: 8}
  - {north_m: 0, east_m: 25, alt_m: 6}
limits: {horizontal_speed_m_s: 8.0, vertical_speed_m_s: 2.0,
         horizontal_acceleration_m_s2: 4.0, vertical_acceleration_m_s2: 3.0}
end: hold
"""


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    folder = tmp_path_factory.mktemp("fly")
    (folder / "box.yaml").write_text(BOX)
    plan = compile_mission(load_mission(folder / "box.yaml"))
    save_plan(plan, folder / "box.mavplan.json")
    with start_sitl(speed=8.0, home=plan.home, params=vehicle_params_for(plan)) as sitl:
        with Session(sitl.url) as session:
            summary = fly_plan(session, plan, FlyOptions(tlog_path=folder / "box.tlog"))
    return folder, plan, summary


def test_report_matches_the_flight_summary(flown) -> None:  # type: ignore[no-untyped-def]
    folder, plan, summary = flown
    assert summary.completed
    report = build_report(folder / "box.tlog", folder / "report",
                          plan_path=folder / "box.mavplan.json")
    p = report["plan"]
    assert p["alignment"] == "setpoints (vehicle clock)"
    assert p["samples"] == pytest.approx(summary.track_samples, abs=2)
    assert p["rms_tracking_error_m"] == pytest.approx(summary.rms_tracking_error_m, abs=0.01)
    assert p["max_tracking_error_m"] == pytest.approx(summary.max_tracking_error_m, abs=0.01)
    assert p["waypoint_miss_m"] == pytest.approx(list(summary.waypoint_miss_m), abs=0.01)
    assert report["vehicle"]["autopilot"] == "MAV_AUTOPILOT_PX4"
    assert "OFFBOARD" in report["modes_seen"]
    assert abs(report["flight"]["max_altitude_rel_m"] - 8.0) < 1.0
    assert report["link"]["bad_crc"] == 0 and report["link"]["truncated_tail_bytes"] == 0
    assert report["link"]["backward_jumps"] == 0    # both threads' records in time order
    # Both directions are in the log, told apart by MAVProxy-style link bits.
    tlog = Tlog.open(folder / "box.tlog")
    sent = tlog.rows(["SET_POSITION_TARGET_LOCAL_NED"])
    assert sent.size == summary.setpoints_sent
    assert set((tlog.time_us[sent] & 3).tolist()) == {3}


def test_recorded_setpoints_become_the_flown_plan(flown) -> None:  # type: ignore[no-untyped-def]
    import numpy as np

    from mavplan.tlog.refly import recorded_plan

    folder, plan, summary = flown
    again = recorded_plan(Tlog.open(folder / "box.tlog"))
    assert again.home == plan.home
    assert abs(again.duration_s - plan.duration_s) < 0.5
    # The fitted stream peaks within 5 % of the plan's 4 m/s² (limits = peaks + 10 %).
    assert again.limits.horizontal_acceleration_m_s2 <= 1.1 * 4.0 * 1.05
    np.testing.assert_allclose(again.evaluate(0.0), plan.evaluate(0.0), atol=0.01)
    np.testing.assert_allclose(again.evaluate(again.duration_s), plan.evaluate(plan.duration_s),
                               atol=0.01)
    ours = again.evaluate(np.linspace(0.0, again.duration_s, 400))
    dense = plan.evaluate(np.linspace(0.0, plan.duration_s, 4000))
    gap = np.min(np.linalg.norm(ours[:, None, :] - dense[None, :, :], axis=2), axis=1)
    assert gap.max() < 0.05


def test_replay_setpoints_refly_through_fly(flown) -> None:  # type: ignore[no-untyped-def]
    from mavplan.cli.main import main

    folder, plan, summary = flown
    # 4x, not 8x: re-flying streams from the tlog on the vehicle clock, and on a loaded machine
    # 400 setpoints per wall second fell behind (0.6 m RMS once in a full suite run)
    sitl = start_sitl(speed=4.0, home=plan.home, params=vehicle_params_for(plan))
    try:
        status = main(["replay", str(folder / "box.tlog"), "--to", sitl.url, "--setpoints",
                       "--record", str(folder / "refly.tlog"), "--quiet"])
    finally:
        sitl.stop()
    assert status == 0
    report = build_report(folder / "refly.tlog", folder / "refly_report",
                          plan_path=folder / "box.mavplan.json", plots_wanted=False)
    p = report["plan"]
    assert p["alignment"] == "setpoints (vehicle clock)"
    assert p["rms_tracking_error_m"] < 0.15
    assert max(p["waypoint_miss_m"]) < 0.3
    assert "OFFBOARD" in report["modes_seen"]
    assert main(["replay", str(folder / "box.tlog"), "--to", sitl.url, "--setpoints",
                 "--speed", "2"]) == 2

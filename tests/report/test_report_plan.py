"""`mavplan report --plan`: alignment, tracking error and miss distances on logs of known flights."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from mavplan.cli.main import main
from mavplan.compiler import compile_mission
from mavplan.mission import load_mission
from mavplan.plan import Plan, save_plan
from mavplan.report.build import build_report
from mavplan.tlog import TlogWriter

LOG_START_US = 1_750_000_000_000_000
PX4_OFFBOARD = 6 << 16


# A loop near PX4 SITL's home: take-off, DO_CHANGE_SPEED, five waypoints (one 2 s hold),
# LOITER_TIME, RTL.
MISSION = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t15.0\t1
2\t0\t3\t178\t1\t5\t-1\t0\t0\t0\t0\t1
3\t0\t3\t16\t0\t0\t0\t0\t47.3981917\t8.5453291\t20.0\t1
4\t0\t3\t16\t0\t0\t0\t0\t47.3987313\t8.5457265\t25.0\t1
5\t0\t3\t16\t2\t0\t0\t0\t47.3988213\t8.5467861\t25.0\t1
6\t0\t3\t16\t0\t0\t0\t0\t47.3982816\t8.5473160\t25.0\t1
7\t0\t3\t16\t0\t0\t0\t0\t47.3976521\t8.5469186\t20.0\t1
8\t0\t3\t19\t5\t0\t0\t0\t47.3974722\t8.5461238\t15.0\t1
9\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""


@pytest.fixture(scope="module")
def plan(tmp_path_factory: pytest.TempPathFactory) -> Plan:
    path = tmp_path_factory.mktemp("mission") / "loop.waypoints"
    path.write_text(MISSION)
    return compile_mission(load_mission(path))


def _flight_log(path: Path, plan: Plan, *, start_s: float, east_offset_m: float = 0.0,
                lag_s: float = 0.0, setpoints: bool = False,
                local_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
    """A PX4 quad that flies `plan` starting `start_s` into the log, `lag_s` behind it.

    Telemetry at 10 Hz (GLOBAL_POSITION_INT, LOCAL_POSITION_NED), heartbeat 1 Hz, and with
    `setpoints` the 50 Hz SET_POSITION_TARGET_LOCAL_NED stream a GCS would send."""
    vehicle = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = apm.MAVLink(None, srcSystem=255, srcComponent=190)
    home = plan.home
    boot_offset_s = 100.0  # the vehicle booted 100 s before the log started
    log_s = np.arange(int((start_s + plan.duration_s + 3.0) * 50)) / 50.0
    flown_t = log_s - start_s - lag_s
    tau = np.clip(flown_t, 0.0, plan.duration_s)
    p = plan.evaluate(tau, 0) + np.array([0.0, east_offset_m, 0.0])
    v = plan.evaluate(tau, 1) * ((flown_t > 0) & (flown_t < plan.duration_s))[:, None]
    lat, lon, alt = pymap3d.ned2geodetic(p[:, 0], p[:, 1], p[:, 2], home.lat_deg, home.lon_deg,
                                         home.alt_m)
    q = p + np.asarray(local_offset)
    s = plan.evaluate(np.clip(log_s - start_s, 0.0, plan.duration_s), 0) + np.asarray(local_offset)
    with TlogWriter(path) as log:
        for k, ls in enumerate(log_s.tolist()):
            t_us = LOG_START_US + int(round(ls * 1e6))
            boot_ms = int(round((ls + boot_offset_s) * 1000))
            if k % 50 == 0:
                hb = vehicle.heartbeat_encode(2, 12, 1 | 128, PX4_OFFBOARD, 4)
                log.write(bytes(hb.pack(vehicle)), t_us)
            if k % 5 == 0:
                vi = (v[k] * 100).astype(int).tolist()
                gpi = vehicle.global_position_int_encode(
                    boot_ms, int(round(lat[k] * 1e7)), int(round(lon[k] * 1e7)),
                    int(alt[k] * 1000), int(-p[k, 2] * 1000), *vi, 0)
                log.write(bytes(gpi.pack(vehicle)), t_us)
                lpn = vehicle.local_position_ned_encode(boot_ms, *q[k].tolist(), *v[k].tolist())
                log.write(bytes(lpn.pack(vehicle)), t_us + 1)
            if setpoints and ls >= start_s - 1.0:
                msg = gcs.set_position_target_local_ned_encode(boot_ms, 1, 1, 1, 0b110111111000,
                                                               *s[k].tolist(), 0, 0, 0, 0, 0, 0,
                                                               0, 0)
                log.write(bytes(msg.pack(gcs)), t_us + 2, outgoing=True)


def test_track_fit_finds_start_and_offset(tmp_path: Path, plan: Plan) -> None:
    log = tmp_path / "auto.tlog"
    _flight_log(log, plan, start_s=7.3, east_offset_m=0.5)
    report = build_report(log, tmp_path / "r", plan_path=_saved(plan, tmp_path))
    p = report["plan"]
    assert p["alignment"] == "track fit"
    assert abs(p["t0_s"] - 7.3) < 0.05
    assert abs(p["rms_tracking_error_m"] - 0.5) < 0.05
    # A track shifted 0.5 m sideways passes each waypoint within 0.5 m (closer at turns).
    assert all(0.0 <= m <= 0.52 for m in p["waypoint_miss_m"])
    assert sum(m > 0.45 for m in p["waypoint_miss_m"]) >= 3
    for key in ("plan_track", "tracking_error", "waypoint_miss", "acceleration", "track"):
        assert (tmp_path / "r" / f"{key}.png").stat().st_size > 10_000


def _saved(plan: Plan, folder: Path) -> Path:
    path = folder / "flight.mavplan.json"
    if not path.exists():
        save_plan(plan, path)
    return path


def test_setpoint_alignment_on_vehicle_clock(tmp_path: Path, plan: Plan,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "fly.tlog"
    _flight_log(log, plan, start_s=4.0, lag_s=0.4, setpoints=True, local_offset=(3.0, -2.0, 0.5))
    plan_file = _saved(plan, tmp_path)
    assert main(["report", str(log), "--plan", str(plan_file), "-o", str(tmp_path / "o"),
                 "--json", "--no-plots"]) == 0
    p = json.loads(capsys.readouterr().out)["plan"]
    assert p["alignment"] == "setpoints (vehicle clock)"
    assert abs(p["t0_s"] - 4.0) < 0.02
    # Flying 0.4 s late: the error is the plan's own displacement over 0.4 s.
    tau = np.arange(0.0, plan.duration_s, 0.1)
    lagged = np.linalg.norm(plan.evaluate(np.clip(tau - 0.4, 0, None), 0) - plan.evaluate(tau, 0),
                            axis=1)
    assert abs(p["max_tracking_error_m"] - lagged.max()) < 0.1
    assert abs(p["rms_tracking_error_m"] - math.sqrt(np.mean(lagged ** 2))) < 0.1
    assert max(p["waypoint_miss_m"]) < 0.5


def test_a_flight_of_the_plan_re_timed_by_fly_is_compared_with_the_re_timed_plan(
        tmp_path: Path, plan: Plan, capsys: pytest.CaptureFixture[str]) -> None:
    """`fly` slowed the plan down 1.3× to fit its vehicle; the report is given the plan file
    as compiled and finds the factor from the setpoints."""
    from mavplan.plan_retime import retime_plan
    log = tmp_path / "retimed.tlog"
    _flight_log(log, retime_plan(plan, 1.3), start_s=4.0, setpoints=True,
                local_offset=(3.0, -2.0, 0.5))
    assert main(["report", str(log), "--plan", str(_saved(plan, tmp_path)), "-o",
                 str(tmp_path / "o"), "--json", "--no-plots"]) == 0
    p = json.loads(capsys.readouterr().out)["plan"]
    assert p["alignment"] == "setpoints (vehicle clock), plan re-timed ×1.300"
    assert abs(p["time_scale"] - 1.3) < 1e-5
    assert abs(p["t0_s"] - 4.0) < 0.02
    assert abs(p["duration_s"] - 1.3 * plan.duration_s) < 1e-6
    assert p["rms_tracking_error_m"] < 0.01 and max(p["waypoint_miss_m"]) < 0.05


def test_bad_plan_file_is_an_input_error(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         plan: Plan) -> None:
    log = tmp_path / "auto.tlog"
    _flight_log(log, plan, start_s=1.0)
    bad = tmp_path / "bad.mavplan.json"
    bad.write_text("{not json")
    assert main(["report", str(log), "--plan", str(bad), "-o", str(tmp_path / "x")]) == 2
    assert "bad.mavplan.json" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def _moved(plan_text: str, dlat_deg: float, *, home_too: bool) -> str:
    """The mission with every waypoint (and with `home_too` its home) moved north."""
    lines = plan_text.splitlines()
    out = [lines[0]]
    for line in lines[1:]:
        cells = line.split("\t")
        if float(cells[8]) != 0.0 and (home_too or cells[0] != "0"):
            cells[8] = f"{float(cells[8]) + dlat_deg:.7f}"
        out.append("\t".join(cells))
    return "\n".join(out) + "\n"


def _plan_file(tmp_path: Path, text: str, name: str) -> Path:
    mission = tmp_path / f"{name}.waypoints"
    mission.write_text(text)
    path = tmp_path / f"{name}.mavplan.json"
    save_plan(compile_mission(load_mission(mission)), path)
    return path


def test_a_plan_for_another_site_is_refused_and_nothing_written(
        tmp_path: Path, plan: Plan, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "auto.tlog"
    _flight_log(log, plan, start_s=2.0)
    far = _plan_file(tmp_path, _moved(MISSION, 30.0, home_too=True), "far")   # 3 300 km north
    assert main(["report", str(log), "--plan", str(far), "-o", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "far.mavplan.json: not this flight's plan: its home is" in err[0]
    assert " km from the log's home (47.397742, 8.545594)" in err[0]
    assert not (tmp_path / "x").exists()


def test_a_plan_at_the_same_home_that_the_flight_never_followed_is_refused(
        tmp_path: Path, plan: Plan, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "auto.tlog"
    _flight_log(log, plan, start_s=2.0)
    other = _plan_file(tmp_path, _moved(MISSION, 0.01, home_too=False), "other")   # 1.1 km off
    assert main(["report", str(log), "--plan", str(other), "-o", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not this flight's plan: the flight stays" in err[0]
    assert not (tmp_path / "x").exists()


def test_a_home_a_little_off_and_a_partial_flight_are_warned_about(
        tmp_path: Path, plan: Plan, capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "short.tlog"
    _flight_log(log, plan, start_s=2.0)
    near = _plan_file(tmp_path, _moved(MISSION, 0.0003, home_too=True), "near")   # 33 m north
    assert main(["report", str(log), "--plan", str(near), "-o", str(tmp_path / "o"),
                 "--json", "--no-plots"]) == 0
    captured = capsys.readouterr()
    warnings = json.loads(captured.out)["plan"]["warnings"]
    assert len(warnings) == 1 and warnings[0].startswith("the plan's home is 33 m from")
    assert captured.err.strip() == f"mavplan: warning: {near}: {warnings[0]}"
    # a log that stops halfway through the plan
    data = log.read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[: len(data) * 2 // 5])
    report = build_report(cut, tmp_path / "c", plan_path=_saved(plan, tmp_path),
                          plots_wanted=False)
    [warning] = report["plan"]["warnings"]
    assert warning.startswith("the log covers only ") and "of the plan's" in warning
    assert "- Warning: the log covers only" in (tmp_path / "c" / "summary.md").read_text()
    # the plan of this flight: no warning at all
    report = build_report(log, tmp_path / "ok", plan_path=_saved(plan, tmp_path),
                          plots_wanted=False)
    assert report["plan"]["warnings"] == []

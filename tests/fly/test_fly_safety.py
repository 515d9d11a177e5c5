"""Safety stops and clear errors: Ctrl-C, a simulator killed mid-flight, refusals, bad input."""

from __future__ import annotations

import re
import select
import signal
import socket
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil

from mavplan.cli.main import main
from mavplan.compiler import compile_mission
from mavplan.demo import start_sitl, vehicle_params_for
from mavplan.link.commands import CommandError
from mavplan.link.fly import FlyOptions, PreflightError, fly_plan
from mavplan.link.session import Session
from mavplan.mission import load_mission
from mavplan.mission.model import GeodeticPoint
from mavplan.plan import save_plan

SPEED = 10.0
PX4_AUTO_LOITER = (3 << 24) | (4 << 16)


@pytest.fixture(scope="module")
def plan(missions_dir):
    return compile_mission(load_mission(missions_dir / "campus_loop.waypoints"))


def read_tlog(path):
    """Every message of a tlog, read with pymavlink (the reference reader)."""
    log = mavutil.mavlink_connection(str(path), dialect="common")
    messages = []
    while (message := log.recv_msg()) is not None:
        messages.append(message)
    return messages


def test_ctrl_c_stops_streaming_and_commands_hold(plan, tmp_path) -> None:
    plan_path = save_plan(plan, tmp_path / "loop.mavplan.json")
    tlog = tmp_path / "interrupted.tlog"
    with start_sitl(speed=SPEED, home=plan.home, params=vehicle_params_for(plan)) as sitl:
        fly = subprocess.Popen([sys.executable, "-m", "mavplan", "fly", str(plan_path),
                                "--connect", sitl.url, "--tlog", str(tlog)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 30.0
            seen = ""
            while "setpoint-following" not in seen:   # the switch to OFFBOARD
                assert time.monotonic() < deadline, seen
                ready, _, _ = select.select([fly.stderr], [], [], 1.0)
                if ready:
                    seen += fly.stderr.readline()
            time.sleep(0.5)                           # 5 s of plan at 10x
            fly.send_signal(signal.SIGINT)
            out, err = fly.communicate(timeout=15.0)
        finally:
            if fly.poll() is None:
                fly.kill()
    print("\n" + err.strip().splitlines()[-1])
    assert fly.returncode == 130
    assert "interrupted by the user" in err and "commanded to hold" in err
    assert "flight interrupted" in out and str(tlog) in out
    messages = read_tlog(tlog)
    set_mode = [i for i, m in enumerate(messages)
                if m.get_type() == "COMMAND_LONG" and m.command == 176]      # DO_SET_MODE
    hold_request = set_mode[-1]
    assert (messages[hold_request].param2, messages[hold_request].param3) == (4, 3)
    # No setpoint went out after the hold was asked for, and the vehicle shows AUTO.LOITER.
    assert not [m for m in messages[hold_request:]
                if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    beats = [m for m in messages if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1]
    assert beats[-1].custom_mode == PX4_AUTO_LOITER


def test_simulator_killed_mid_flight_ends_with_clear_error_and_readable_tlog(plan, tmp_path) -> None:
    tlog = tmp_path / "killed.tlog"
    sitl = start_sitl(speed=SPEED, home=plan.home, params=vehicle_params_for(plan))
    killed_at: list[float] = []

    def progress(reading) -> None:
        if reading.phase == "flying" and reading.plan_time_s > 2.0 and not killed_at:
            sitl.kill()
            killed_at.append(time.monotonic())

    try:
        with Session(sitl.url) as session:
            summary = fly_plan(session, plan, FlyOptions(tlog_path=tlog, link_timeout_s=1.0,
                                                         progress=progress,
                                                         progress_interval_s=0.05))
    finally:
        sitl.stop()
    assert killed_at, f"the flight never reached plan t = 2 s: {summary.headline}"
    ended_after_s = time.monotonic() - killed_at[0]
    print(f"\n{summary.outcome}: {summary.message} ({ended_after_s:.1f} s after the kill)")
    assert summary.outcome == "link lost"
    assert "no telemetry for 1.0 s of vehicle time" in summary.message
    assert re.search(r"not heard from for 1\.\d s \(wall\)", summary.message)
    # Nothing is commanded to a vehicle the ground station cannot hear.
    assert "the vehicle's own failsafe is in charge" in summary.message
    assert ended_after_s < 1.0 + 1.0     # --link-timeout 1 s, then the summary
    messages = read_tlog(tlog)
    assert len(messages) > 500
    sent = [m for m in messages if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    assert len(sent) == summary.setpoints_sent
    with open(tlog, "rb") as handle:          # whole records only, to the last byte
        data = handle.read()
    assert data[-1 - (len(messages[-1].get_msgbuf()) - 1):] == messages[-1].get_msgbuf()


def test_vehicle_restart_mid_flight_is_reported_and_stops_the_stream(plan, tmp_path) -> None:
    sitls = [start_sitl(speed=SPEED, home=plan.home, params=vehicle_params_for(plan))]

    def progress(reading) -> None:
        if reading.phase == "flying" and reading.plan_time_s > 1.0 and len(sitls) == 1:
            sitls[0].kill()                  # reboot: a new vehicle on the same port
            sitls.append(start_sitl(speed=SPEED, home=plan.home, port=sitls[0].port))

    try:
        with Session(sitls[0].url) as session:
            summary = fly_plan(session, plan, FlyOptions(progress=progress,
                                                         progress_interval_s=0.05))
    finally:
        for sitl in sitls:
            sitl.stop()
    print(f"\n{summary.outcome}: {summary.message}")
    assert len(sitls) == 2
    assert summary.outcome == "vehicle restarted"
    assert "time_boot_ms went back" in summary.message and "stopped streaming" in summary.message


def test_mode_change_by_someone_else_is_a_failsafe_that_stops_the_stream(plan) -> None:
    """Another ground station (system 254) commands LAND mid-flight."""
    with start_sitl(speed=SPEED, home=plan.home, params=vehicle_params_for(plan)) as sitl, \
            Session(sitl.url) as session, Session(sitl.url, system_id=254) as other:
        other.wait_vehicle(5.0)

        def progress(reading) -> None:
            if reading.phase == "flying" and reading.plan_time_s > 1.0 and not done:
                done.append(True)
                other.autopilot.land()

        done: list[bool] = []
        summary = fly_plan(session, plan, FlyOptions(progress=progress, progress_interval_s=0.05))
    print(f"\n{summary.headline}")
    assert summary.outcome == "failsafe"
    assert "mode changed to AUTO.LAND (not commanded)" in summary.failsafes
    assert "stopped streaming" in summary.message
    assert summary.duration_s < 0.5 * plan.duration_s


def test_refuses_a_vehicle_far_from_the_plans_home(plan) -> None:
    away = GeodeticPoint(plan.home.lat_deg + 0.01, plan.home.lon_deg, plan.home.alt_m)  # 1.1 km
    with start_sitl(speed=SPEED, home=away) as sitl, Session(sitl.url) as session:
        with pytest.raises(PreflightError, match=r"11\d\d m from the plan's home.*--force"):
            fly_plan(session, plan, FlyOptions(connect_timeout_s=10.0))


def test_refuses_a_vehicle_already_flying_a_mission(plan) -> None:
    from mavplan.link.mission_client import MissionClient
    with start_sitl(speed=SPEED, home=plan.home) as sitl, Session(sitl.url) as session:
        session.wait_vehicle(5.0)
        MissionClient(session).upload([i for i in plan.items if i.mission_type == 0],
                                      home=plan.home)
        deadline = time.monotonic() + 5.0
        while True:   # the simulated GPS needs a moment after boot before arming is allowed
            try:
                session.autopilot.arm()
                break
            except CommandError:
                assert time.monotonic() < deadline
                time.sleep(0.1)
        session.autopilot.start_mission()
        with pytest.raises(PreflightError, match=r"already flying \(armed, mode mission\)"):
            fly_plan(session, plan, FlyOptions())


def test_bad_plan_file_is_one_line_and_exit_2(tmp_path, capsys) -> None:
    bad = tmp_path / "broken.mavplan.json"
    bad.write_text("{ not a plan")
    status = main(["fly", str(bad), "--connect", "udpout://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mavplan: error: ") and str(bad) in lines[0]
    assert "Traceback" not in err and not list(tmp_path.glob("*.tlog"))
    assert main(["fly", str(tmp_path / "missing.json")]) == 2
    assert "No such file" in capsys.readouterr().err


def test_wrong_endpoint_is_a_clear_error_within_the_timeout(plan, tmp_path, capsys) -> None:
    plan_path = save_plan(plan, tmp_path / "loop.mavplan.json")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]          # a port where nothing answers
    started = time.monotonic()
    status = main(["fly", str(plan_path), "--connect", f"udpout://127.0.0.1:{port}",
                   "--connect-timeout", "1.5", "--tlog", str(tmp_path / "none.tlog")])
    elapsed = time.monotonic() - started
    lines = capsys.readouterr().err.strip().splitlines()
    print("\n" + lines[-1], f"({elapsed:.1f} s)")
    assert status == 1
    assert len(lines) == 1 and "no vehicle heartbeat" in lines[0] and str(port) in lines[0]
    assert 1.5 <= elapsed < 1.5 + 1.0

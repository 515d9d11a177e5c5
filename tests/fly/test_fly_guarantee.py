"""Nothing escapes `fly` after arming: a failure in the air ends in the safe stop and a one-line
report, and plan figures that would fail in the air are refused before anything is armed."""

from __future__ import annotations

import json
import math
import time
from dataclasses import replace

import pytest
from pymavlink import mavutil

import mavplan.link.fly
from mavplan.cli.main import main
from mavplan.compiler import compile_mission
from mavplan.demo import start_sitl, vehicle_params_for
from mavplan.errors import InputError
from mavplan.link.autopilot import FlightMode
from mavplan.link.fly import FlyOptions, fly_plan
from mavplan.link.plan_source import PlanSource
from mavplan.link.session import Session
from mavplan.mission import load_mission
from mavplan.mission.model import Weights
from mavplan.plan import save_plan

SPEED = 5.0
FAIL_AT_S = 2.0   # plan seconds into the flight
MISSION = """
name: short-box
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
frame: local
waypoints:
  - {north_m: 0, east_m: 0, alt_m: 8}
  - {north_m: 30, east_m: 0, alt_m: 10}
  - {north_m: 30, east_m: 30, alt_m: 10}
limits: {horizontal_speed_m_s: 6.0, vertical_speed_m_s: 2.0,
         horizontal_acceleration_m_s2: 3.0, vertical_acceleration_m_s2: 3.0}
end: land
"""


@pytest.fixture(scope="module")
def plan(tmp_path_factory):
    path = tmp_path_factory.mktemp("mission") / "short-box.yaml"
    path.write_text(MISSION)
    return compile_mission(load_mission(path))


class FailingSource(PlanSource):
    """The real plan source, raising once the plan has flown FAIL_AT_S seconds (a fault of
    the ground station in the streamer thread)."""

    def __call__(self, vehicle_s: float):
        if self.plan_time_s(vehicle_s) >= FAIL_AT_S:
            raise RuntimeError(f"injected at plan t = {FAIL_AT_S:g} s")
        return super().__call__(vehicle_s)


def vehicle_after(url: str, vehicle_s: float = 3.0) -> tuple[set[FlightMode], list, bool]:
    """Watch the vehicle for `vehicle_s` of its time from a fresh ground station: the modes
    its HEARTBEATs show, its LOCAL_POSITION_NED samples, and whether it was last armed."""
    modes, positions = set(), []
    with Session(url) as session:
        session.wait_vehicle(5.0)
        deadline = time.monotonic() + vehicle_s / SPEED + 2.0
        with session.subscribe("HEARTBEAT", "LOCAL_POSITION_NED") as messages:
            while time.monotonic() < deadline:
                message = messages.get(deadline - time.monotonic() + 0.1)
                if message.get_type() == "HEARTBEAT":
                    modes.add(session.autopilot.decode_mode(message.base_mode,
                                                            message.custom_mode))
                else:
                    positions.append(message)
                if positions and positions[-1].time_boot_ms - positions[0].time_boot_ms > \
                        vehicle_s * 1000:
                    break
        armed = session.autopilot.is_armed()
    return modes, positions, armed


def assert_held_or_landing(url: str, tlog) -> None:
    """The vehicle ends in hold (hovering where it stopped) or land, from its HEARTBEATs, and
    no setpoint left the ground station after it asked for that."""
    modes, positions, armed = vehicle_after(url)
    assert modes <= {FlightMode.HOLD, FlightMode.LAND}, modes
    if modes == {FlightMode.HOLD}:
        assert armed
        last = positions[-1]
        assert math.hypot(last.vx, last.vy, last.vz) < 0.5       # braked and hovering
        assert max(abs(p.z - last.z) for p in positions) < 0.5    # at its height
    else:   # landing: it comes down and disarms (bounded by the descent from ≤ 10 m)
        deadline = time.monotonic() + 40.0 / SPEED
        while armed and time.monotonic() < deadline:
            _, _, armed = vehicle_after(url, 2.0)
        assert not armed
    log = mavutil.mavlink_connection(str(tlog), dialect="common")
    messages = list(iter(log.recv_msg, None))
    set_mode = [i for i, m in enumerate(messages)
                if m.get_type() == "COMMAND_LONG" and m.command == 176]   # DO_SET_MODE
    assert not [m for m in messages[set_mode[-1]:]
                if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]


def test_a_fault_in_the_streamer_after_take_off_ends_in_hold_and_one_line(
        plan, tmp_path, capsys, monkeypatch) -> None:
    plan_path, tlog = save_plan(plan, tmp_path / "box.mavplan.json"), tmp_path / "fault.tlog"
    monkeypatch.setattr(mavplan.link.fly, "PlanSource", FailingSource)
    with start_sitl(speed=SPEED, home=plan.home, params=vehicle_params_for(plan)) as sitl:
        status = main(["fly", str(plan_path), "--connect", sitl.url, "--tlog", str(tlog),
                       "--quiet"])
        out, err = capsys.readouterr()
        print("\n" + err + out)
        assert status == 1                                   # a flight failure (README)
        assert "Traceback" not in err + out
        last = err.strip().splitlines()[-1]
        assert last == ("mavplan: aborted: ground station fault (RuntimeError: injected at "
                        "plan t = 2 s); stopped streaming; vehicle commanded to hold")
        assert "flight aborted" in out and str(tlog) in out
        assert_held_or_landing(sitl.url, tlog)


def test_a_fault_in_the_flight_loop_itself_stops_the_stream_and_holds(plan, tmp_path) -> None:
    tlog = tmp_path / "loop-fault.tlog"

    def progress(reading) -> None:   # the caller's callback, in the flight's own thread
        if reading.phase == "flying" and reading.plan_time_s >= FAIL_AT_S:
            raise ZeroDivisionError("injected in the progress callback")

    with start_sitl(speed=SPEED, home=plan.home, params=vehicle_params_for(plan)) as sitl:
        with Session(sitl.url) as session:
            summary = fly_plan(session, plan, FlyOptions(tlog_path=tlog, progress=progress,
                                                         progress_interval_s=0.02))
        print(f"\n{summary.headline}")
        assert summary.outcome == "aborted"
        assert summary.message == ("ground station fault (ZeroDivisionError: injected in the "
                                   "progress callback); stopped streaming; vehicle commanded "
                                   "to hold")
        assert FAIL_AT_S <= summary.duration_s < FAIL_AT_S + 1.0
        assert_held_or_landing(sitl.url, tlog)


@pytest.mark.parametrize("change, item", [
    ({"stream_rate_hz": 1e-300}, "stream_rate_hz"), ({"stream_rate_hz": 1e300}, "stream_rate_hz"),
    ({"stream_rate_hz": math.nan}, "stream_rate_hz"), ({"stream_rate_hz": 2.0}, "stream_rate_hz"),
    ({"weights": Weights(10.0, 100.0, 0.0)}, "weights"),
    ({"weights": Weights(-1.0, 100.0, 1.0)}, "weights")])
def test_figures_that_would_fail_in_the_air_are_refused_before_anything_is_armed(
        plan, tmp_path, change, item) -> None:
    tlog = tmp_path / "never.tlog"
    with start_sitl(speed=SPEED, home=plan.home) as sitl, Session(sitl.url) as session:
        session.wait_vehicle(5.0)
        with pytest.raises(InputError, match=f"^{item}: "):
            fly_plan(session, replace(plan, **change), FlyOptions(tlog_path=tlog))
        time.sleep(0.2)   # a HEARTBEAT or two later
        assert not session.autopilot.is_armed()
    assert not tlog.exists()


@pytest.mark.parametrize("key, value", [("stream_rate_hz", 1e-300), ("stream_rate_hz", 1e300),
                                        ("weights", {"c1": 10.0, "c2": 100.0, "c3": 0.0})])
def test_a_plan_file_with_such_figures_is_one_line_and_exit_2(plan, tmp_path, capsys, key,
                                                               value) -> None:
    path = save_plan(plan, tmp_path / "edited.mavplan.json")
    doc = json.loads(path.read_text())
    doc[key] = value
    path.write_text(json.dumps(doc))
    status = main(["fly", str(path), "--connect", "udpout://127.0.0.1:9",
                   "--tlog", str(tmp_path / "none.tlog")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert len(lines) == 1 and lines[0].startswith(f"mavplan: error: {path}: ")
    assert key in lines[0]
    assert not (tmp_path / "none.tlog").exists()


@pytest.mark.parametrize("option, value", [("--link-timeout", "1e300"), ("--link-timeout", "nan"),
                                           ("--connect-timeout", "1e300"),
                                           ("--replan-threshold", "-1")])
def test_fly_options_out_of_range_are_one_line_and_exit_2(plan, tmp_path, capsys, option,
                                                          value) -> None:
    path = save_plan(plan, tmp_path / "box.mavplan.json")
    status = main(["fly", str(path), "--connect", "udpout://127.0.0.1:9", option, value,
                   "--tlog", str(tmp_path / "none.tlog")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(lines) == 1 and lines[0].startswith(f"mavplan: error: {option}")
    assert not (tmp_path / "none.tlog").exists()

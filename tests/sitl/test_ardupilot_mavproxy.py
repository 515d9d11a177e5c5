"""MAVProxy against the ArduPilot Copter personality: `wp load` of ArduPilot's CMAC navtest
mission (non-interactive, --cmd), then `mode guided`, `arm throttle`, `takeoff 10`, `mode auto`;
the mission flies until MISSION_ITEM_REACHED of its last item.

The pilot's commands go to a second MAVProxy on its standard input once it has detected the
vehicle: MAVProxy runs --cmd before its main loop has parsed the first HEARTBEAT, so `mode
guided` there is mapped with pymavlink's default (fixed-wing) table and sends 15 — against a
real ArduPilot as much as here (MAVProxy/mavproxy.py main: --cmd, then the main_loop thread)."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import pytest
from sitl_ap_helpers import running_sitl, wait_until

from sitl.vehicle.geo import Home

pytestmark = pytest.mark.peers

NAVTEST = "missions/wpl/ardupilot_CMAC-copter-navtest.txt"
CMAC_HOME = Home(-35.363262, 149.165237, 584.0)   # ArduPilot SITL's default location
SPEED = 10.0


def _mavproxy(mavproxy: Path, port: int, tmp_path: Path, commands: str = "", *,
              interactive: bool = False) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(mavproxy), f"--master=udpout:127.0.0.1:{port}",
         *([] if interactive else ["--non-interactive"]),
         "--target-system=1", "--target-component=1", f"--state-basedir={tmp_path}", "--aircraft=t",
         f"--cmd=set requireexit True; {commands}"],
        stdin=subprocess.PIPE if interactive else subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, cwd=tmp_path)


def _stop(proc: subprocess.Popen) -> str:
    proc.terminate()
    try:
        return proc.communicate(timeout=5)[0].decode(errors="replace")
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[0].decode(errors="replace")


def test_mavproxy_flies_the_cmac_navtest_mission(tmp_path: Path, testdata: Path) -> None:
    mavproxy = Path(sys.executable).with_name("mavproxy.py")
    if not mavproxy.exists():
        pytest.skip("mavproxy.py not installed next to the interpreter")
    mission = testdata / NAVTEST
    if not mission.exists():
        pytest.skip(f"shared test data {NAVTEST} not present")
    lines = [line.split("\t") for line in mission.read_text().splitlines()[1:] if line.strip()]
    last = len(lines) - 1
    with running_sitl(autopilot="ardupilot", speed=SPEED, home=CMAC_HOME) as sitl:
        ap = sitl.autopilot
        loader = _mavproxy(mavproxy, sitl.ports[0], tmp_path, f"wp load {mission}")
        try:
            wait_until(lambda: len(ap.runner.items) == len(lines), 25, step_s=0.1)
        finally:
            out = _stop(loader)
        assert f"Loaded {len(lines)} waypoint" in out or f"Sent all {len(lines)} waypoints" in out
        stored = ap.protocol.plans[0]
        assert [(i.command, i.frame) for i in stored[1:]] == [(int(x[3]), int(x[2])) for x in lines[1:]]
        assert (stored[0].x, stored[0].y) == (int(round(CMAC_HOME.lat_deg * 1e7)),
                                              int(round(CMAC_HOME.lon_deg * 1e7)))   # item 0 = home
        (tmp_path / "pilot").mkdir()
        pilot = _mavproxy(mavproxy, sitl.ports[0], tmp_path / "pilot", interactive=True)
        printed: list[str] = []
        reader = threading.Thread(target=lambda: printed.extend(
            iter(lambda: pilot.stdout.readline().decode(errors="replace"), "")), daemon=True)
        reader.start()
        try:
            # MAVProxy maps mode names with the vehicle's HEARTBEAT: type only once it is seen
            wait_until(lambda: any("Detected vehicle" in line for line in printed), 20, step_s=0.1)
            steps = (("mode guided", lambda: ap.custom_mode == 4), ("arm throttle", lambda: ap.armed),
                     ("takeoff 10", lambda: ap.landed_state == 3), ("mode auto", lambda: ap.custom_mode == 3))
            for line, done in steps:
                pilot.stdin.write(f"{line}\n".encode())
                pilot.stdin.flush()
                wait_until(done, 10, step_s=0.05)
            wait_until(lambda: any(seq == last for _, seq in ap.reached_events), 120, step_s=0.2)
        finally:
            pilot.terminate()
            try:
                pilot.wait(5)
            except subprocess.TimeoutExpired:
                pilot.kill()
                pilot.wait(5)
            reader.join(5)
        out = "".join(printed)
        reached = [seq for _, seq in ap.reached_events]
        assert reached == sorted(set(reached)) and reached[-1] == last
        assert set(range(1, last + 1)) <= set(reached)          # every item, the spline included
        assert "AUTO" in out and "GUIDED" in out                # MAVProxy named the modes

"""MAVProxy (non-interactive) loads a QGC WPL 110 mission into the simulated PX4 and, refused
MAVLink-FTP, falls back to PARAM_REQUEST_LIST."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from sitl_ap_helpers import running_sitl, wait_until

pytestmark = pytest.mark.peers

WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10.0\t1
2\t0\t3\t16\t0\t1\t0\t0\t47.398000\t8.545594\t12.0\t1
3\t0\t3\t16\t0\t1\t0\t0\t47.398000\t8.546000\t12.0\t1
4\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""


def test_mavproxy_wp_load(tmp_path: Path) -> None:
    mavproxy = Path(sys.executable).with_name("mavproxy.py")
    if not mavproxy.exists():
        pytest.skip("mavproxy.py not installed next to the interpreter")
    mission = tmp_path / "mission.waypoints"
    mission.write_text(WPL)
    with running_sitl(speed=1.0) as sitl:
        proc = subprocess.Popen(
            [sys.executable, str(mavproxy), f"--master=udpout:127.0.0.1:{sitl.ports[0]}", "--non-interactive",
             "--target-system=1", "--target-component=1", f"--state-basedir={tmp_path}", "--aircraft=t",
             f"--cmd=set requireexit True; wp load {mission}"],
            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, cwd=tmp_path)
        try:
            wait_until(lambda: len(sitl.autopilot.protocol.plans[0]) == 5, 25, step_s=0.1)
            # MAVProxy asks for parameters over MAVLink-FTP first; the NAK makes it fall back
            wait_until(lambda: sitl.autopilot.param_list_requests > 0, 15, step_s=0.1)
            assert sitl.autopilot.ftp_refusals > 0
        finally:
            proc.terminate()
            try:
                out = proc.communicate(timeout=5)[0].decode(errors="replace")
            except subprocess.TimeoutExpired:
                proc.kill()
                out = proc.communicate()[0].decode(errors="replace")
        items = sitl.autopilot.protocol.plans[0]
        assert [(i.seq, i.command, i.frame) for i in items] == \
            [(0, 16, 0), (1, 22, 3), (2, 16, 3), (3, 16, 3), (4, 20, 3)]
        assert items[2].x == 473980000 and items[3].y == 85460000 and items[3].z == pytest.approx(12.0)
        assert "Sent all 5 waypoints" in out or "Loaded 5 waypoint" in out

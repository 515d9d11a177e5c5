"""Mission files through the vehicle as QGC and MAVProxy users expect: `upload` sends a
file's items as they are (also a mission mavplan cannot fly), and a downloaded .plan and
.waypoints of the same mission compile to the same plan, with what the vehicle reported."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from mavplan.cli.main import main
from mavplan.compiler import compile_mission
from mavplan.link.mission_client import MissionClient
from mavplan.link.mission_wire import WireItem
from mavplan.link.session import Session
from mavplan.mission import load_mission
from mavplan.mission.wpl import read_wpl_items

# ArduPilot's copter_loiterturns_mission shape: take-off, a waypoint, 2 turns of 20 m, RTL
LOITER_TURNS = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10\t1
2\t0\t3\t16\t0\t0\t0\t0\t47.3980\t8.5460\t10\t1
3\t0\t3\t18\t2\t0\t20\t1\t47.3982\t8.5462\t10\t1
4\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""


@pytest.fixture
def sitl_url() -> Iterator[str]:
    server = pytest.importorskip("sitl.server")
    with server.Sitl(server.SitlConfig(endpoints=["udpin://127.0.0.1:0"], speed=1.0)) as vehicle:
        yield f"udpout://127.0.0.1:{vehicle.ports[0]}"


def test_upload_sends_a_mission_it_cannot_fly_as_it_is(sitl_url: str, tmp_path: Path,
                                                       capsys) -> None:
    path = tmp_path / "loiterturns.waypoints"
    path.write_text(LOITER_TURNS)
    assert main(["fly", str(path), "--connect", sitl_url, "--timeout", "2",
                 "--tlog", str(tmp_path / "no.tlog")]) == 2     # fly needs a flyable plan
    assert "item 3: NAV_LOITER_TURNS (18) cannot be flown" in capsys.readouterr().err
    assert main(["upload", str(path), "--connect", sitl_url, "--timeout", "5"]) == 0
    assert "uploaded 4 mission item(s) (verified)" in capsys.readouterr().out
    _, items = read_wpl_items(path)
    with Session(sitl_url) as session:
        session.wait_vehicle(timeout_s=5.0)
        stored = MissionClient(session).download().items
    assert [WireItem.of(i) for i in stored] == [WireItem.of(i) for i in items]
    assert stored[2].command == 18 and stored[2].param1 == 2 and stored[2].param3 == 20


def test_real_loiter_turns_mission_uploads(sitl_url: str, testdata: Path, capsys) -> None:
    path = testdata / "missions" / "wpl" / "ardupilot_copter_loiterturns_mission.txt"
    assert main(["upload", str(path), "--connect", sitl_url, "--timeout", "5", "-q"]) == 0
    assert capsys.readouterr() == ("", "")
    _, items = read_wpl_items(path)
    with Session(sitl_url) as session:
        session.wait_vehicle(timeout_s=5.0)
        stored = MissionClient(session).download().items
    assert [WireItem.of(i) for i in stored] == [WireItem.of(i) for i in items]


def test_downloaded_plan_and_waypoints_compile_to_the_same_plan(
        sitl_url: str, missions_dir: Path, tmp_path: Path, capsys) -> None:
    source = missions_dir / "campus_loop.waypoints"
    assert main(["upload", str(source), "--connect", sitl_url, "--timeout", "5"]) == 0
    plan_file, wpl_file = tmp_path / "back.plan", tmp_path / "back.waypoints"
    for out in (plan_file, wpl_file):
        assert main(["download", str(out), "--connect", sitl_url, "--timeout", "5"]) == 0
    capsys.readouterr()
    doc = json.loads(plan_file.read_text())["mission"]
    assert doc["firmwareType"] == 12 and doc["vehicleType"] == 2   # PX4 quadrotor, as reported
    durations = {}
    for path in (source, plan_file, wpl_file):
        code = main(["compile", str(path), "-o", str(tmp_path / f"{path.name}.json"), "--json"])
        assert code == 0
        durations[path.name] = json.loads(capsys.readouterr().out)["duration_s"]
    assert durations["back.plan"] == durations["back.waypoints"] == durations[source.name]
    assert durations["back.plan"] == pytest.approx(93.93, abs=0.005)   # the README's figure
    plan, wpl = (compile_mission(load_mission(p)) for p in (plan_file, wpl_file))
    assert plan.limits == wpl.limits and plan.autopilot == 12

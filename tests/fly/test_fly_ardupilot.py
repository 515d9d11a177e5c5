"""mavplan end to end on the simulator's ArduPilot Copter personality: `demo` (upload with
the item-0 home, GUIDED, the lead, the guard read from GUID_TIMEOUT) tracks the paper mission
within 10 cm as on PX4, and `mavplan upload` puts home at item 0."""

from __future__ import annotations

import math

from test_fly_sitl import SPEED, check_tracked_within_10_cm

from mavplan.cli.main import main
from mavplan.demo import run_demo, start_sitl
from mavplan.link.mission_client import MissionClient
from mavplan.link.session import Session
from mavplan.mission.geodesy import ned_to_geodetic
from mavplan.mission.model import GeodeticPoint
from mavplan.plan import load_plan


def test_demo_on_ardupilot_tracks_the_paper_mission_within_10_cm(tmp_path, missions_dir) -> None:
    events: list[str] = []
    result = run_demo(tmp_path / "demo", speed=SPEED, autopilot="ardupilot",
                      mission_path=missions_dir / "paper_three_sections.yaml", events=events.append)
    plan = load_plan(result.plan_path)
    check_tracked_within_10_cm(plan, result.summary, SPEED)
    assert result.uploaded_items == len(plan.items) + 1          # + ArduPilot's home item 0
    assert any("(GUID_TIMEOUT)" in e and "3 s" in e for e in events)   # the guard, read from the vehicle
    assert any("switching ArduPilot" in e for e in events)
    assert result.summary.setpoint_lead_ms > 0
    assert result.summary.message.startswith("plan flown, vehicle in land; landed and disarmed")


def test_upload_puts_the_vehicle_home_at_item_0(tmp_path, missions_dir, capsys) -> None:
    from mavplan.compiler import compile_mission
    from mavplan.mission import load_mission
    plan = compile_mission(load_mission(missions_dir / "paper_three_sections.yaml"))
    # the vehicle's home is 30 m north of the plan's: item 0 is read back as the vehicle's
    vehicle_home = GeodeticPoint(*ned_to_geodetic(30.0, 0.0, 0.0, plan.home))
    with start_sitl(speed=SPEED, home=vehicle_home, autopilot="ardupilot") as sitl:
        mission_file = missions_dir / "paper_three_sections.yaml"
        assert main(["upload", str(mission_file), "--connect", sitl.url, "--type", "mission"]) == 0
        with Session(sitl.url) as session:
            session.wait_vehicle(timeout_s=10.0)
            stored = MissionClient(session).download()
    items = [item for item in plan.items if item.mission_type == 0]
    assert len(stored.items) == len(items)
    assert [i.command for i in stored.items] == [i.command for i in items]
    home = stored.home
    assert home is not None and (home.frame, home.command) == (0, 16)
    assert math.isclose(home.x, vehicle_home.lat_deg, abs_tol=1e-7)
    assert math.isclose(home.y, vehicle_home.lon_deg, abs_tol=1e-7)
    assert math.isclose(home.z, vehicle_home.alt_m, abs_tol=0.01)

"""Every real mission file in the shared test data survives upload, verification and
download through mavplan's client, item for item at wire precision."""

from __future__ import annotations

from pathlib import Path

import pytest
from link_scripted_vehicle import ARDUPILOT, PX4, ScriptedVehicle

from mavplan.errors import InputError
from mavplan.link.mission_client import MissionClient
from mavplan.link.mission_wire import WireItem
from mavplan.link.session import Session
from mavplan.link.transfer import download_to_file, upload_source
from mavplan.mission import load_mission


def _missions(testdata: Path) -> list[tuple[Path, object]]:
    loaded = []
    for path in sorted((testdata / "missions").rglob("*")):
        if path.is_file():
            try:
                loaded.append((path, load_mission(path)))
            except InputError:
                continue   # unflyable files are the mission reader's business
    return loaded


@pytest.mark.parametrize("autopilot", [PX4, ARDUPILOT], ids=["px4", "ardupilot"])
def test_real_missions_round_trip(testdata: Path, tmp_path: Path, autopilot: int) -> None:
    missions = _missions(testdata)
    assert len(missions) >= 10
    fenced = 0
    with ScriptedVehicle(autopilot) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        client = MissionClient(session)
        for path, mission in missions:
            results = upload_source(session, mission, client=client)   # verifies each type
            assert all(r.verified for r in results), path.name
            fenced += bool(mission.fence)
            home = mission.home
            vehicle.home = (home.lat_deg, home.lon_deg, home.alt_m)   # the vehicle is there
            session.wait_message("HOME_POSITION", timeout_s=2.0,
                                 condition=lambda m: m.latitude == int(home.lat_deg * 1e7))
            out = tmp_path / (path.stem + ".plan")
            summary = download_to_file(session, out, client=client)
            back = load_mission(out) if mission.items else None
            if back is not None:
                assert [WireItem.of(i) for i in back.items] == \
                    [WireItem.of(i) for i in mission.items], path.name
                assert len(back.fence) == len(mission.fence), path.name
            assert summary.counts["mission"] == len(mission.items)
            for mission_type in (0, 1, 2):
                client.clear(mission_type=mission_type)
    assert fenced >= 1

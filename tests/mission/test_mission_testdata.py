"""Every shared real-world mission file: loads with the expected content, or is refused
with one line naming the file, the item and the reason."""

from __future__ import annotations

from pathlib import Path

import pytest

from mavplan.errors import InputError
from mavplan.mission import load_mission
from mavplan.mission.model import EndAction

H, L, R = EndAction.HOLD, EndAction.LAND, EndAction.RTL

# file -> ("ok", waypoints, end action, not-flown seqs) | ("error", item, reason fragment);
# .plan items by QGC's sequence numbers (from 1), WPL items by the file's own seq column
# (the home row is 0)
EXPECTED: dict[str, tuple] = {
    "qgc/mavsdk_python_example-mission.plan": ("ok", 4, R, []),
    "qgc/mavsdk_qgroundcontrol_sample.plan": ("ok", 4, R, [3]),
    "qgc/mavsdk_qgroundcontrol_sample_with_digicam_control.plan":
        ("error", "mission", "no waypoints to fly (DO_DIGICAM_CONTROL (203))"),
    "qgc/mavsdk_qgroundcontrol_sample_with_structured_scan.plan":
        ("error", "item 2", "ComplexItem 'StructureScan'"),
    "qgc/mavsdk_qgroundcontrol_sample_with_survey.plan": ("ok", 9, H, [1, 3, 5, 10, 13]),
    "qgc/mavsdk_qgroundcontrol_sample_without_mission.plan":
        ("error", "mission", "no 'mission' section"),
    "qgc/px4_multicopter_mission_geofence_avoid.plan": ("ok", 5, R, []),
    "qgc/qgc_ArduPilotSITL-ArduCopter.plan": ("error", "item 6", "altitude is missing"),
    "wpl/ardupilot_ArcWPMissionTest.txt": ("error", "item 2", "NAV_ARC_WAYPOINT (36)"),
    "wpl/ardupilot_CMAC-copter-circuit.txt": ("ok", 6, H, [6]),
    "wpl/ardupilot_CMAC-copter-navtest.txt": ("ok", 19, L, []),
    "wpl/ardupilot_copter-gripper-mission.txt": ("ok", 1, L, [2, 3]),
    "wpl/ardupilot_copter-spline-last-waypoint.txt": ("ok", 2, H, []),
    "wpl/ardupilot_copter_AVC2013_mission.txt": ("ok", 7, L, [3]),
    "wpl/ardupilot_copter_aux_functions.txt": ("ok", 2, R, [2]),
    "wpl/ardupilot_copter_condition_location.txt": ("ok", 3, R, [3, 4]),
    "wpl/ardupilot_copter_do_change_speed.txt": ("ok", 5, R, [3, 5, 7]),
    "wpl/ardupilot_copter_loiter_to_alt.txt": ("error", "item 3", "GLOBAL_TERRAIN_ALT (10)"),
    "wpl/ardupilot_copter_loiterturns_mission.txt":
        ("error", "item 2", "NAV_LOITER_TURNS (18) cannot be flown"),
    "wpl/ardupilot_copter_mission_CHIAI.txt": ("ok", 3, L, [3]),
    "wpl/ardupilot_copter_nav_delay.txt": ("ok", 3, R, []),
    "wpl/ardupilot_copter_parachute_mission.txt": ("ok", 1, H, [2]),
    "wpl/ardupilot_copter_pause_continue_mission.txt": ("ok", 8, R, [8]),
    "wpl/ardupilot_copter_payload_place.txt":
        ("error", "item 3", "NAV_PAYLOAD_PLACE (94) cannot be flown"),
    "wpl/ardupilot_copter_terrain_mission.txt": ("error", "item 2", "8006 km from home (limit 100 km)"),
    "wpl/ardupilot_copter_weathervane_mission.txt": ("ok", 3, R, []),
    "wpl/dronekit_mpmission.txt": ("error", "item 1", "484 m below home"),
    "wpl/mavsdk_mission_planner_sample.txt":
        ("error", "item 0", "GLOBAL_INT (5) altitude is AMSL but the file gives no home"),
}


def test_every_shared_mission_file_has_an_expectation(testdata: Path) -> None:
    files = {str(p.relative_to(testdata / "missions")) for p in
             (testdata / "missions").rglob("*") if p.is_file()}
    assert files == set(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_shared_mission_file(testdata: Path, name: str) -> None:
    path = testdata / "missions" / name
    expected = EXPECTED[name]
    if expected[0] == "error":
        _, item, fragment = expected
        with pytest.raises(InputError) as caught:
            load_mission(path)
        message = str(caught.value)
        assert message.startswith(f"{path}: {item}: "), message
        assert fragment in message
        assert "\n" not in message
        return
    _, count, end, not_flown = expected
    mission = load_mission(path)
    assert len(mission.waypoints) == count
    assert mission.end_action is end
    assert sorted(n.item.seq for n in mission.not_flown) == not_flown
    first = mission.waypoints[0].position
    assert (first.north_m, first.east_m) == (0.0, 0.0) and first.down_m <= -1.0
    seqs = {item.seq for item in mission.items}
    assert all(w.source_seq is None or w.source_seq in seqs for w in mission.waypoints)
    assert all(n.reason for n in mission.not_flown)

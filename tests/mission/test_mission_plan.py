"""QGroundControl .plan reader (versions, survey flattening, fence/rally conversion,
speeds) and the .plan writer round trips."""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavplan.errors import InputError
from mavplan.mission import load_mission, write_qgc_plan
from mavplan.mission.model import EndAction, GeodeticPoint, MissionItem
from mavplan.mission.qgc_plan import read_qgc_plan

QGC = "missions/qgc"


def _plan(tmp_path: Path, mutate, base: Path) -> Path:
    data = json.loads(base.read_text())
    mutate(data)
    path = tmp_path / "edited.plan"
    path.write_text(json.dumps(data))
    return path


def test_survey_flattened_like_mavsdk(testdata: Path) -> None:
    path = testdata / QGC / "mavsdk_qgroundcontrol_sample_with_survey.plan"
    mission = load_mission(path)
    raw = json.loads(path.read_text())["mission"]["items"]
    expanded = raw[1]["TransectStyleComplexItem"]["Items"]
    assert [i.command for i in mission.items] == [530] + [e["command"] for e in expanded]
    assert [i.seq for i in mission.items] == list(range(1, 14))   # QGC's numbers
    flown = [w.source_seq for w in mission.waypoints[1:]]
    assert flown == [i.seq for i in mission.items if i.command == 16]
    assert mission.waypoints[0].position.as_tuple() == (0.0, 0.0, -50.0)  # synthesised
    assert mission.waypoints[0].source_seq is None
    assert mission.limits.horizontal_speed_m_s == 5.0  # hoverSpeed 5 caps the 8 m/s default


def test_geofence_converted_like_mavsdk(testdata: Path) -> None:
    mission = load_mission(testdata / QGC / "px4_multicopter_mission_geofence_avoid.plan")
    fence = mission.fence
    assert [f.command for f in fence] == [5002] * 4 + [5001] * 4 + [5004]
    assert [f.seq for f in fence] == list(range(9)) and fence[0].current == 1
    assert all(f.mission_type == 1 and f.frame == 0 for f in fence)
    assert {f.param1 for f in fence[:8]} == {4.0}
    assert (fence[8].x, fence[8].y, fence[8].param1) == (47.395306422855064,
                                                          8.54286777893347, 111.05361447891983)
    assert (fence[0].x, fence[0].y) == (47.3991036, 8.5368519)


def test_rally_points_and_null_home_altitude(testdata: Path) -> None:
    mission = load_mission(testdata / QGC / "mavsdk_python_example-mission.plan")
    assert [(r.command, r.frame, r.mission_type, r.seq) for r in mission.rally] == [
        (5100, 3, 2, 0), (5100, 3, 2, 1)]
    assert (mission.rally[1].x, mission.rally[1].y, mission.rally[1].z) == (
        47.39882862292046, 8.545234383318984, 0.0)
    assert mission.home.alt_m == 0.0  # null in the file; frame-3 items need no AMSL home
    assert mission.end_action is EndAction.RTL and mission.autopilot == 12


def test_takeoff_away_from_home_is_flown_to(testdata: Path) -> None:
    mission = load_mission(testdata / QGC / "px4_multicopter_mission_geofence_avoid.plan")
    takeoff, out = mission.waypoints[:2]
    assert takeoff.position.as_tuple() == (0.0, 0.0, -20.0) and takeoff.source_seq == 1
    assert out.source_seq == 1 and 1.0 < math.hypot(out.position.north_m,
                                                    out.position.east_m) < 2.0


# items are named by QGC's sequence numbers: mission.items[1] is the second item, QGC's 2
@pytest.mark.parametrize("mutate, where, fragment", [
    (lambda d: d.update(version=2), "plan", "plan version 2 not supported"),
    (lambda d: d["mission"].update(version=1), "mission", "mission version 1"),
    (lambda d: d.update(geoFence={"polygons": [], "circles": [], "version": 3}), "geoFence",
     "geoFence version 3"),
    (lambda d: d["rallyPoints"].update(version=3), "rallyPoints", "rallyPoints version 3"),
    (lambda d: d.update(fileType="Mission"), "file", "not a QGroundControl plan"),
    (lambda d: d["mission"]["items"][1].update(frame=10), "item 2",
     "GLOBAL_TERRAIN_ALT (10)"),
    (lambda d: d["mission"]["items"][1].update(frame=11), "item 2",
     "GLOBAL_TERRAIN_ALT_INT (11)"),
    (lambda d: d["mission"]["items"][1].update(frame=4), "item 2", "LOCAL_ENU (4)"),
    (lambda d: d["mission"]["items"][1].update(frame=42), "item 2", "frame 42"),
    (lambda d: d["mission"]["items"][1]["params"].__setitem__(6, None), "item 2",
     "altitude is missing"),
    (lambda d: d["mission"]["items"][1].update(command=18), "item 2", "NAV_LOITER_TURNS"),
    (lambda d: d["mission"]["items"][1].pop("params"), "item 2", "SimpleItem lacks params"),
    (lambda d: d["mission"]["items"][1].update(type="Weird"), "item 2", "unknown item type"),
    (lambda d: d["mission"]["plannedHomePosition"].__setitem__(0, 47.3977507 + 2.0),
     "item 1", "km from home"),
    (lambda d: d["mission"].update(items=[d["mission"]["items"][2]]), "mission",
     "no waypoints to fly"),
])
def test_bad_plans_named(testdata: Path, tmp_path: Path, mutate, where: str,
                         fragment: str) -> None:
    path = _plan(tmp_path, mutate, testdata / QGC / "mavsdk_qgroundcontrol_sample.plan")
    with pytest.raises(InputError) as caught:
        load_mission(path)
    assert str(caught.value).startswith(f"{path}: {where}: ")
    assert fragment in str(caught.value)


def test_frames_0_5_6_accepted(testdata: Path, tmp_path: Path) -> None:
    def mutate(d):
        items = d["mission"]["items"]
        items[1]["frame"], items[1]["params"][6] = 0, 488.93101752001763 + 40.0
        items[3]["frame"], items[3]["params"][6] = 5, 488.93101752001763 + 45.0
        items[4]["frame"] = 6
    mission = load_mission(_plan(tmp_path, mutate,
                                 testdata / QGC / "mavsdk_qgroundcontrol_sample.plan"))
    downs = {w.source_seq: w.position.down_m for w in mission.waypoints}  # QGC's numbers
    assert downs[2] == pytest.approx(-40.0) and downs[4] == pytest.approx(-45.0)
    assert downs[5] == -50.0


def test_truncated_json(testdata: Path, tmp_path: Path) -> None:
    path = tmp_path / "cut.plan"
    path.write_text((testdata / QGC / "mavsdk_qgroundcontrol_sample.plan").read_text()[:700])
    with pytest.raises(InputError, match=r"cut\.plan: file: not valid JSON: .* line \d+"):
        load_mission(path)


def test_writer_round_trip_of_real_plans(testdata: Path, tmp_path: Path) -> None:
    for name in ("mavsdk_python_example-mission.plan",
                 "px4_multicopter_mission_geofence_avoid.plan",
                 "mavsdk_qgroundcontrol_sample_with_survey.plan"):
        source = load_mission(testdata / QGC / name)
        out = write_qgc_plan(tmp_path / name, source.home, source.items, source.fence,
                             source.rally, autopilot=12,
                             hover_speed_m_s=source.limits.horizontal_speed_m_s)
        again = load_mission(out)
        assert [_key(i) for i in again.items] == [_key(i) for i in source.items]
        assert again.fence == source.fence and again.rally == source.rally
        assert again.airspace == source.airspace
        # The writer writes SimpleItems: a survey's transect spacing (its corridor) is gone.
        assert again.waypoints == tuple(replace(w, corridor_m=None) for w in source.waypoints)
        assert again.limits == source.limits


def _key(item: MissionItem) -> tuple:
    return tuple("nan" if isinstance(v, float) and math.isnan(v) else v
                 for v in vars(item).values())


_lat, _lon = st.floats(-90, 90), st.floats(-180, 180)
# params and z are float32 on the wire, and the readers refuse what a float32 cannot carry
_param = st.one_of(st.floats(allow_nan=False, allow_infinity=False, width=32), st.just(math.nan))
_items = st.lists(st.builds(
    MissionItem, seq=st.just(0), frame=st.sampled_from([0, 2, 3, 5, 6]),
    command=st.integers(1, 65535), param1=_param, param2=_param, param3=_param,
    param4=_param, x=_lat, y=_lon, z=_param, autocontinue=st.integers(0, 1)), max_size=10)
_polygons = st.lists(st.tuples(st.booleans(), st.lists(st.tuples(_lat, _lon), min_size=3,
                                                        max_size=6)), max_size=3)
_circles = st.lists(st.tuples(st.booleans(), _lat, _lon, st.floats(0.5, 1e5)), max_size=3)
_rally = st.lists(st.tuples(_lat, _lon, st.floats(-100, 1000)), max_size=4)


def _mavsdk_fence(polygons, circles) -> list[MissionItem]:
    """MAVSDK's conversion, written out independently: polygons first, then circles."""
    items = []
    for inclusion, vertices in polygons:
        for lat, lon in vertices:
            items.append(MissionItem(len(items), 0, 5001 if inclusion else 5002,
                                     param1=float(len(vertices)), x=lat, y=lon,
                                     mission_type=1, current=int(not items)))
    for inclusion, lat, lon, radius in circles:
        items.append(MissionItem(len(items), 0, 5003 if inclusion else 5004, param1=radius,
                                 x=lat, y=lon, mission_type=1, current=int(not items)))
    return items


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(lat=_lat, lon=_lon, alt=st.floats(-400, 9000), items=_items, polygons=_polygons,
       circles=_circles, rally=_rally)
def test_writer_round_trip_property(tmp_path: Path, lat, lon, alt, items, polygons, circles,
                                    rally) -> None:
    home = GeodeticPoint(lat, lon, alt)
    fence = _mavsdk_fence(polygons, circles)
    rally_items = [MissionItem(i, 3, 5100, x=a, y=b, z=c, mission_type=2, current=int(i == 0))
                   for i, (a, b, c) in enumerate(rally)]
    path = write_qgc_plan(tmp_path / "rt.plan", home, items, fence, rally_items)
    plan = read_qgc_plan(path)
    expected_home = home if (lat, lon) != (0.0, 0.0) else plan.home
    assert plan.home == expected_home and plan.home_alt_known
    assert [_key(i) for i in plan.items] == [       # numbered from 1 as QGC shows them
        _key(MissionItem(**{**vars(i), "seq": n})) for n, i in enumerate(items, start=1)]
    assert list(plan.fence) == fence and list(plan.rally) == rally_items


def test_ardupilot_plan_semantics_without_its_terrain_items(testdata: Path,
                                                            tmp_path: Path) -> None:
    """QGC's ArduCopter test plan minus the two items that need terrain data (null
    altitude, frame 10): frame 0 AMSL, DO_CHANGE_SPEED, DO_SET_ROI, LOITER_TIME, SPLINE,
    LAND all as documented."""
    def drop_terrain(d):
        items = d["mission"]["items"]
        d["mission"]["items"] = [i for n, i in enumerate(items) if n not in (5, 7)]
    mission = load_mission(_plan(tmp_path, drop_terrain,
                                 testdata / QGC / "qgc_ArduPilotSITL-ArduCopter.plan"))
    assert mission.autopilot == 3 and mission.end_action is EndAction.LAND
    by_seq = {w.source_seq: w for w in mission.waypoints}   # QGC's numbers, from 1
    assert by_seq[4].position.down_m == pytest.approx(-150.0)  # 734 m AMSL - 584 m home
    assert by_seq[4].speed_m_s == 4.5  # DO_CHANGE_SPEED 10 m/s: 90 % of hoverSpeed 5
    assert by_seq[6].hold_s == 30.0 and by_seq[6].speed_m_s == 0.0  # LOITER_TIME
    assert by_seq[7].position.down_m == -70.0  # SPLINE_WAYPOINT flown as a waypoint
    reasons = {n.item.seq: n.reason for n in mission.not_flown}
    assert set(reasons) == {3, 5}
    assert "capped at 4.5 m/s, 90% of the horizontal speed limit 5 m/s" in reasons[3]
    assert reasons[5].startswith("DO_SET_ROI (201)")
    land = mission.waypoints[-1]
    assert land.source_seq == 9 and land.position.down_m == -15.0  # lands from 15 m


def test_null_latlon_is_zero_like_mavsdk_so_the_current_position(testdata: Path,
                                                                 tmp_path: Path) -> None:
    def mutate(d):
        d["mission"]["items"][3]["params"][4:6] = [None, None]
    mission = load_mission(_plan(tmp_path, mutate,
                                 testdata / QGC / "mavsdk_qgroundcontrol_sample.plan"))
    assert (mission.items[3].x, mission.items[3].y) == (0.0, 0.0)
    reasons = {n.item.seq: n.reason for n in mission.not_flown}   # QGC's numbers, from 1
    assert "already at the position of item 2" in reasons[4]
    assert [w.source_seq for w in mission.waypoints] == [1, 2, 5]


def test_the_readme_names_exactly_the_complex_items_the_reader_flattens() -> None:
    from mavplan.mission.qgc_plan import FLATTENED_COMPLEX_TYPES
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    bullet = readme[readme.index("- `.plan` (JSON, QGC's format)"):].split("\n- ", 1)[0]
    named = set(re.findall(r"`(\w+)`\s+(?:and\s+`(\w+)`\s+)?ComplexItems", bullet)[0]) - {""}
    assert named == set(FLATTENED_COMPLEX_TYPES)

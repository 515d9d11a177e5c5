"""QGC WPL 110 reader quirks and the WPL writer (round trips, pymavlink's mavwp)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink import mavwp

from mavplan.errors import InputError
from mavplan.mission import load_mission, write_wpl
from mavplan.mission.model import EndAction, GeodeticPoint, MissionItem
from mavplan.mission.wpl import read_wpl_items

WPL = "missions/wpl"


def _copy(tmp_path: Path, testdata: Path, name: str, transform=lambda b: b) -> Path:
    target = tmp_path / name
    target.write_bytes(transform((testdata / WPL / name).read_bytes()))
    return target


def _shape(mission) -> list[tuple]:
    return [(w.position.as_tuple(), w.speed_m_s, w.hold_s, w.yaw_deg, w.source_seq)
            for w in mission.waypoints]


def test_crlf_and_lf_read_the_same(testdata: Path, tmp_path: Path) -> None:
    name = "ardupilot_CMAC-copter-navtest.txt"
    assert b"\r\n" in (testdata / WPL / name).read_bytes()
    lf = _copy(tmp_path, testdata, name, lambda b: b.replace(b"\r\n", b"\n"))
    crlf = load_mission(testdata / WPL / name)
    assert _shape(load_mission(lf)) == _shape(crlf)
    assert load_mission(lf).items == crlf.items
    assert len(crlf.waypoints) == 19 and crlf.end_action is EndAction.LAND


def test_no_final_newline(testdata: Path, tmp_path: Path) -> None:
    name = "ardupilot_copter_nav_delay.txt"
    cut = _copy(tmp_path, testdata, name, lambda b: b.rstrip(b"\r\n"))
    assert not cut.read_bytes().endswith(b"\n")
    assert _shape(load_mission(cut)) == _shape(load_mission(testdata / WPL / name))
    # the sample without a final newline parses too (then refused for its frame 5)
    home, items = read_wpl_items(testdata / WPL / "mavsdk_mission_planner_sample.txt")
    assert home is None and [i.command for i in items] == [22, 16, 16, 20]


def test_mixed_whitespace_as_mavwp(testdata: Path) -> None:
    path = testdata / WPL / "ardupilot_copter_parachute_mission.txt"
    mission = load_mission(path)
    assert [(i.seq, i.command, i.z) for i in mission.items] == [(1, 22, 20.0), (2, 208, 0.0)]
    assert mission.waypoints[0].position.as_tuple() == (0.0, 0.0, -20.0)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == 3  # pymavlink agrees: home row + 2 items


def test_non_contiguous_seq_kept_and_loiter_merged(testdata: Path) -> None:
    mission = load_mission(testdata / WPL / "ardupilot_copter_weathervane_mission.txt")
    assert [i.seq for i in mission.items] == [1, 2, 4, 12]
    # LOITER_TIME at 0,0 (current position) holds 20 s at item 2's waypoint
    assert mission.waypoints[-1].source_seq == 2 and mission.waypoints[-1].hold_s == 20.0
    assert mission.end_action is EndAction.RTL


def test_unknown_command_named_by_number(testdata: Path) -> None:
    mission = load_mission(testdata / WPL / "ardupilot_copter_condition_location.txt")
    reasons = {n.item.seq: n.reason for n in mission.not_flown}
    assert reasons[3].startswith("command 116: ")
    assert reasons[4].startswith("DO_SET_SERVO (183): ")
    assert 3 in {i.seq for i in mission.items}


def test_zero_latlon_is_current_position_and_zero_alt_keeps_altitude(testdata: Path) -> None:
    avc = load_mission(testdata / WPL / "ardupilot_copter_AVC2013_mission.txt")
    assert avc.waypoints[0].position.as_tuple() == (0.0, 0.0, -10.0)  # TAKEOFF at 0,0
    pause = load_mission(testdata / WPL / "ardupilot_copter_pause_continue_mission.txt")
    by_seq = {w.source_seq: w.position for w in pause.waypoints}
    assert by_seq[2].down_m == -20.0 and by_seq[3].down_m == -20.0  # alt 0: keep 20 m
    assert [n.item.seq for n in pause.not_flown] == [8]  # 0,0 at alt 0: already there
    gripper = load_mission(testdata / WPL / "ardupilot_copter-gripper-mission.txt")
    assert len(gripper.waypoints) == 1 and gripper.end_action is EndAction.LAND


def test_all_zero_home_row(testdata: Path) -> None:
    mission = load_mission(testdata / WPL / "ardupilot_copter-spline-last-waypoint.txt")
    assert mission.home == GeodeticPoint(-35.362297, 149.164734, 0.0)
    assert [i.seq for i in mission.items] == [1, 2]  # the home row is not an item
    assert mission.waypoints[0].position.as_tuple() == (0.0, 0.0, -10.0)
    assert mission.waypoints[1].position.down_m == -100.0  # spline WP flown as a WP


def _renumbered(testdata: Path, tmp_path: Path, name: str, home_row: str) -> Path:
    lines = (testdata / WPL / name).read_text().splitlines()
    rows = [home_row.split()] + [line.split() for line in lines[1:]]
    text = "QGC WPL 110\n" + "\n".join(
        "\t".join([str(seq)] + row[1:]) for seq, row in enumerate(rows))
    path = tmp_path / name
    path.write_text(text)
    return path


def test_frame5_with_a_home_row_is_amsl(testdata: Path, tmp_path: Path) -> None:
    path = _renumbered(testdata, tmp_path, "mavsdk_mission_planner_sample.txt",
                       "0 0 0 16 0 0 0 0 47.3978101 8.5455380 5 1")
    mission = load_mission(path)
    assert mission.waypoints[0].position.down_m == pytest.approx(-10.0)  # 15 AMSL - 5
    assert mission.end_action is EndAction.RTL and len(mission.waypoints) == 3


def test_frame0_amsl_takeoff_below_home_refused_and_above_accepted(
        testdata: Path, tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"item 1: take-off altitude 100 m AMSL is 484 m "
                       r"below home \(584 m AMSL\)"):
        load_mission(testdata / WPL / "dronekit_mpmission.txt")
    raised = _copy(tmp_path, testdata, "dronekit_mpmission.txt",
                   lambda b: b.replace(b"100.000000", b"634.000000"))
    mission = load_mission(raised)
    assert mission.waypoints[0].position.down_m == pytest.approx(-50.0)
    assert len(mission.waypoints) == 7  # take-off point, its position, 5 waypoints


def test_comments_blank_lines_and_mission_planner_home_command_0(tmp_path: Path) -> None:
    path = tmp_path / "m.waypoints"
    path.write_text("QGC WPL 110\r\n# planned by hand\r\n\r\n"
                    "0\t1\t0\t0\t0\t0\t0\t0\t47.0\t8.0\t400\t1\r\n"
                    "   # indented comment\r\n"
                    "1 0 3 22 0 0 0 0 0 0 12 1\r\n"
                    "2\t0\t3\t16\t0\t0\t0\t0\t47.0003\t8.0\t12\t1")
    mission = load_mission(path)
    assert mission.home == GeodeticPoint(47.0, 8.0, 400.0)
    assert [w.position.down_m for w in mission.waypoints] == [-12.0, -12.0]
    assert mission.waypoints[1].position.north_m == pytest.approx(33.36, abs=0.01)


@pytest.mark.parametrize("text, where, fragment", [
    ("", "file", "empty file"),
    ("QGC WPL 100\n0 0 0 16 0 0 0 0 0 0 0 1\n", "line 1", "unsupported header"),
    ("QGC WPL 110\n", "line 2", "no items"),
    ("QGC WPL 110\n0 0 0 16 0 0 0 0 47 8 400 1\n1 0 3 16 0 0 0 47 8 10 1\n", "line 3",
     "expected 12 fields, found 11"),
    ("QGC WPL 110\n0 0 0 16 0 0 0 0 47 8 400 1\n1 0 3 16 0 0 0 0 x 8 10 1\n", "item 1",
     "not a number"),
    ("QGC WPL 110\n0 0 0 16 0 0 0 0 47 8 400 1\n1 0 3 16 0 0 0 0 nan 8 10 1\n", "item 1",
     "latitude/longitude must be finite"),
    ("QGC WPL 110\n0 0 0 16 0 0 0 0 47 8 400 1\n1 0 3 16 0 0 0 0 47 8 inf 1\n", "item 1",
     "altitude must be finite"),
    ("QGC WPL 110\n0 0 0 16 0 0 0 0 47 8 400 1\n1 0 3 22 0 0 0 0 0 0 10 1\n"
     "2 0 3 16 0 0 0 0 47.001 8 10 1\n3 0 3 16 0 0 0 0 47.001 8 10 1\n", "item 3",
     "duplicate consecutive waypoint"),
    ("QGC WPL 110\n0 0 0 16 0 0 0 0 47 8 400 1\n1 0 1 16 0 0 0 0 5 5 -10 1\n", "item 1",
     "LOCAL_NED (1) is not supported"),
])
def test_bad_wpl_one_line_error(tmp_path: Path, text: str, where: str, fragment: str) -> None:
    path = tmp_path / "bad.waypoints"
    path.write_text(text)
    with pytest.raises(InputError) as caught:
        load_mission(path)
    assert str(caught.value).startswith(f"{path}: {where}: ")
    assert fragment in str(caught.value)


def test_writer_round_trip_of_a_real_mission(testdata: Path, tmp_path: Path) -> None:
    source = load_mission(testdata / WPL / "ardupilot_copter_AVC2013_mission.txt")
    out = write_wpl(tmp_path / "avc.waypoints", source.home, source.items)
    again = load_mission(out)
    assert again.home == source.home and again.items == source.items  # seqs were 1..N
    assert _shape(again) == _shape(source)
    assert [p.name for p in tmp_path.iterdir()] == ["avc.waypoints"]  # no temp left


# params and z are float32 on the wire, and the readers refuse what a float32 cannot carry
_finite = st.floats(allow_nan=False, allow_infinity=False, width=32)
_param = st.one_of(_finite, st.just(math.nan), st.just(math.inf), st.just(-math.inf))
_items = st.lists(st.builds(
    MissionItem, seq=st.just(0), frame=st.sampled_from([0, 2, 3, 5, 6, 10]),
    command=st.integers(0, 65535), param1=_param, param2=_param, param3=_param,
    param4=_param, x=st.floats(-90, 90), y=st.floats(-180, 180), z=_finite,
    autocontinue=st.integers(0, 1), current=st.integers(0, 1)), max_size=12)
_homes = st.builds(GeodeticPoint, st.floats(-90, 90), st.floats(-180, 180),
                   st.floats(-500, 9000))


def _key(item: MissionItem) -> tuple:
    return tuple("nan" if isinstance(v, float) and math.isnan(v) else v
                 for v in vars(item).values())


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(home=_homes, items=_items)
def test_writer_round_trip_property(tmp_path: Path, home: GeodeticPoint,
                                    items: list[MissionItem]) -> None:
    path = write_wpl(tmp_path / "rt.waypoints", home, items)
    home_row, read = read_wpl_items(path)
    assert home_row is not None
    assert (home_row.x, home_row.y, home_row.z) == (home.lat_deg, home.lon_deg, home.alt_m)
    expected = [MissionItem(**{**vars(i), "seq": n}) for n, i in enumerate(items, start=1)]
    assert [_key(i) for i in read] == [_key(i) for i in expected]
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(items) + 1
    for wp, item in zip(loader.wpoints[1:], expected):
        assert (wp.seq, wp.frame, wp.command, wp.current, wp.autocontinue) == (
            item.seq, item.frame, item.command, item.current, item.autocontinue)
        for got, want in zip((wp.param1, wp.param2, wp.param3, wp.param4, wp.x, wp.y, wp.z),
                             (item.param1, item.param2, item.param3, item.param4, item.x,
                              item.y, item.z)):
            assert got == want or (math.isnan(got) and math.isnan(want))

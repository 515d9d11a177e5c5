"""The readers' fast paths (whole columns at once, plain comparisons) give exactly what the
field-by-field readers give, and step aside (None) wherever those would refuse."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavplan.errors import InputError
from mavplan.mission import ranges as R
from mavplan.mission.model import GeodeticPoint
from mavplan.mission.qgc_plan import _checked_simple_item, _plain_simple_item, _plain_simple_items
from mavplan.mission.wpl import _parse_line, _parse_lines_at_once
from mavplan.mission.yaml_format import _plain_waypoints
from mavplan.mission.yaml_format import _Reader as _YamlReader

SOURCE = Path("m.waypoints")
NUMBERS = (st.floats(allow_nan=True, allow_infinity=True, width=64)
           | st.sampled_from([0.0, -0.0, 1e38, 3.5e38, -3.5e38, 1e308, 90.0, 90.5, -180.0,
                              180.1, 2**31 / 1e7, 5e-324]))
INTS = st.integers(-3, 70_000) | st.sampled_from([2**63, -(2**63) - 1, 10**30])


def _same(a: list | object, b: list | object) -> bool:
    """Equal items, NaN fields equal to NaN (as the field-by-field readers write them)."""
    def key(item: object) -> tuple:
        return tuple("nan" if isinstance(v, float) and math.isnan(v) else (type(v), v)
                     for v in dataclasses.astuple(item))
    a_list = a if isinstance(a, list) else [a]
    b_list = b if isinstance(b, list) else [b]
    return [key(i) for i in a_list] == [key(i) for i in b_list]


def _line(seq: int, current: int, frame: int, command: int, floats: list[float],
          auto: int, spacing: str) -> str:
    cells = [str(seq), str(current), str(frame), str(command),
             *(repr(v) if math.isfinite(v) else str(v) for v in floats), str(auto)]
    return spacing.join(cells)


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(rows=st.lists(st.tuples(st.integers(0, 100_001), st.integers(-1, 2),
                               st.sampled_from([0, 3, 5, 6, 1, 21, 22, 99, 256]),
                               INTS, st.lists(NUMBERS, min_size=7, max_size=7),
                               st.integers(-1, 2), st.sampled_from(["\t", " ", " \t  "])),
                     min_size=1, max_size=6))
def test_wpl_columns_at_once_are_the_lines_one_by_one(rows: list) -> None:
    lines = [_line(*row) for row in rows]
    fast = _parse_lines_at_once(lines)
    try:
        slow = [_parse_line(SOURCE, k + 2, line) for k, line in enumerate(lines)]
    except InputError:
        assert fast is None     # the line-by-line reader names the problem
        return
    if fast is not None:
        assert _same(fast, slow)
    else:   # declined although every line is fine: only an overflow of numpy's integers
        assert any(abs(row[3]) >= 2**63 for row in rows)


def test_wpl_fast_path_takes_the_usual_file() -> None:
    lines = ["1\t0\t3\t16\t0\t0\t0\tnan\t47.3981917\t8.5453291\t20.0\t1",
             "2 0 3 178 1 5 -1 0 0 0 0 1", "3\t0\t6\t16\t2.5\t0\t0\t0\t-47.5\t-179.9\t25\t1"]
    fast = _parse_lines_at_once(lines)
    assert fast is not None
    assert _same(fast, [_parse_line(SOURCE, k + 2, line) for k, line in enumerate(lines)])


VALUES = NUMBERS | st.none() | st.booleans() | INTS | st.just("16")


@settings(max_examples=400, deadline=None, derandomize=True, database=None)
@given(command=VALUES, frame=VALUES, auto=VALUES, params=st.lists(VALUES, min_size=6,
                                                                   max_size=8),
       drop=st.sampled_from([None, "command", "params", "autoContinue"]))
def test_plan_items_in_plain_comparisons_are_the_checked_ones(command, frame, auto, params,
                                                              drop) -> None:
    raw = {"type": "SimpleItem", "command": command, "frame": frame, "params": params,
           "autoContinue": auto}
    if drop:
        del raw[drop]
    plain = _plain_simple_item(raw, 4)
    try:
        checked = _checked_simple_item(Path("m.plan"), raw, 4)
    except InputError:
        assert plain is None
        return
    assert plain is None or _same(plain, checked)


def test_items_fit_is_item_fits_over_columns() -> None:
    from mavplan.mission.model import MissionItem
    good = [MissionItem(seq=k, frame=3, command=16, x=47.0, y=8.0, z=10.0) for k in range(5)]
    columns = lambda items: (  # noqa: E731
        [i.seq for i in items], [i.command for i in items], [i.frame for i in items],
        [i.autocontinue for i in items], [i.current for i in items],
        [[i.param1, i.param2, i.param3, i.param4, i.z] for i in items],
        [i.x for i in items], [i.y for i in items])
    assert R.items_fit(*columns(good)) and all(R.item_fits(i) for i in good)
    for bad in (MissionItem(seq=9, frame=3, command=16, x=91.0, y=8.0),
                MissionItem(seq=9, frame=99, command=16),
                MissionItem(seq=9, frame=3, command=16, param1=1e39),
                MissionItem(seq=9, frame=1, command=16, x=3e5)):
        assert not R.item_fits(bad) and not R.items_fit(*columns(good + [bad]))
    nan = MissionItem(seq=9, frame=3, command=16, param1=math.nan, param4=-math.inf)
    assert R.item_fits(nan) and R.items_fit(*columns(good + [nan]))


YAML_NUMBERS = (NUMBERS | st.integers(-200_000, 200_000) | st.sampled_from(
    [10**400, True, "1e-3", "5", None, 99_999.99, 100_000.0, 70_710.7, 70_711.0, 10_000,
     -10_000.5]))
YAML_HOME = GeodeticPoint(47.397742, 8.545594, 488.0)


def _yaml_row(frame: str, values: list, down: bool, extra: str | None) -> dict:
    keys = (["north_m", "east_m", "down_m" if down else "alt_m"] if frame == "local"
            else ["lat_deg", "lon_deg", "alt_m"])
    row = dict(zip(keys, values))
    if extra is not None:
        row[extra] = 1.0
    return row


@settings(max_examples=400, deadline=None, derandomize=True, database=None)
@given(frame=st.sampled_from(["local", "global"]),
       rows=st.lists(st.tuples(st.lists(YAML_NUMBERS, min_size=3, max_size=3), st.booleans(),
                               st.sampled_from([None] * 6 + ["hold_s", "speed_m_s", "color"])),
                     min_size=1, max_size=5),
       repeat=st.booleans())
def test_yaml_waypoints_at_once_are_the_waypoints_one_by_one(frame: str, rows: list,
                                                             repeat: bool) -> None:
    raws = [_yaml_row(frame, *row) for row in rows]
    if frame == "global":   # mostly near home, so that most rows are plain
        for raw in raws:
            for key, centre in (("lat_deg", YAML_HOME.lat_deg), ("lon_deg", YAML_HOME.lon_deg)):
                if type(raw.get(key)) is float and math.isfinite(raw[key]):
                    raw[key] = centre + (raw[key] % 1.0) * 1e-2
    if repeat:
        raws.append(dict(raws[-1]))          # the same point twice: merged or refused
    fast = _plain_waypoints(raws, frame, YAML_HOME)
    reader = _YamlReader(Path("m.yaml"))
    try:
        slow = [reader.waypoint(raw, f"waypoints[{k}]", frame, YAML_HOME, source_seq=k)
                for k, raw in enumerate(raws)]
    except InputError:
        assert fast is None                  # the one-by-one reader names the problem
        return
    if fast is not None:
        assert fast == slow                  # dataclass equality: every field, exactly
        assert not repeat
    elif not repeat and not any(row[2] for row in rows):
        # declined although every row reads: only near a limit (100 km) or a short leg
        points = [w.position.as_tuple() for w in slow]
        near = any(math.hypot(p[0], p[1]) > 99_000 for p in points) if frame == "local" \
            else True
        short = any(math.dist(a, b) <= 0.02 for a, b in zip(points, points[1:]))
        assert near or short, raws


def test_yaml_fast_path_takes_the_usual_waypoints() -> None:
    raws = [{"north_m": 0, "east_m": 0, "alt_m": 10}, {"north_m": 40.5, "east_m": -3,
                                                        "down_m": -12.25}]
    fast = _plain_waypoints(raws, "local", YAML_HOME)
    assert fast is not None and [w.position.as_tuple() for w in fast] == [
        (0.0, 0.0, -10.0), (40.5, -3.0, -12.25)]
    assert [w.source_seq for w in fast] == [0, 1]


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(rows=st.lists(st.tuples(VALUES, VALUES, VALUES, st.lists(VALUES, min_size=6, max_size=8)),
                     min_size=1, max_size=5),
       kind=st.sampled_from(["SimpleItem"] * 5 + ["ComplexItem", None]))
def test_plan_items_at_once_are_the_items_one_by_one(rows: list, kind: str | None) -> None:
    raws = [{"type": "SimpleItem", "command": c, "frame": f, "autoContinue": a, "params": p}
            for c, f, a, p in rows]
    raws[-1]["type"] = kind
    fast = _plain_simple_items(raws, 1)
    try:
        slow = [_checked_simple_item(Path("m.plan"), raw, 1 + k) for k, raw in enumerate(raws)]
    except InputError:
        assert fast is None
        return
    if kind != "SimpleItem":
        assert fast is None
    elif fast is not None:
        assert _same(fast, slow)


def test_plan_fast_path_takes_the_usual_items() -> None:
    raws = [{"type": "SimpleItem", "command": 22, "frame": 3, "autoContinue": True,
             "params": [0, 0, 0, None, 47.39, 8.54, 15]},
            {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
             "params": [2.5, 0.0, 0, -90.0, 47.391, 8.541, 20.0]},
            {"type": "SimpleItem", "command": 178, "frame": 2, "autoContinue": 1,
             "params": [1, 5, -1, 0, None, None, 0]}]
    fast = _plain_simple_items(raws, 1)
    assert fast is not None
    assert _same(fast, [_checked_simple_item(Path("m.plan"), raw, 1 + k)
                        for k, raw in enumerate(raws)])


BUILD_HOME = GeodeticPoint(47.397742, 8.545594, 488.0)
ITEM_FLOATS = st.sampled_from([0.0, math.nan, 2.5, -1.0, 0.0005, 90000.0, 361.0, -90.0, 1500.0])


@st.composite
def _mission_items(draw: st.DrawFn) -> list:
    from mavplan.mission.model import MissionItem
    count = draw(st.integers(1, 40))
    items, lat, lon = [], BUILD_HOME.lat_deg, BUILD_HOME.lon_deg
    for seq in range(1, count + 1):
        if draw(st.integers(0, 9)) < 8:   # mostly plain: runs long enough to go at once
            lat += 4e-5
            items.append(MissionItem(seq=seq, frame=3, command=16, x=lat, y=lon, z=20.0))
            continue
        command = draw(st.sampled_from([16] * 12 + [82, 178, 19, 22, 21, 203, 93]))
        frame = draw(st.sampled_from([3] * 8 + [6, 0, 5, 10, 2]))
        if draw(st.integers(0, 9)) > 0:   # mostly a new point a few metres on
            lat += draw(st.sampled_from([1e-5, -3e-5, 4e-5, 1e-9, 1.0]))
            lon += draw(st.sampled_from([2e-5, -1e-5, 0.0, 5e-10]))
        x, y = draw(st.sampled_from([(lat, lon)] * 10 + [(0.0, 0.0), (math.nan, lon)]))
        z = draw(st.sampled_from([20.0] * 6 + [25.5, 0.0, 500.0, 12_000.0, math.nan, -3.0]))
        if frame in (0, 5) and z not in (0.0,) and math.isfinite(z):
            z += BUILD_HOME.alt_m
        p1, p2, p4 = (draw(st.sampled_from([0.0] * 6 + [math.nan]) | ITEM_FLOATS)
                      for _ in range(3))
        items.append(MissionItem(seq=seq, frame=frame, command=command, param1=p1, param2=p2,
                                 param4=p4, x=x, y=y, z=z))
    return items


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(items=_mission_items(), home_alt_known=st.booleans())
def test_runs_of_plain_waypoints_build_what_item_by_item_builds(items: list,
                                                                 home_alt_known: bool) -> None:
    from mavplan.mission.build import _Builder, project_items
    from mavplan.mission.model import Limits

    def build(at_once: bool) -> tuple | str:
        builder = _Builder(Path("m.plan"), BUILD_HOME, home_alt_known, Limits(),
                           projected=project_items(items, BUILD_HOME))
        try:
            if at_once:
                builder.items(items)
            else:
                for item in items:
                    builder.item(item)
        except InputError as error:
            return str(error)
        return (builder.waypoints, builder.not_flown, builder.end_action, builder.speed_m_s)

    assert build(True) == build(False)


def test_a_long_run_of_waypoints_is_built_at_once() -> None:
    from mavplan.mission.build import _Builder, project_items
    from mavplan.mission.model import Limits, MissionItem
    items = [MissionItem(seq=k, frame=3, command=16, x=BUILD_HOME.lat_deg + k * 1e-5,
                         y=BUILD_HOME.lon_deg, z=20.0) for k in range(1, 30)]
    builder = _Builder(Path("m.plan"), BUILD_HOME, True, Limits(),
                       projected=project_items(items, BUILD_HOME))
    builder.item(items[0])                     # the take-off point and the first waypoint
    assert builder.plain_waypoints(items, 1) == (28, 28)
    assert [w.source_seq for w in builder.waypoints[-28:]] == list(range(2, 30))


def test_many_makes_the_instances_the_constructor_makes() -> None:
    from mavplan.mission.model import Limits, MissionItem, PositionNed, Waypoint, many
    rows = [(k, 3, 16, 0.5, math.nan, -0.0, 90.0, 47.0 + k, 8.5, 20.0, 1, 0, 0) for k in range(4)]
    made, built = many(MissionItem, rows), [MissionItem(*row) for row in rows]
    assert _same(made, built) and [hash(m) for m in made[1:]] == [hash(b) for b in built[1:]]
    assert made[2] == built[2] and made[2].x == 49.0 and type(made[2]) is MissionItem
    with pytest.raises(dataclasses.FrozenInstanceError):
        made[0].seq = 7
    position = many(PositionNed, [(1.0, 2.0, -3.0)])[0]
    waypoint = many(Waypoint, [(position, None, 2.0, None, 0.5, 4, None, 1.5)])[0]
    assert waypoint == Waypoint(PositionNed(1.0, 2.0, -3.0), hold_s=2.0,
                                acceptance_radius_m=0.5, source_seq=4, corridor_vertical_m=1.5)
    with pytest.raises(TypeError):
        many(PositionNed, [(1.0, 2.0)])          # every field, in order
    with pytest.raises(TypeError):
        many(dict, [()])                          # frozen dataclasses only
    assert many(Limits, [(1.0, 2.0, 3.0, 4.0, 5.0)]) == [Limits(1.0, 2.0, 3.0, 4.0, 5.0)]

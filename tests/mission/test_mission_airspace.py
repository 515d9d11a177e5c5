"""The airspace model and its readers: QGC .plan geoFence versions 1 and 2, the shared
geofence sample, the YAML ``fence:`` section and corridors, ``compile --fence`` with a WPL
mission, survey corridors, and every bad fence/corridor refused in one line through the CLI."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pymap3d
import pytest
from matplotlib.path import Path as MplPath

from mavplan.cli.main import main
from mavplan.errors import InputError
from mavplan.mission import load_mission
from mavplan.mission.airspace import (DEFAULT_CORRIDOR_M, DEFAULT_CORRIDOR_VERTICAL_M,
                                      DEFAULT_FENCE_MARGIN_M, Airspace, polygon_contains,
                                      polygon_problem)
from mavplan.plan import load_plan

HOME = (47.397742, 8.545594, 488.0)  # lat°, lon°, m AMSL (missions/campus_loop.waypoints)
QGC = "missions/qgc"
REPO = Path(__file__).resolve().parents[2]


def latlon(north_m: float, east_m: float) -> list[float]:
    """The point `north_m`, `east_m` from HOME at the home altitude, [lat°, lon°]."""
    lat, lon, _ = pymap3d.ned2geodetic(north_m, east_m, 0.0, *HOME)
    return [float(lat), float(lon)]


def local(lat_lon) -> tuple[float, float]:
    """pymap3d's tangent-plane north/east of a point at the home altitude."""
    north, east, _ = pymap3d.geodetic2ned(lat_lon[0], lat_lon[1], HOME[2], *HOME)
    return float(north), float(east)


def square(north_m: float, east_m: float, half_m: float) -> list[list[float]]:
    return [latlon(north_m + dn * half_m, east_m + de * half_m)
            for dn, de in ((-1, -1), (-1, 1), (1, 1), (1, -1))]


def simple(command: int, north_m: float, east_m: float, alt_m: float) -> dict:
    lat, lon = latlon(north_m, east_m)
    return {"type": "SimpleItem", "command": command, "frame": 3, "autoContinue": True,
            "params": [0, 0, 0, None, lat, lon, alt_m]}


def plan_doc(geofence: dict | None = None, *, mission: bool = True,
             rally: list | None = None) -> dict:
    doc: dict = {"fileType": "Plan", "version": 1, "groundStation": "test"}
    if mission:
        doc["mission"] = {"version": 2, "firmwareType": 12, "vehicleType": 2,
                          "plannedHomePosition": list(HOME),
                          "items": [simple(22, 0, 0, 15), simple(16, 40, 30, 20),
                                    simple(16, -30, 50, 20)]}
    if geofence is not None:
        doc["geoFence"] = geofence
    if rally is not None:
        doc["rallyPoints"] = {"version": 2, "points": rally}
    return doc


def write(path: Path, doc: dict | str) -> Path:
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def v2(polygons=(), circles=()) -> dict:
    return {"version": 2, "polygons": list(polygons), "circles": list(circles)}


def polygon(points, inclusion=True, **extra) -> dict:
    return {"version": 1, "inclusion": inclusion, "polygon": points, **extra}


def circle(north_m, east_m, radius, inclusion=False) -> dict:
    return {"version": 1, "inclusion": inclusion,
            "circle": {"center": latlon(north_m, east_m), "radius": radius}}


# -- .plan: both geoFence layouts ------------------------------------------------------

def test_plan_fence_version_1_and_2_give_the_same_shapes(tmp_path: Path) -> None:
    keep_in = square(0, 0, 300)
    old = load_mission(write(tmp_path / "v1.plan", plan_doc(
        {"version": 1, "polygon": keep_in, "breachReturn": latlon(10, 10)})))
    new = load_mission(write(tmp_path / "v2.plan", plan_doc(v2(
        [polygon(keep_in, maxAltitude=80)], [circle(100, -120, 35.5)]))))
    # Version 1's single polygon is an inclusion fence: the same FENCE items as version 2's.
    assert [f.command for f in old.fence] == [5001] * 4
    assert old.fence == new.fence[:4] and [f.command for f in new.fence] == [5001] * 4 + [5004]
    assert {f.param1 for f in old.fence} == {4.0} and old.fence[0].current == 1
    assert old.airspace.polygons == new.airspace.polygons
    (keep,) = old.airspace.polygons
    assert keep.inclusion and keep.label == "geoFence polygon 0"
    np.testing.assert_allclose(keep.vertices_ne_m, [local(p) for p in keep_in], atol=1e-9)
    np.testing.assert_allclose(keep.vertices_ne_m, [(-300, -300), (-300, 300), (300, 300),
                                                    (300, -300)], atol=0.01)
    assert old.airspace.circles == () and old.airspace.max_alt_m is None
    (tower,) = new.airspace.circles
    assert (tower.radius_m, tower.inclusion, tower.label) == (35.5, False, "geoFence circle 0")
    np.testing.assert_allclose(tower.center_ne_m, (100, -120), atol=1e-3)
    assert new.airspace.max_alt_m == 80.0  # the inclusion polygon's maxAltitude
    assert new.airspace.margin_m == DEFAULT_FENCE_MARGIN_M


def test_plan_fence_version_1_empty_is_no_fence(tmp_path: Path) -> None:
    mission = load_mission(write(tmp_path / "v1.plan", plan_doc({"version": 1, "polygon": []})))
    assert mission.fence == () and mission.airspace == Airspace() and mission.airspace.empty


def test_maxaltitude_of_exclusion_polygons_is_not_a_ceiling(tmp_path: Path) -> None:
    mission = load_mission(write(tmp_path / "f.plan", plan_doc(v2([
        polygon(square(0, 0, 500), maxAltitude=150),
        polygon(square(0, 0, 400), maxAltitude=120),
        polygon(square(200, 200, 20), inclusion=False, maxAltitude=30),
        polygon(square(-200, 0, 20), inclusion=False, maxAltitude=0)]))))
    assert mission.airspace.max_alt_m == 120.0  # the lowest inclusion ceiling
    assert [p.inclusion for p in mission.airspace.polygons] == [True, True, False, False]


def test_shared_geofence_plan_in_local_metres(testdata: Path) -> None:
    path = testdata / QGC / "px4_multicopter_mission_geofence_avoid.plan"
    raw = json.loads(path.read_text())
    home = raw["mission"]["plannedHomePosition"]
    mission = load_mission(path)
    airspace = mission.airspace
    (tower,) = airspace.circles
    assert tower.radius_m == 111.05361447891983 and not tower.inclusion
    center = raw["geoFence"]["circles"][0]["circle"]["center"]
    north, east, _ = pymap3d.geodetic2ned(*center, home[2], *home)
    assert tower.center_ne_m == pytest.approx((north, east), abs=1e-9)
    assert tower.center_ne_m == pytest.approx((-271.068, -205.661), abs=1e-3)
    # An independent check of the projection: the great-circle distance home -> centre.
    lat0, lat1 = math.radians(home[0]), math.radians(center[0])
    dlat, dlon = lat1 - lat0, math.radians(center[1] - home[1])
    arc = 2 * math.asin(math.sqrt(math.sin(dlat / 2) ** 2
                                  + math.cos(lat0) * math.cos(lat1) * math.sin(dlon / 2) ** 2))
    assert math.hypot(*tower.center_ne_m) == pytest.approx(6_371_008.8 * arc, rel=2e-3)
    assert [(p.label, p.inclusion, len(p.vertices_ne_m)) for p in airspace.polygons] == [
        ("geoFence polygon 0", False, 4), ("geoFence polygon 1", True, 4)]
    for shape, raw_polygon in zip(airspace.polygons, raw["geoFence"]["polygons"]):
        expected = [pymap3d.geodetic2ned(*v, home[2], *home)[:2] for v in raw_polygon["polygon"]]
        np.testing.assert_allclose(shape.vertices_ne_m, expected, atol=1e-9)
    assert airspace.polygons[1].vertices_ne_m[0] == pytest.approx((249.918, -795.995), abs=1e-3)
    assert airspace.max_alt_m is None and not airspace.empty
    # Home is inside the inclusion polygon and outside both exclusion fences.
    assert polygon_contains(airspace.polygons[1].vertices_ne_m, (0.0, 0.0))
    assert not polygon_contains(airspace.polygons[0].vertices_ne_m, (0.0, 0.0))


# -- YAML -----------------------------------------------------------------------------

YAML_FENCE = """
name: fenced
home: {{lat_deg: {lat}, lon_deg: {lon}, alt_m: {alt}}}
corridor_m: 6
corridor_vertical_m: 2.5
waypoints:
  - {{north_m: 0, east_m: 0, alt_m: 10}}
  - {{north_m: 60, east_m: 20, alt_m: 15, corridor_m: 3}}
  - {{north_m: 90, east_m: -40, alt_m: 15, corridor_vertical_m: 1.5}}
  - {{north_m: 10, east_m: 10, alt_m: 10}}
fence:
  max_alt_m: 60
  margin_m: 2.5
  circles:
    - {{center: {tower}, radius_m: 12, inclusion: false, name: tower}}
    - {{center: {ring}, radius_m: 400, inclusion: true}}
  polygons:
    - {{points: {field}, inclusion: true, name: field}}
"""


def yaml_fence_text(**changes: object) -> str:
    values = dict(lat=HOME[0], lon=HOME[1], alt=HOME[2], tower=latlon(-40, 80),
                  ring=latlon(20, 0), field=square(50, 0, 150))
    values.update(changes)
    return YAML_FENCE.format(**values)


def test_yaml_fence_and_corridors(tmp_path: Path) -> None:
    mission = load_mission(write(tmp_path / "m.yaml", yaml_fence_text()))
    airspace = mission.airspace
    assert (airspace.max_alt_m, airspace.margin_m) == (60.0, 2.5)
    tower, ring = airspace.circles
    assert (tower.label, tower.inclusion, tower.radius_m) == ("fence circle 'tower'", False, 12)
    assert (ring.label, ring.inclusion, ring.radius_m) == ("fence circle 1", True, 400)
    assert tower.center_ne_m == pytest.approx(local(latlon(-40, 80)), abs=1e-9)
    (field,) = airspace.polygons
    assert field.label == "fence polygon 'field'" and field.inclusion
    np.testing.assert_allclose(field.vertices_ne_m, [(-100, -150), (-100, 150), (200, 150),
                                                     (200, -150)], atol=0.01)
    # Corridors: mission-wide values, and the waypoints' own on the legs arriving there.
    assert (mission.corridor_m, mission.corridor_vertical_m) == (6.0, 2.5)
    assert [(w.corridor_m, w.corridor_vertical_m) for w in mission.waypoints] == [
        (None, None), (3.0, None), (None, 1.5), (None, None)]
    # The FENCE items are the .plan reader's conversion of the same shapes.
    same = load_mission(write(tmp_path / "same.plan", plan_doc(v2(
        [polygon(square(50, 0, 150))],
        [circle(-40, 80, 12), circle(20, 0, 400, inclusion=True)]))))
    assert mission.fence == same.fence
    assert [f.command for f in mission.fence] == [5001] * 4 + [5004, 5003]
    assert [p.vertices_ne_m for p in same.airspace.polygons] == [field.vertices_ne_m]


def test_yaml_without_fence_has_the_defaults(missions_dir: Path) -> None:
    for name in ("paper_three_sections.yaml", "campus_loop.waypoints"):
        mission = load_mission(missions_dir / name)
        assert mission.airspace == Airspace() and mission.airspace.empty and mission.fence == ()
        assert (mission.corridor_m, mission.corridor_vertical_m) == (
            DEFAULT_CORRIDOR_M, DEFAULT_CORRIDOR_VERTICAL_M) == (10.0, 5.0)
        assert all(w.corridor_m is None and w.corridor_vertical_m is None
                   for w in mission.waypoints)


def test_yaml_fence_compiles_and_the_plan_keeps_it(tmp_path: Path, capsys) -> None:
    out = tmp_path / "plan.json"
    code = main(["compile", str(write(tmp_path / "m.yaml", yaml_fence_text())), "-o",
                 str(out), "-q"])
    assert code == 0, capsys.readouterr().err
    assert load_plan(out).fence == load_mission(tmp_path / "m.yaml").fence


# -- compile --fence with a WPL mission ------------------------------------------------

def test_compile_wpl_with_fence_from_a_plan(missions_dir: Path, tmp_path: Path,
                                           capsys) -> None:
    fence_doc = plan_doc(v2([polygon(square(50, 50, 400))], [circle(-60, 150, 20)]),
                         mission=False, rally=[latlon(-20, -20) + [30.0]])
    fence_path = write(tmp_path / "site.plan", fence_doc)
    wpl = missions_dir / "campus_loop.waypoints"
    out = tmp_path / "loop.json"
    code = main(["compile", str(wpl), "--fence", str(fence_path), "-o", str(out), "-q"])
    assert code == 0, capsys.readouterr().err
    plan = load_plan(out)
    assert [f.command for f in plan.fence] == [5001] * 4 + [5004]
    assert [(r.command, r.z) for r in plan.rally] == [(5100, 30.0)]
    mission = load_mission(wpl, fence_path=fence_path)
    assert plan.fence == mission.fence and plan.rally == mission.rally
    assert load_mission(wpl).fence == ()  # the WPL file itself has none
    (keep_in,) = mission.airspace.polygons
    np.testing.assert_allclose(keep_in.vertices_ne_m, [(-350, -350), (-350, 450), (450, 450),
                                                       (450, -350)], atol=0.01)
    assert mission.airspace.circles[0].center_ne_m == pytest.approx((-60, 150), abs=1e-3)


def test_fence_from_the_shared_version_1_plan_without_mission(testdata: Path,
                                                             missions_dir: Path) -> None:
    path = testdata / QGC / "mavsdk_qgroundcontrol_sample_without_mission.plan"
    mission = load_mission(missions_dir / "campus_loop.waypoints", fence_path=path)
    assert mission.fence == () and mission.airspace.empty


def test_corridor_options_override_the_mission_wide_corridor(missions_dir: Path,
                                                            tmp_path: Path, capsys) -> None:
    from mavplan.mission.fences import with_corridors
    yaml_path = write(tmp_path / "m.yaml", yaml_fence_text())
    mission = with_corridors(load_mission(yaml_path), 4.5, 0.75)
    assert (mission.corridor_m, mission.corridor_vertical_m) == (4.5, 0.75)
    assert mission.waypoints[1].corridor_m == 3.0  # a waypoint's own corridor stays
    assert with_corridors(mission) is mission
    code = main(["compile", str(missions_dir / "campus_loop.waypoints"), "-o",
                 str(tmp_path / "p.json"), "--corridor", "3", "--corridor-vertical", "1", "-q"])
    assert code == 0, capsys.readouterr().err


# -- survey corridors ------------------------------------------------------------------

def test_survey_legs_get_half_the_transect_spacing(missions_dir: Path) -> None:
    path = missions_dir / "campus_survey.plan"
    raw = json.loads(path.read_text())["mission"]["items"]
    (survey,) = [i for i in raw if i.get("type") == "ComplexItem"]
    spacing = survey["TransectStyleComplexItem"]["CameraCalc"]["AdjustedFootprintSide"]
    assert spacing == 20
    mission = load_mission(path)
    before = raw[:raw.index(survey)]
    assert all(i["type"] == "SimpleItem" for i in before)
    first = len(before) + 1  # the survey's first item number (QGC's, from 1)
    end = first + len(survey["TransectStyleComplexItem"]["Items"])
    inside = [first <= (w.source_seq if w.source_seq is not None else -1) < end
              for w in mission.waypoints]
    for index, waypoint in enumerate(mission.waypoints):
        within = index > 0 and inside[index] and inside[index - 1]
        assert waypoint.corridor_m == (spacing / 2 if within else None), index
    assert sum(w.corridor_m == 10.0 for w in mission.waypoints) == 9  # 10 survey points


def test_shared_survey_and_corridor_scan_spacing(testdata: Path, tmp_path: Path) -> None:
    path = testdata / QGC / "mavsdk_qgroundcontrol_sample_with_survey.plan"
    mission = load_mission(path)
    corridors = [w.corridor_m for w in mission.waypoints]
    # take-off point, the leg into the survey, then the survey's legs (spacing 25 m)
    assert corridors[:2] == [None, None] and set(corridors[2:]) == {12.5}
    doc = json.loads(path.read_text())
    survey = doc["mission"]["items"][1]
    survey["complexItemType"] = "CorridorScan"
    survey["TransectStyleComplexItem"]["CameraCalc"]["AdjustedFootprintSide"] = 8
    scan = load_mission(write(tmp_path / "scan.plan", doc))
    assert {w.corridor_m for w in scan.waypoints[2:]} == {4.0}
    survey["TransectStyleComplexItem"]["CameraCalc"]["AdjustedFootprintSide"] = 0.4
    single = load_mission(write(tmp_path / "single.plan", doc))  # QGC: one transect
    assert {w.corridor_m for w in single.waypoints} == {None}


# -- polygon geometry ------------------------------------------------------------------

def test_polygon_contains_agrees_with_matplotlib() -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        count = int(rng.integers(3, 12))
        angles = np.sort(rng.uniform(0, 2 * np.pi, count))
        radii = rng.uniform(20, 100, count)
        star = np.column_stack([radii * np.cos(angles), radii * np.sin(angles)])
        if polygon_problem([tuple(v) for v in star]) is not None:
            continue  # a near-collinear draw
        points = rng.uniform(-110, 110, (300, 2))
        expected = MplPath(star).contains_points(points)
        assert (polygon_contains(star, points) == expected).all()


def test_valid_polygons_pass_and_concave_ones_too() -> None:
    rng = np.random.default_rng(11)
    for _ in range(50):
        count = int(rng.integers(5, 40))
        angles = np.sort(rng.choice(3600, count, replace=False)) * (2 * np.pi / 3600)
        radii = rng.uniform(50, 100, count)  # star-shaped about the origin: simple
        star = [(r * math.cos(a), r * math.sin(a)) for r, a in zip(radii, angles)]
        assert polygon_problem(star) is None
    concave = [(0, 0), (100, 0), (100, 100), (50, 30), (0, 100)]
    assert polygon_problem(concave) is None
    assert "cross" in polygon_problem([(0, 0), (100, 100), (100, 0), (0, 100)])
    assert "0 vertices" in polygon_problem([])


# -- bad input: one line, exit 2, nothing written ----------------------------------------

def refused(tmp_path: Path, capsys, mission: Path, *extra: object) -> str:
    out = tmp_path / "out.json"
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main(["compile", str(mission), "-o", str(out), *map(str, extra)])
    stdout, err = capsys.readouterr()
    assert code == 2, (stdout, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err and stdout == "", err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == before
    return lines[0]


BAD_PLAN_FENCES = [
    (v2([polygon([latlon(100, 0), latlon(150, 50), latlon(150, 0), latlon(100, 50)],
                 inclusion=False)]),
     "geoFence polygon 0: self-intersecting: edges 0-1 and 2-3 cross"),
    (v2([polygon([latlon(100, 0), latlon(200, 0), latlon(200, 100), latlon(150, 0),
                  latlon(100, 100)], inclusion=False)]),
     "geoFence polygon 0: self-intersecting: edges"),
    (v2([polygon([latlon(100, 0), latlon(200, 0), latlon(200, 100), latlon(200, 50)],
                 inclusion=False)]),
     "geoFence polygon 0: self-intersecting: the boundary turns back on itself at vertex 2"),
    (v2([polygon([latlon(100, 0), latlon(150, 0)], inclusion=False)]),
     "geoFence polygon 0: has 2 vertices; a polygon needs at least 3 distinct vertices"),
    (v2([polygon(square(0, 0, 500)), polygon([], inclusion=False)]),
     "geoFence polygon 1: has 0 vertices"),
    (v2([polygon([latlon(100, 0), latlon(150, 0), latlon(200, 0)], inclusion=False)]),
     "geoFence polygon 0: has zero area (its vertices lie on one line"),
    (v2([polygon(square(150, 0, 20) + square(150, 0, 20)[:1], inclusion=False)]),
     "geoFence polygon 0: vertices 4 and 0 are the same point (within 1 cm) (do not repeat "
     "the first vertex"),
    (v2([polygon(square(150, 0, 50))]),
     "geoFence polygon 0: inclusion fence leaves out home (home is 100.00 m outside it)"),
    (v2([polygon(square(5, 0, 50), inclusion=False)]),
     "geoFence polygon 0: exclusion fence contains home (home is 45.00 m inside it)"),
    (v2([], [circle(10, 0, 30)]),
     "geoFence circle 0: exclusion fence contains home (home is 20.00 m inside the 30 m "
     "circle)"),
    (v2([], [circle(100, 0, 50, inclusion=True)]),
     "geoFence circle 0: inclusion fence leaves out home (home is 50.00 m outside the 50 m "
     "circle)"),
    (v2([], [circle(100, 0, 0)]), "geoFence circle 0 radius: must be within (0, 100 000] m, got 0"),
    (v2([], [circle(100, 0, -3)]), "geoFence circle 0 radius: must be within (0, 100 000] m"),
    (v2([polygon(square(0, 0, 500), maxAltitude=-5)]),
     "geoFence polygon 0: maxAltitude must be a number of metres >= 0"),
    (v2([polygon(square(200_000, 0, 50), inclusion=False)]),
     "geoFence polygon 0: vertex 0 is 200 km from home (limit 100 km)"),
    ({"version": 1, "polygon": [latlon(100, 0), latlon(150, 50), latlon(150, 0),
                                latlon(100, 50)]},
     "geoFence polygon 0: self-intersecting"),
    ({"version": 1, "polygon": square(300, 0, 50)},
     "geoFence polygon 0: inclusion fence leaves out home"),
]


@pytest.mark.parametrize("geofence, expected", BAD_PLAN_FENCES)
def test_bad_plan_fences_refused(tmp_path: Path, capsys, geofence: dict,
                                 expected: str) -> None:
    path = write(tmp_path / "bad.plan", plan_doc(geofence))
    line = refused(tmp_path, capsys, path)
    assert line.startswith(f"mavplan: error: {path}: {expected}"), line
    with pytest.raises(InputError):  # the library raises the same
        load_mission(path)


@pytest.mark.parametrize("geofence, expected", BAD_PLAN_FENCES[:6])
def test_bad_fence_files_refused(missions_dir: Path, tmp_path: Path, capsys, geofence: dict,
                                 expected: str) -> None:
    fence = write(tmp_path / "site.plan", plan_doc(geofence, mission=False))
    line = refused(tmp_path, capsys, missions_dir / "campus_loop.waypoints", "--fence", fence)
    assert line.startswith(f"mavplan: error: {fence}: {expected}"), line


BAD_YAML = [
    ({}, "fence circle 'tower': radius must be a finite number "
     "of metres > 0, got 0", ("radius_m: 12", "radius_m: 0")),
    ({}, "fence.circles[0].radius_m: must be finite, got inf",
     ("radius_m: 12", "radius_m: .inf")),
    ({}, "fence.max_alt_m: ceiling must be a finite height above home > 0 m, got 0",
     ("max_alt_m: 60", "max_alt_m: 0")),
    ({}, "fence.max_alt_m: ceiling must be a finite height above home > 0 m, got -10",
     ("max_alt_m: 60", "max_alt_m: -10")),
    ({}, "fence.margin_m: margin must be a finite number of metres >= 0, got -0.5",
     ("margin_m: 2.5", "margin_m: -0.5")),
    ({}, "corridor_m: must be within (0, 10 000] m, got 0",
     ("corridor_m: 6", "corridor_m: 0")),
    ({}, "corridor_vertical_m: must be finite, got nan",
     ("corridor_vertical_m: 2.5", "corridor_vertical_m: .nan")),
    ({}, "waypoints[1].corridor_m: must be within (0, 10 000] m, got -3",
     ("corridor_m: 3}", "corridor_m: -3}")),
    ({}, "waypoints[2].corridor_vertical_m: must be within (0, 10 000] m, got 0",
     ("corridor_vertical_m: 1.5}", "corridor_vertical_m: 0}")),
    ({"tower": latlon(3, 3)}, "fence circle 'tower': exclusion fence contains home", None),
    ({"ring": latlon(500, 0)}, "fence circle 1: inclusion fence leaves out home", None),
    ({"field": square(300, 0, 100)}, "fence polygon 'field': inclusion fence leaves out home",
     None),
    ({"field": [latlon(-100, -100), latlon(200, 200), latlon(200, -100), latlon(-100, 200)]},
     "fence polygon 'field': self-intersecting: edges 0-1 and 2-3 cross", None),
    ({"field": "[]"}, "fence polygon 'field': has 0 vertices", None),
    ({}, "fence.circles[0]: unknown key 'radius' (allowed: center, inclusion, name, "
     "radius_m); did you mean 'radius_m'?", ("radius_m: 12", "radius: 12")),
    ({}, "fence.circles[1]: missing key 'inclusion'", (", inclusion: true}", "}")),
    ({}, "fence.circles[0].inclusion: must be true (stay inside) or false (stay outside), "
     "got 0", ("inclusion: false, name: tower", "inclusion: 0, name: tower")),
    ({}, "fence.circles[0].name: 'tower' names another fence too",
     ("name: field", "name: tower")),
    ({}, "fence: unknown key 'ceiling_m'", ("max_alt_m: 60", "ceiling_m: 60")),
    ({"tower": [95.0, 8.0]}, "fence.circles[0].center latitude: must be within [-90, 90] deg, got 95",
     None),
]


@pytest.mark.parametrize("values, expected, edit", BAD_YAML)
def test_bad_yaml_fences_and_corridors_refused(tmp_path: Path, capsys, values: dict,
                                               expected: str, edit) -> None:
    text = yaml_fence_text(**values)
    if edit is not None:
        assert edit[0] in text
        text = text.replace(edit[0], edit[1], 1)
    path = write(tmp_path / "bad.yaml", text)
    line = refused(tmp_path, capsys, path)
    assert line.startswith(f"mavplan: error: {path}: {expected}"), line


@pytest.mark.parametrize("options, expected", [
    (["--corridor", "0"], "--corridor: must be a number in (0, 10000] m, not '0'"),
    (["--corridor", "nan"], "--corridor: must be a number in (0, 10000] m, not 'nan'"),
    (["--corridor", "-4"], "--corridor: must be a number in (0, 10000] m, not '-4'"),
    (["--corridor-vertical", "inf"], "--corridor-vertical: must be a number in (0, 10000] m"),
    (["--corridor-vertical", "-2"], "--corridor-vertical: must be a number in (0, 10000] m"),
])
def test_bad_corridor_options_refused(missions_dir: Path, tmp_path: Path, capsys,
                                      options: list[str], expected: str) -> None:
    line = refused(tmp_path, capsys, missions_dir / "campus_loop.waypoints", *options)
    assert line.startswith(f"mavplan: error: {expected}"), line


def test_fence_option_refusals(missions_dir: Path, tmp_path: Path, capsys) -> None:
    wpl = missions_dir / "campus_loop.waypoints"
    missing = tmp_path / "nowhere.plan"
    assert refused(tmp_path, capsys, wpl, "--fence", missing).startswith(
        f"mavplan: error: {missing}: cannot read")
    fence = write(tmp_path / "site.plan", plan_doc(v2([polygon(square(0, 0, 500))]),
                                                   mission=False))
    fenced_yaml = write(tmp_path / "m.yaml", yaml_fence_text())
    line = refused(tmp_path, capsys, fenced_yaml, "--fence", fence)
    assert line.startswith(f"mavplan: error: {fence}: geoFence: {fenced_yaml} already has a "
                           "geofence or ceiling"), line
    not_plan = write(tmp_path / "site.json", {"fileType": "Mission"})
    assert refused(tmp_path, capsys, wpl, "--fence", not_plan).startswith(
        f"mavplan: error: {not_plan}: file: not a QGroundControl plan")
    assert refused(tmp_path, capsys, wpl, "--fence", fence, "-o", fence) == (
        f"mavplan: error: {fence}: -o: would overwrite the input {fence}")


def test_polygon_validity_agrees_with_shapely() -> None:
    shapely = pytest.importorskip("shapely")
    rng = np.random.default_rng(3)
    simple_count = crossed_count = 0
    for _ in range(400):
        count = int(rng.integers(4, 9))
        points = [tuple(p) for p in rng.uniform(-100, 100, (count, 2))]
        edges = [shapely.LineString([points[k], points[(k + 1) % count]])
                 for k in range(count)]
        gaps = [edges[a].distance(edges[b]) for a in range(count) for b in range(a + 2, count)
                if (b - a) % count not in (1, count - 1)]
        if any(0 < gap < 0.05 for gap in gaps):
            continue  # within a few cm: the 1 cm touching tolerance decides, not topology
        valid = shapely.Polygon(points).is_valid
        assert (polygon_problem(points) is None) == valid, points
        simple_count += valid
        crossed_count += not valid
    assert simple_count > 50 and crossed_count > 50  # both kinds were drawn


def test_polygon_vertex_limit() -> None:
    from mavplan.mission.airspace import MAX_POLYGON_VERTICES
    angles = np.linspace(0, 2 * np.pi, MAX_POLYGON_VERTICES + 1, endpoint=False)
    ring = [(1e4 * math.cos(a), 1e4 * math.sin(a)) for a in angles]
    assert polygon_problem(ring) == (f"has {MAX_POLYGON_VERTICES + 1} vertices, more than "
                                     f"{MAX_POLYGON_VERTICES} (no autopilot stores that many)")

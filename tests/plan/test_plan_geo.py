"""`export --geojson / --kml`: map files of a plan that a GeoJSON validator and a KML 2.2
reading accept, whose coordinates are the plan's own (track, waypoints, fences)."""

from __future__ import annotations

import dataclasses
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import geojson
import numpy as np
import pytest

from mavplan.cli.main import main
from mavplan.compiler import compile_mission
from mavplan.geo_formats import KML_NS, to_geojson, to_kml
from mavplan.mission import load_mission
from mavplan.mission.geodesy import geodetic_to_ned, ned_to_geodetic
from mavplan.plan import save_plan
from mavplan.plan_geo import TRACK_RATE_HZ, plan_features

K = f"{{{KML_NS}}}"
GEOMETRIES = {"Point", "LineString", "Polygon"}


@pytest.fixture(scope="module")
def survey(missions_dir: Path, tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    """The campus survey (a polygon and a circle fence) compiled and saved."""
    plan = compile_mission(load_mission(missions_dir / "campus_survey.plan"))
    path = tmp_path_factory.mktemp("geo") / "survey.mavplan.json"
    save_plan(plan, path)
    return plan, path


def _shoelace(ring_lon_lat: np.ndarray) -> float:
    x, y = ring_lon_lat[:, 0], ring_lon_lat[:, 1]
    return float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))


def test_geojson_is_valid_and_holds_the_plan(survey, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    plan, path = survey
    out = tmp_path / "survey.geojson"
    assert main(["export", str(path), "--geojson", str(out)]) == 0
    assert "23 waypoints, 2 fences" in capsys.readouterr().out
    checked = geojson.loads(out.read_text())
    assert checked.is_valid, checked.errors()
    # the numbers from the text itself: the geojson objects round positions to 6 decimals
    collection = json.loads(out.read_text())
    assert collection["type"] == "FeatureCollection"
    kinds: dict[str, list] = {}
    for feature in collection["features"]:
        kinds.setdefault(feature["properties"]["kind"], []).append(feature)
    [track] = kinds["track"]
    line = np.array(track["geometry"]["coordinates"])            # lon, lat, alt
    assert line.shape == (int(np.ceil(plan.duration_s * TRACK_RATE_HZ)) + 1, 3)
    lat, lon, alt = ned_to_geodetic(*plan.waypoints_ned_m.T, plan.home)
    wps = sorted(kinds["waypoint"], key=lambda f: f["properties"]["index"])
    got = np.array([f["geometry"]["coordinates"] for f in wps])
    np.testing.assert_allclose(got[:, 0], lon, atol=1e-7)
    np.testing.assert_allclose(got[:, 1], lat, atol=1e-7)
    np.testing.assert_allclose(got[:, 2], alt, atol=0.006)
    np.testing.assert_allclose(line[0], got[0], atol=1e-6)
    np.testing.assert_allclose(line[-1], got[-1], atol=1e-6)
    [home] = kinds["home"]
    assert home["geometry"]["coordinates"][:2] == [round(plan.home.lon_deg, 7),
                                                   round(plan.home.lat_deg, 7)]
    fences = {f["properties"]["name"]: f for f in kinds["fence"]}
    assert set(fences) == {"geoFence polygon 0", "geoFence circle 0"}
    for feature in fences.values():
        [ring] = feature["geometry"]["coordinates"]
        ring = np.array(ring)
        assert len(ring) >= 4 and (ring[0] == ring[-1]).all()
        assert _shoelace(ring) > 0                       # RFC 7946: exterior counterclockwise
    # the validator is no rubber stamp: an open ring is refused
    broken = json.loads(out.read_text())
    next(f for f in broken["features"] if f["geometry"]["type"] == "Polygon"
         )["geometry"]["coordinates"][0].pop()
    assert not geojson.loads(json.dumps(broken)).is_valid
    # back in the plan's frame the rings are the airspace's own shapes
    [polygon] = plan.airspace.polygons
    ring = np.array(fences["geoFence polygon 0"]["geometry"]["coordinates"][0])[:-1]
    n, e, _ = geodetic_to_ned(ring[:, 1], ring[:, 0], plan.home.alt_m, plan.home)
    back = {(round(a, 1), round(b, 1)) for a, b in zip(n, e)}
    assert back == {(round(a, 1), round(b, 1)) for a, b in polygon.vertices_ne_m}
    [circle] = plan.airspace.circles
    ring = np.array(fences["geoFence circle 0"]["geometry"]["coordinates"][0])
    n, e, _ = geodetic_to_ned(ring[:, 1], ring[:, 0], plan.home.alt_m, plan.home)
    radius = np.hypot(n - circle.center_ne_m[0], e - circle.center_ne_m[1])
    np.testing.assert_allclose(radius, circle.radius_m, atol=0.02)
    assert fences["geoFence circle 0"]["properties"]["inclusion"] == circle.inclusion


def _coordinates(element: ET.Element) -> np.ndarray:
    text = element.find(f"{K}coordinates")
    assert text is not None and text.text
    rows = [tuple(float(v) for v in chunk.split(",")) for chunk in text.text.split()]
    assert all(len(r) in (2, 3) for r in rows)
    return np.array(rows)


def test_kml_follows_the_kml_2_2_structure(survey, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    plan, path = survey
    kml, gj = tmp_path / "survey.kml", tmp_path / "survey.geojson"
    assert main(["export", str(path), "--kml", str(kml), "--geojson", str(gj)]) == 0
    root = ET.parse(kml).getroot()
    assert root.tag == f"{K}kml" and [c.tag for c in root] == [f"{K}Document"]
    document = root[0]
    styles = {s.get("id") for s in document.findall(f"{K}Style")}
    placemarks = list(document.iter(f"{K}Placemark"))
    assert len(placemarks) == 1 + 24 + 2                   # track, home + 23 waypoints, fences
    points = {}
    for placemark in placemarks:
        tags = [c.tag.removeprefix(K) for c in placemark]
        geometry = [t for t in tags if t in GEOMETRIES]
        assert len(geometry) == 1 and tags[0] == "name" and tags[-1] == geometry[0]
        url = placemark.find(f"{K}styleUrl")
        if url is not None:
            assert url.text.removeprefix("#") in styles
        shape = placemark.find(f"{K}{geometry[0]}")
        if geometry[0] == "Polygon":
            ring = shape.find(f"{K}outerBoundaryIs/{K}LinearRing")
            coords = _coordinates(ring)
            assert len(coords) >= 4 and (coords[0] == coords[-1]).all()
        else:
            coords = _coordinates(shape)
            assert shape.find(f"{K}altitudeMode").text == "absolute"
        assert (np.abs(coords[:, 0]) <= 180).all() and (np.abs(coords[:, 1]) <= 90).all()
        if geometry[0] == "Point":
            points[placemark.find(f"{K}name").text] = coords[0]
    # the same places as in the GeoJSON
    for feature in json.loads(gj.read_text())["features"]:
        if feature["geometry"]["type"] == "Point":
            np.testing.assert_allclose(points[feature["properties"]["name"]],
                                       feature["geometry"]["coordinates"], atol=1e-6)


def test_names_are_escaped(survey) -> None:  # type: ignore[no-untyped-def]
    features = dataclasses.replace(plan_features(survey[0]), name='Tom & "Jerry" <1>')
    root = ET.fromstring(to_kml(features).split("\n", 1)[1])
    assert root[0].find(f"{K}name").text == 'Tom & "Jerry" <1>'
    assert json.loads(to_geojson(features))["name"] == 'Tom & "Jerry" <1>'


def test_export_needs_an_output_and_writes_all_or_nothing(survey, tmp_path: Path,
                                                          capsys) -> None:  # type: ignore[no-untyped-def]
    _, path = survey
    assert main(["export", str(path)]) == 2
    assert "give --csv, --geojson or --kml" in capsys.readouterr().err
    folder = tmp_path / "a_folder.kml"
    folder.mkdir()
    gj = tmp_path / "x.geojson"
    assert main(["export", str(path), "--geojson", str(gj), "--kml", str(folder)]) == 2
    assert "--kml" in capsys.readouterr().err and not gj.exists()

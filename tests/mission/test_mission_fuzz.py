"""Malformed input of any shape gives InputError (one line), never another exception."""

from __future__ import annotations

import json
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavplan.errors import InputError
from mavplan.mission import load_mission

_json = st.recursive(
    st.none() | st.booleans() | st.integers(-10**12, 10**12) | st.floats(-1e6, 1e6)
    | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner,
                                                                max_size=4),
    max_leaves=12)

_SAMPLE = {"fileType": "Plan", "version": 1,
           "geoFence": {"circles": [{"circle": {"center": [47.0, 8.0], "radius": 5},
                                     "inclusion": True, "version": 1}],
                        "polygons": [{"inclusion": False, "polygon": [[47.0, 8.0]] * 3,
                                      "version": 1}], "version": 2},
           "rallyPoints": {"points": [[47.0, 8.0, 10]], "version": 2},
           "mission": {"version": 2, "hoverSpeed": 5, "vehicleType": 2,
                       "plannedHomePosition": [47.0, 8.0, 400],
                       "items": [{"type": "SimpleItem", "command": 22, "frame": 3,
                                  "autoContinue": True,
                                  "params": [0, 0, 0, None, 47.0, 8.0, 10]},
                                 {"type": "SimpleItem", "command": 16, "frame": 3,
                                  "autoContinue": True,
                                  "params": [0, 0, 0, None, 47.0005, 8.0, 10]}]}}
_PATHS = [("fileType",), ("version",), ("geoFence",), ("geoFence", "circles"),
          ("geoFence", "circles", 0), ("geoFence", "circles", 0, "circle"),
          ("geoFence", "polygons", 0), ("geoFence", "polygons", 0, "polygon"),
          ("geoFence", "polygons", 0, "polygon", 1), ("rallyPoints", "points"),
          ("rallyPoints", "points", 0), ("mission",), ("mission", "items"),
          ("mission", "items", 0), ("mission", "items", 1, "params"),
          ("mission", "items", 1, "params", 4), ("mission", "items", 1, "command"),
          ("mission", "items", 1, "frame"), ("mission", "plannedHomePosition"),
          ("mission", "plannedHomePosition", 2), ("mission", "hoverSpeed"),
          ("mission", "items", 1, "type")]


def _replace(tree, path, value):
    tree = json.loads(json.dumps(tree))
    node = tree
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return tree


@settings(max_examples=100, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(path=st.sampled_from(_PATHS), value=_json)
def test_plan_with_any_value_anywhere(tmp_path: Path, path, value) -> None:
    file = tmp_path / "f.plan"
    file.write_text(json.dumps(_replace(_SAMPLE, path, value)))
    try:
        load_mission(file)
    except InputError as error:
        assert str(error).startswith(f"{file}: ") and "\n" not in str(error)


_field = st.sampled_from(["0", "1", "3", "16", "22", "-1", "nan", "inf", "1e400", "x",
                          "47.0", "8.0", "10", "99999999999999999999", "0.5", "5100"])


@settings(max_examples=100, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(rows=st.lists(st.lists(_field, min_size=10, max_size=13), max_size=6),
       sep=st.sampled_from(["\t", " ", " \t "]), end=st.sampled_from(["\n", "\r\n"]))
def test_wpl_with_any_fields(tmp_path: Path, rows, sep, end) -> None:
    file = tmp_path / "f.waypoints"
    home = sep.join("0 1 0 16 0 0 0 0 47.0 8.0 400 1".split())
    file.write_text(end.join(["QGC WPL 110", home] + [sep.join(r) for r in rows]))
    try:
        load_mission(file)
    except InputError as error:
        assert str(error).startswith(f"{file}: ") and "\n" not in str(error)


@settings(max_examples=60, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(value=_json, key=st.sampled_from(["home", "waypoints", "limits", "weights", "end",
                                         "frame", "name", "takeoff_alt_m",
                                         "stream_rate_hz"]))
def test_yaml_with_any_value(tmp_path: Path, value, key) -> None:
    doc = {"home": {"lat_deg": 47.0, "lon_deg": 8.0, "alt_m": 400.0},
           "waypoints": [{"north_m": 0, "east_m": 0, "alt_m": 10},
                         {"north_m": 30, "east_m": 0, "alt_m": 10}]}
    doc[key] = value
    file = tmp_path / "f.yaml"
    file.write_text(json.dumps(doc))  # JSON is YAML
    try:
        load_mission(file)
    except InputError as error:
        assert str(error).startswith(f"{file}: ") and "\n" not in str(error)

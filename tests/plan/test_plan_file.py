"""Plan file format: exact round trip, strict JSON, every bad file → InputError naming it."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from test_plan_factory import make_plan

from mavplan.errors import InputError
from mavplan.mission.model import Weights
from mavplan.plan import PLAN_FORMAT, PLAN_VERSION, load_plan, plan_to_json, save_plan


def _bits(a) -> bytes:
    return np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes()


def _item_key(item):
    # repr of floats: NaN equals NaN, -0.0 differs from 0.0; integers stay integers.
    return tuple(repr(v if isinstance(v, int) and f.name in ("seq", "frame", "command",
                                                           "autocontinue", "current",
                                                           "mission_type") else float(v))
                 for f, v in zip(dataclasses.fields(item), dataclasses.astuple(item)))


def test_round_trip_is_bit_exact(tmp_path):
    plan = make_plan()
    path = save_plan(plan, tmp_path / "p.mavplan.json")
    back = load_plan(path)
    assert _bits(back.trajectory.breakpoints_s) == _bits(plan.trajectory.breakpoints_s)
    assert _bits(back.trajectory.coefficients) == _bits(plan.trajectory.coefficients)
    for name in ("waypoints_ned_m", "waypoint_times_s", "waypoint_hold_s", "waypoint_yaw_deg"):
        assert _bits(getattr(back, name)) == _bits(getattr(plan, name)), name
    assert _bits(back.yaw.times_s) == _bits(plan.yaw.times_s)
    assert _bits(back.yaw.yaw_rad) == _bits(plan.yaw.yaw_rad)
    for name in ("home", "limits", "weights", "metrics", "stream_rate_hz", "end_action", "name",
                 "source", "autopilot", "waypoint_source_seq"):
        assert getattr(back, name) == getattr(plan, name), name
    for name in ("items", "fence", "rally"):
        assert [_item_key(i) for i in getattr(back, name)] == [_item_key(i) for i in getattr(plan, name)]
    assert [(_item_key(n.item), n.reason) for n in back.not_flown] == \
        [(_item_key(n.item), n.reason) for n in plan.not_flown]
    assert plan_to_json(back) == plan_to_json(plan)
    # Derived data agrees too.
    t = np.linspace(0, plan.duration_s, 777)
    assert _bits(back.evaluate(t, 2)) == _bits(plan.evaluate(t, 2))
    assert back.setpoint_at(12.345) == plan.setpoint_at(12.345)


def test_file_is_strict_json_with_format_and_version(tmp_path):
    plan = make_plan(weights=Weights(c1=math.inf, c2=math.inf, c3=2.0))
    text = plan_to_json(plan)
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard constant {c}"))
    assert doc["format"] == PLAN_FORMAT and doc["version"] == PLAN_VERSION
    assert doc["weights"] == {"c1": "inf", "c2": "inf", "c3": 2.0}
    assert np.array(doc["trajectory"]["coefficients"]).shape == (6, plan.segment_count, 3)
    back = load_plan(save_plan(plan, tmp_path / "inf.json"))
    assert back.weights == plan.weights
    assert math.isnan(back.items[0].param4)


def test_save_is_atomic_and_leaves_no_temporary(tmp_path):
    plan = make_plan()
    target = tmp_path / "p.json"
    target.write_text("old")
    save_plan(plan, target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.json"]
    assert load_plan(target).duration_s == plan.duration_s


def _bad(tmp_path, name, text):
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    with pytest.raises(InputError) as info:
        load_plan(path)
    message = str(info.value)
    assert message.startswith(str(path)) and "\n" not in message
    return message


def test_bad_files_raise_input_error_naming_the_file(tmp_path):
    good = plan_to_json(make_plan())
    for cut in (len(good) // 2, len(good) // 3, 40, len(good) - 3):
        assert "truncated" in _bad(tmp_path, "cut.json", good[:cut])
    assert "truncated" in _bad(tmp_path, "empty.json", "")
    assert "not valid JSON" in _bad(tmp_path, "garbage.json", "{nope")
    assert "not a mavplan plan" in _bad(tmp_path, "other.json", '{"format": "qgc", "version": 1}')
    assert "not a mavplan plan" in _bad(tmp_path, "list.json", "[1, 2]")
    assert "not UTF-8" in _bad(tmp_path, "binary.json", b"\xff\xfe\x00")
    doc = json.loads(good)
    assert "version 3" in _bad(tmp_path, "v3.json", json.dumps({**doc, "version": 3}))
    del doc["trajectory"]
    assert "missing field 'trajectory'" in _bad(tmp_path, "missing.json", json.dumps(doc))
    doc = json.loads(good)
    doc["trajectory"]["coefficients"] = doc["trajectory"]["coefficients"][:5]
    assert "trajectory.coefficients" in _bad(tmp_path, "shape.json", json.dumps(doc))
    doc = json.loads(good)
    doc["trajectory"]["breakpoints_s"][2] = doc["trajectory"]["breakpoints_s"][1]
    assert "increasing" in _bad(tmp_path, "order.json", json.dumps(doc))
    doc = json.loads(good)
    doc["limits"]["horizontal_speed_m_s"] = "fast"
    assert "limits.horizontal_speed_m_s" in _bad(tmp_path, "limit.json", json.dumps(doc))
    doc = json.loads(good)
    doc["items"][0]["command"] = 16.5
    assert "items[0].command" in _bad(tmp_path, "item.json", json.dumps(doc))


def test_unreadable_path(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        load_plan(tmp_path / "absent.json")
    with pytest.raises(InputError, match="cannot read"):
        load_plan(tmp_path)  # a directory


def _reprs(value):
    """Parsed JSON with every float as its repr: -0.0 differs from 0.0, 20.0 from 20."""
    if isinstance(value, dict):
        return {k: _reprs(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_reprs(v) for v in value]
    return repr(value) if isinstance(value, float) else value


def test_large_items_and_waypoints_are_the_objects_json_writes():
    # >= 64 entries: written from one template; every special value where it can occur
    plan = make_plan()
    rng = np.random.default_rng(5)
    specials = [math.nan, math.inf, -math.inf, -0.0, 0.0, 1e22, 5e-324, 20.0, 0.1, -7e-3]
    items = tuple(dataclasses.replace(plan.items[0], seq=k, param1=specials[k % 10],
                                      param2=float(rng.normal() * 1e3), param3=float(k),
                                      param4=specials[(3 * k) % 10], x=47.0 + k * 1e-5,
                                      z=specials[(7 * k) % 10] if k % 10 not in (0, 1, 2) else 5.0)
                  for k in range(130))
    n = 90
    yaw = rng.uniform(0, 360, n)
    yaw[::3] = math.nan
    big = dataclasses.replace(
        plan, items=items,
        waypoints_ned_m=rng.normal(size=(n, 3)) * 100.0,
        waypoint_times_s=np.cumsum(rng.uniform(0.5, 2.0, n)) - 0.5,
        waypoint_hold_s=np.where(np.arange(n) % 4 == 0, 2.0, 0.0),
        waypoint_yaw_deg=yaw,
        waypoint_source_seq=tuple(None if k % 5 == 0 else k for k in range(n)))
    text = plan_to_json(big)
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard constant {c}"))
    from mavplan.plan_file import plan_document
    expected = json.loads(json.dumps(plan_document(big), allow_nan=False))
    for key in ("items", "waypoints"):
        assert _reprs(doc[key]) == _reprs(expected[key]), key
    assert doc["items"][1]["param1"] == "inf" and doc["items"][2]["param1"] == "-inf"
    assert doc["waypoints"][0]["yaw_deg"] is None and doc["waypoints"][0]["source_seq"] is None
    assert all(type(w["source_seq"]) is int for w in doc["waypoints"][1:5])

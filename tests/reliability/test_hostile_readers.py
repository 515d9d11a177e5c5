"""Hostile input to every reader: native YAML, QGC .plan, QGC WPL 110 and the plan file.

Every number has a documented range (`mavplan.mission.ranges`) checked as it is read, every
read has a size cap, YAML aliases and duplicate keys are refused. A refusal is exit status 2
with one stderr line naming the file and the item, no traceback, no warning, nothing
written (`run_cli` fails on any warning and any exception escaping `main`).

The first part pins each defect found (each test names it); the second part is a
property-based fuzz suite over the four readers with hostile values in every field.
"""

from __future__ import annotations

import copy
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from fuzz_bounds import limit_address_space
from test_fuzz_cli import _free_udp_port, assert_refusal, run_cli, snapshot

from mavplan.errors import InputError
from mavplan.fileio import read_input
from mavplan.mission import load_mission
from mavplan.mission import ranges as R
from mavplan.mission.model import GeodeticPoint, MissionItem
from mavplan.mission.qgc_plan import format_qgc_plan, read_qgc_plan, unwritable_items
from mavplan.plan import load_plan

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "link"))
from link_scripted_vehicle import PX4, ScriptedVehicle  # noqa: E402

HOME = "home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}\n"
YAML = (HOME + "waypoints:\n  - {north_m: 0, east_m: 0, alt_m: 10}\n"
        "  - {north_m: 30, east_m: 10, alt_m: 12, speed_m_s: 3}\n"
        "  - {north_m: 60, east_m: -10, alt_m: 15, hold_s: 2, yaw_deg: 90}\n")
PLAN_DOC = {
    "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
    "geoFence": {"circles": [{"circle": {"center": [47.3978, 8.5456], "radius": 80},
                              "inclusion": True, "version": 1}], "polygons": [], "version": 2},
    "rallyPoints": {"points": [[47.3979, 8.5457, 20]], "version": 2},
    "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "hoverSpeed": 5,
                "plannedHomePosition": [47.397742, 8.545594, 488.0],
                "items": [{"type": "SimpleItem", "command": 22, "frame": 3, "autoContinue": True,
                           "params": [0, 0, 0, None, 47.397742, 8.545594, 10]},
                          {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
                           "params": [0, 0, 0, None, 47.3980, 8.5459, 15]},
                          {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True,
                           "params": [2, 0, 0, None, 47.3983, 8.5456, 15]}]}}
WPL = ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1\n"
       "1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10\t1\n"
       "2\t0\t3\t16\t0\t0\t0\t0\t47.3980\t8.5459\t15\t1\n"
       "3\t0\t3\t16\t0\t0\t0\t0\t47.3983\t8.5456\t15\t1\n")
BIG_INT = int("9" * 400)


def plan_text(doc: dict | None = None, **mission: object) -> str:
    doc = copy.deepcopy(doc or PLAN_DOC)
    doc["mission"].update(mission)
    return json.dumps(doc)


def item_edit(index: int, **fields: object) -> str:
    doc = copy.deepcopy(PLAN_DOC)
    doc["mission"]["items"][index].update(fields)
    return json.dumps(doc)


def refused(tmp_path: Path, name: str, content: str | bytes, fragment: str,
            command: str = "compile") -> str:
    """Write `content` to `name`, run `mavplan COMMAND` on it, assert a clean refusal that
    contains `fragment`; the one stderr line."""
    src = tmp_path / f"in{len(list(tmp_path.iterdir()))}"
    src.mkdir()
    out = tmp_path / f"out{len(list(tmp_path.iterdir()))}"
    out.mkdir()
    file = src / name
    if isinstance(content, bytes):
        file.write_bytes(content)
    else:
        file.write_text(content)
    argv = {"compile": ["compile", str(file), "-o", str(out / "p.mavplan.json")],
            "export": ["export", str(file), "--csv", str(out / "sp.csv")],
            "upload": ["upload", str(file), "--connect", "udpout://127.0.0.1:9",
                       "--timeout", "0.05"]}[command]
    status, stdout, err = run_cli(argv)
    assert_refusal(status, err, file, out, {})
    assert fragment in err, err
    return err.strip()


@pytest.fixture(scope="module")
def compiled(tmp_path_factory) -> str:
    """The plan-file JSON of the YAML mission above."""
    folder = tmp_path_factory.mktemp("compiled")
    (folder / "m.yaml").write_text(YAML)
    assert run_cli(["compile", str(folder / "m.yaml"), "-o", str(folder / "p.json"), "-q"])[0] == 0
    return (folder / "p.json").read_text()


def edited_plan(text: str, path: tuple, value: object) -> str:
    doc = json.loads(text)
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return json.dumps(doc)


# ----------------------------------------------------- 1. stream rate and weights
@pytest.mark.parametrize("rate", ["1.0e-300", "1.0e+300", "0", "2", "-50", "501"])
def test_stream_rate_outside_its_range_is_refused_at_compile(tmp_path: Path, rate: str) -> None:
    refused(tmp_path, "m.yaml", YAML + f"stream_rate_hz: {rate}\n",
            "stream_rate_hz: must be within (2, 500] Hz")


def test_stream_rate_just_above_px4s_floor_and_at_the_cap_compiles(tmp_path: Path) -> None:
    for rate in ("2.5", "500"):
        (tmp_path / "m.yaml").write_text(YAML + f"stream_rate_hz: {rate}\n")
        status, _, err = run_cli(["compile", str(tmp_path / "m.yaml"), "-o",
                                  str(tmp_path / "p.json"), "-q"])
        assert status == 0, err
        assert load_plan(tmp_path / "p.json").stream_rate_hz == float(rate)


@pytest.mark.parametrize("path, value, fragment", [
    (("stream_rate_hz",), 1e-300, "stream_rate_hz: must be within (2, 500] Hz, got 1e-300"),
    (("stream_rate_hz",), 1e300, "stream_rate_hz: must be within (2, 500] Hz, got 1e+300"),
    (("weights", "c3"), 0, "weights.c3: must be within [1e-06, 1 000 000], got 0"),
    (("weights", "c3"), "inf", "weights.c3: expected a number, got 'inf'"),
    (("weights", "c1"), "NaN", "weights.c1: expected a number, got 'NaN'"),
    (("weights", "c2"), -1.0, "weights.c2: must be within [0, 1 000 000], got -1"),
    (("weights", "c1"), 1e300, "weights.c1: must be within [0, 1 000 000], got 1e+300"),
])
@pytest.mark.parametrize("command", ["export", "upload"])
def test_plan_file_rate_and_weights_are_checked_at_load(tmp_path: Path, compiled: str, path,
                                                        value, fragment, command) -> None:
    refused(tmp_path, "p.mavplan.json", edited_plan(compiled, path, value), fragment, command)


def test_plan_file_keeps_hard_terminal_weights(tmp_path: Path, compiled: str) -> None:
    file = tmp_path / "p.mavplan.json"
    file.write_text(edited_plan(edited_plan(compiled, ("weights", "c1"), "inf"),
                                ("weights", "c2"), "inf"))
    assert load_plan(file).weights.c1 == math.inf


# ------------------------------------------------------------- 2. absurd magnitudes
@pytest.mark.parametrize("edit, fragment", [
    (lambda t: t.replace("north_m: 30", f"north_m: {BIG_INT}"),
     "waypoints[1].north_m: must be within [-100 000, 100 000] m, got a 400-digit integer"),
    (lambda t: t.replace("speed_m_s: 3", "speed_m_s: 1.0e+308"),
     "waypoints[1].speed_m_s: must be within [0, 100] m/s, got 1e+308"),
    (lambda t: t.replace("hold_s: 2", f"hold_s: {BIG_INT}"), "waypoints[2].hold_s"),
    (lambda t: t.replace("hold_s: 2", "hold_s: 1.0e-300"),
     "waypoints[2].hold_s: must be 0 or within [0.001, 86 400] s, got 1e-300 (a hold shorter "
     "than 0.001 s cannot be flown)"),
    (lambda t: t.replace("yaw_deg: 90", "yaw_deg: 1.0e+308"),
     "waypoints[2].yaw_deg: must be within [-360, 360] deg"),
    (lambda t: t.replace("alt_m: 488.0", "alt_m: 1.0e+308"),
     "home.alt_m: must be within [-500, 10 000] m AMSL, got 1e+308"),
    (lambda t: t.replace("alt_m: 488.0", f"alt_m: {BIG_INT}"), "home.alt_m"),
    (lambda t: t.replace("lat_deg: 47.397742", "lat_deg: -1.0e+308"), "home.lat_deg"),
    (lambda t: t + f"limits: {{horizontal_speed_m_s: {BIG_INT}}}\n",
     "limits.horizontal_speed_m_s: must be within [0.1, 100] m/s"),
    (lambda t: t + "limits: {vertical_acceleration_m_s2: 1.0e+308}\n",
     "limits.vertical_acceleration_m_s2: must be within [0.1, 100] m/s²"),
    (lambda t: t + f"takeoff_alt_m: {BIG_INT}\n", "takeoff_alt_m"),
    (lambda t: t.replace("hold_s: 2", "acceptance_radius_m: 1.0e+308"),
     "waypoints[2].acceptance_radius_m: must be within (0, 1 000] m"),
    (lambda t: t.replace("north_m: 30", "north_m: 9" + "0" * 1200),
     "line 4: a number of 1 201 characters (the limit is 1 000)"),
])
def test_absurd_magnitudes_in_yaml(tmp_path: Path, edit, fragment) -> None:
    refused(tmp_path, "m.yaml", edit(YAML), fragment)


@pytest.mark.parametrize("text, fragment", [
    (item_edit(1, params=[0, 0, 0, None, 47.398, 8.5459, BIG_INT]),
     "item 2 altitude: must be within (-3.40282e+38, 3.40282e+38), got a 400-digit integer"),
    (item_edit(1, params=[1e308, 0, 0, None, 47.398, 8.5459, 15]), "item 2 param1"),
    (item_edit(1, params=[0, 0, 0, None, BIG_INT, 8.5459, 15]), "item 2 latitude"),
    (item_edit(1, command=BIG_INT), "item 2 command: must be within [0, 65 535]"),
    (plan_text(plannedHomePosition=[47.397742, 8.545594, 1e308]),
     "plannedHomePosition altitude: must be within [-500, 10 000] m AMSL, got 1e+308"),
    (plan_text(plannedHomePosition=[BIG_INT, 8.545594, 488]), "plannedHomePosition latitude"),
    (plan_text(hoverSpeed=1e308), "hoverSpeed: must be within [0.1, 100] m/s"),
    (plan_text(hoverSpeed=1e-300), "hoverSpeed: must be within [0.1, 100] m/s, got 1e-300"),
    (plan_text(vehicleType=BIG_INT), "vehicleType: must be within [0, 255]"),
    (plan_text(firmwareType=[]), "firmwareType: expected an integer, got []"),
    ('{"fileType": "Plan", "version": 1, "x": ' + "1" * 5000 + "}",
     "file: not valid JSON: a number literal with too many digits"),
])
def test_absurd_magnitudes_in_qgc_plans(tmp_path: Path, text: str, fragment: str) -> None:
    refused(tmp_path, "m.plan", text, fragment)


def test_absurd_magnitudes_in_qgc_plan_fences_and_rally_points(tmp_path: Path) -> None:
    doc = copy.deepcopy(PLAN_DOC)
    doc["geoFence"]["circles"][0]["circle"]["radius"] = BIG_INT
    refused(tmp_path, "m.plan", json.dumps(doc), "geoFence circle 0 radius: must be within (0, 100 000] m")
    doc = copy.deepcopy(PLAN_DOC)
    doc["rallyPoints"]["points"][0][2] = 1e308
    refused(tmp_path, "m.plan", json.dumps(doc), "rally point 0 altitude: must be within [-10 000, 10 000] m")


@pytest.mark.parametrize("row, fragment", [
    ("2\t0\t3\t16\t0\t0\t0\t0\t47.3980\t8.5459\t" + "9" * 400 + "\t1",
     "item 2: altitude must be finite, got inf"),   # 400 nines as a float: inf
    ("2\t0\t3\t16\t1e308\t0\t0\t0\t47.3980\t8.5459\t15\t1", "item 2 param1: must be within"),
    ("2\t0\t3\t16\t0\t0\t0\t0\t" + "9" * 400 + "\t8.5459\t15\t1",
     "item 2: latitude/longitude must be finite"),   # 400 nines as a float: inf
    (f"{BIG_INT}\t0\t3\t16\t0\t0\t0\t0\t47.3980\t8.5459\t15\t1",
     "line 4 seq: must be within [0, 100 000], got a 400-digit integer"),
    ("2\t0\t3\t16\t0\t0\t0\t0\t47.3980\t8.5459\t" + "1" * 1001 + "\t1",
     "line 4: a field of 1 001 characters (the limit is 1 000)"),
])
def test_absurd_magnitudes_in_wpl(tmp_path: Path, row: str, fragment: str) -> None:
    lines = WPL.splitlines()
    lines[3] = row
    refused(tmp_path, "m.waypoints", "\n".join(lines) + "\n", fragment)


@pytest.mark.parametrize("path, value, fragment", [
    (("trajectory", "breakpoints_s", 1), BIG_INT, "trajectory.breakpoints_s: a number outside"),
    (("trajectory", "coefficients", 0, 0, 0), -BIG_INT, "trajectory.coefficients"),
    (("limits", "horizontal_speed_m_s"), 1e308, "limits.horizontal_speed_m_s: must be within"),
    (("limits", "tilt_max_deg"), 1e-300, "limits.tilt_max_deg: must be within [1, 89] deg"),
    (("metrics", "segment_count"), BIG_INT, "metrics.segment_count: must be within"),
    (("metrics", "segment_count"), 1e308, "metrics.segment_count: expected an integer, got 1e+308"),
    (("metrics", "duration_s"), BIG_INT, "metrics.duration_s"),
    (("home", "alt_m"), 1e308, "home.alt_m: must be within [-500, 10 000] m AMSL"),
    (("items", 1, "x"), BIG_INT, "items[1].x: must be within"),
    (("items", 1, "command"), 70_000, "items[1].command: must be within [0, 65 535], got 70000"),
    (("waypoints", 1, "hold_s"), 1e308, "waypoints.hold_s: must be within [0, 86 400] s"),
    (("waypoints", 1, "source_seq"), BIG_INT, "waypoints.source_seq: must be within"),
    (("waypoints", 1, "position_ned_m", 0), 1e308, "waypoints.position_ned_m: must be within"),
    (("yaw", "yaw_rad", 0), 1e300, "yaw.yaw_rad: must be within"),
    (("autopilot",), BIG_INT, "autopilot: must be within [0, 255]"),
    (("name",), "x" * 201, "name: must be at most 200 printable characters"),
    (("trajectory", "coefficients", 0, 0, 0), True, "trajectory.coefficients: expected an array"),
    (("trajectory", "breakpoints_s", 1), "1.5", "trajectory.breakpoints_s: expected an array"),
])
@pytest.mark.parametrize("command", ["export", "upload"])
def test_absurd_magnitudes_in_plan_files(tmp_path: Path, compiled: str, path, value, fragment,
                                         command) -> None:
    refused(tmp_path, "p.mavplan.json", edited_plan(compiled, path, value), fragment, command)


def test_report_with_an_absurd_plan_file_is_refused(tmp_path: Path, compiled: str,
                                                    testdata: Path) -> None:
    tlog = next(iter(sorted((testdata / "tlogs").glob("*.tlog"))))
    plan = tmp_path / "p.mavplan.json"
    plan.write_text(edited_plan(compiled, ("trajectory", "breakpoints_s", 1), BIG_INT))
    out = tmp_path / "out"
    out.mkdir()
    status, _, err = run_cli(["report", str(tlog), "--plan", str(plan), "-o", str(out / "r"),
                              "--no-plots"])
    assert_refusal(status, err, plan, out, {})


def test_highest_home_compiles_to_items_on_the_globe(tmp_path: Path) -> None:
    """A home at 1e308 m once compiled to items with NaN lat/lon that upload sent as 0, 0.
    At the top of the home range every item keeps a finite position near home."""
    (tmp_path / "m.yaml").write_text(YAML.replace("alt_m: 488.0", "alt_m: 10000"))
    assert run_cli(["compile", str(tmp_path / "m.yaml"), "-o", str(tmp_path / "p.json"),
                    "-q"])[0] == 0
    plan = load_plan(tmp_path / "p.json")
    positioned = [i for i in plan.items if i.command in (16, 22)]   # take-off, waypoints
    assert len(positioned) == 3
    for item in positioned:
        assert abs(item.x - 47.397742) < 1e-3 and abs(item.y - 8.545594) < 1e-3


# -------------------------------------------------------------- 3. no warnings leak
@pytest.mark.parametrize("limit", ["horizontal_speed_m_s: 1.0e-300", "horizontal_speed_m_s: 5.0e-324",
                                   "vertical_speed_m_s: 1.0e-300", "tilt_max_deg: 1.0e-300",
                                   "horizontal_acceleration_m_s2: 4.9e-324",
                                   "vertical_acceleration_m_s2: 0.01"])
def test_tiny_limits_are_refused_before_any_maths(tmp_path: Path, limit: str) -> None:
    """Once 3-15 lines of numpy warnings ("nan exceeds 8.000") came before the refusal."""
    refused(tmp_path, "m.yaml", YAML + f"limits: {{{limit}}}\n", "must be within")


def test_extremes_within_the_ranges_compile_or_refuse_without_warnings(tmp_path: Path) -> None:
    """The corners of the ranges reach the maths; none of them may warn (run_cli fails on
    any warning) or escape as an exception."""
    corners = [
        "limits: {horizontal_speed_m_s: 0.1, vertical_speed_m_s: 0.1, "
        "horizontal_acceleration_m_s2: 0.1, vertical_acceleration_m_s2: 0.1, tilt_max_deg: 1}\n",
        "limits: {horizontal_speed_m_s: 100, vertical_speed_m_s: 100, "
        "horizontal_acceleration_m_s2: 100, vertical_acceleration_m_s2: 100, tilt_max_deg: 89}\n",
        "weights: {c1: 0, c2: 1000000, c3: 1.0e-6}\n",
        "weights: {c1: 1000000, c2: 0, c3: 1000000}\n",
    ]
    far = (HOME.replace("alt_m: 488.0", "alt_m: -500") + "waypoints:\n"
           "  - {north_m: 0, east_m: 0, alt_m: 1}\n"
           "  - {north_m: 70000, east_m: -70000, alt_m: 10000, hold_s: 86400}\n")
    outcomes = []
    for base in (YAML.replace(", speed_m_s: 3", ""), far):
        for corner in corners:
            (tmp_path / "m.yaml").write_text(base + corner)
            status, _, err = run_cli(["compile", str(tmp_path / "m.yaml"), "-o",
                                      str(tmp_path / "p.json"), "-q"])
            assert status in (0, 2) and "Traceback" not in err
            outcomes.append(err.split(": ", 3)[-1].strip() if status else "compiled")
    assert outcomes[:4] == ["compiled"] * 4
    assert all("more than a day (86400 s)" in outcome for outcome in outcomes[4:]), outcomes


# ---------------------------------------------------------------- 4. YAML aliases
def _alias_bomb(field: str) -> str:
    lines = ['a0: &a0 "lol"'] + [f"a{k}: &a{k} [{', '.join([f'*a{k - 1}'] * 9)}]"
                                 for k in range(1, 10)]
    return "\n".join(lines) + "\n" + YAML.replace(field, "*a9", 1)


@pytest.mark.parametrize("target", ["47.397742", "10}", "88"])
def test_alias_bombs_are_refused_at_the_first_anchor(tmp_path: Path, target: str) -> None:
    """A billion-laughs alias in a scalar field once took 45 s and 3 GB, then MemoryError."""
    started = time.monotonic()
    refused(tmp_path, "m.yaml", _alias_bomb(target), "line 1: YAML anchor '&a0' is not allowed")
    assert time.monotonic() - started < 2.0


@pytest.mark.parametrize("text, fragment", [
    ("name: &n campus\n" + YAML + "end: *n\n", "line 1: YAML anchor '&n' is not allowed"),
    (YAML + "end: *n\n", "line 6: YAML alias '*n' is not allowed"),
    (YAML + "frame: !!python/name:os.system local\n", "YAML tag"),
    (YAML + "end: !custom land\n", "YAML tag '!custom' is not allowed"),
    (YAML + "limits:\n  <<: {vertical_speed_m_s: 1.0}\n", "YAML tag"),
    (YAML + "---\n" + YAML, "more than one YAML document"),
    (YAML + "? [1, 2]\n: x\n", "a key must be a plain value"),
    ("home: " + "[" * 70 + "]" * 70 + "\n", "nested too deeply"),
])
def test_yaml_constructs_a_mission_never_needs_are_refused(tmp_path: Path, text: str,
                                                           fragment: str) -> None:
    refused(tmp_path, "m.yaml", text, fragment)


def test_alias_bomb_runs_in_bounded_memory_as_a_process(tmp_path: Path) -> None:
    """`python -m mavplan` under a 1 GiB address-space limit: the old reader needed 3 GB."""
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text(_alias_bomb("47.397742"))

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    done = subprocess.run([sys.executable, "-m", "mavplan", "compile", str(bomb), "-o",
                           str(tmp_path / "p.json")], capture_output=True, text=True,
                          timeout=60, preexec_fn=limit_address_space, env=env)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == [
        f"mavplan: error: {bomb}: line 1: YAML anchor '&a0' is not allowed"]
    assert not (tmp_path / "p.json").exists()


# ------------------------------------------------------------- 5. duplicate keys
@pytest.mark.parametrize("text, fragment", [
    (YAML + "stream_rate_hz: 10\nstream_rate_hz: 20\n",
     "line 7: duplicate key 'stream_rate_hz' (first at line 6)"),
    (YAML.replace("alt_m: 12,", "alt_m: 12, alt_m: 50,"), "line 4: duplicate key 'alt_m' (first at line 4)"),
    (YAML + "limits:\n  tilt_max_deg: 20\n  vertical_speed_m_s: 1.0\n  tilt_max_deg: 40\n",
     "line 9: duplicate key 'tilt_max_deg' (first at line 7)"),
    (HOME + HOME + YAML.split("\n", 1)[1], "line 2: duplicate key 'home' (first at line 1)"),
])
def test_duplicate_keys_are_refused_naming_the_key_and_line(tmp_path: Path, text: str,
                                                            fragment: str) -> None:
    refused(tmp_path, "m.yaml", text, fragment)


# ---------------------------------------------------------------- 6. no coercion
@pytest.mark.parametrize("fields, fragment", [
    ({"command": True}, "item 2 command: expected an integer, got True"),
    ({"command": 16.5}, "item 2 command: expected an integer, got 16.5"),
    ({"command": "16"}, "item 2 command: expected an integer, got '16'"),
    ({"command": 1e30}, "item 2 command: must be within [0, 65 535], got 1e+30"),
    ({"command": -1}, "item 2 command: must be within [0, 65 535], got -1"),
    ({"command": 70_000}, "item 2 command: must be within [0, 65 535], got 70000"),
    ({"frame": -1}, "item 2 frame: must be within [0, 255], got -1"),
    ({"frame": 99}, "item 2: unknown frame 99 (MAV_FRAME values are 0-21)"),
    ({"frame": False}, "item 2 frame: expected an integer, got False"),
    ({"autoContinue": 2}, "item 2 autoContinue: must be within [0, 1], got 2"),
    ({"autoContinue": "yes"}, "item 2 autoContinue: expected an integer, got 'yes'"),
    ({"params": [0, 0, 0, None, 47.398, 8.5459, True]}, "item 2 altitude: expected a number, got True"),
    ({"params": [0, 0, 0, None, 47.398, 8.5459, "15"]}, "item 2 altitude: expected a number, got '15'"),
    ({"params": [0, 0, 0, None, 47.398, 4e9, 15]},
     "item 2: latitude/longitude out of range: 47.398, 4000000000.0"),
])
def test_qgc_plan_integer_and_number_fields_are_never_coerced(tmp_path: Path, fields: dict,
                                                              fragment: str) -> None:
    refused(tmp_path, "m.plan", item_edit(1, **fields), fragment)


def test_qgc_plan_whole_valued_numbers_are_integers_as_qgc_reads_them(tmp_path: Path) -> None:
    """QGC reads JSON numbers with QJsonValue::toInt, which takes 16.0 as 16."""
    (tmp_path / "m.plan").write_text(item_edit(1, command=16.0, frame=3.0))
    mission = load_mission(tmp_path / "m.plan")
    assert (mission.items[1].command, mission.items[1].frame) == (16, 3)
    assert type(mission.items[1].command) is int


@pytest.mark.parametrize("home_row, fragment", [
    ("0\t1\t0\t16\t0\t0\t0\t0\tnan\t8.545594\t488.0\t1", "item 0: latitude/longitude must be finite"),
    ("0\t1\t0\t16\t0\t0\t0\t0\t47.397742\tNaN\t488.0\t1", "item 0: latitude/longitude must be finite"),
    ("0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t1e308\t1", "item 0 z: must be within"),
    ("0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t20000\t1",
     "home: altitude must be within [-500, 10 000] m AMSL, got 20000"),
    ("0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\tnan\t1", "home: position must be finite"),
])
def test_wpl_home_row_that_is_not_a_position_is_refused(tmp_path: Path, home_row: str,
                                                        fragment: str) -> None:
    """A NaN home row was silently replaced by the first item's position."""
    lines = WPL.splitlines()
    lines[1] = home_row
    refused(tmp_path, "m.waypoints", "\n".join(lines) + "\n", fragment)


@pytest.mark.parametrize("column, value, fragment", [
    (3, "70000", "item 2 command: must be within [0, 65 535], got 70000"),
    (3, "16.5", "must be integers"),
    (3, "1e30", "must be integers"),
    (2, "-1", "item 2 frame: must be within [0, 255], got -1"),
    (2, "22", "item 2: unknown frame 22"),
    (11, "2", "item 2 autocontinue: must be within [0, 1], got 2"),
    (1, "7", "item 2 current: must be within [0, 1], got 7"),
    (8, "1e10", "item 2: latitude/longitude out of range"),
    (4, "1e39", "item 2 param1: must be within"),
])
def test_wpl_fields_outside_their_wire_types_are_refused_at_read(tmp_path: Path, column: int,
                                                                value: str, fragment: str) -> None:
    """Out-of-range item fields once compiled, then upload failed with struct.error."""
    lines = WPL.splitlines()
    fields = lines[3].split("\t")
    fields[column] = value
    lines[3] = "\t".join(fields)
    refused(tmp_path, "m.waypoints", "\n".join(lines) + "\n", fragment)


def test_kept_items_with_huge_local_x_are_refused_as_wire_overflow(tmp_path: Path) -> None:
    """A DO item in a local frame with x = 1e6 m cannot become an int32 of metres·1e4."""
    lines = WPL.splitlines()
    lines.insert(3, "2\t0\t1\t203\t0\t0\t0\t0\t1000000\t0\t0\t1")
    refused(tmp_path, "m.waypoints", "\n".join(lines) + "\n",
            "item 2 x: must be within [-214748, 214748], got 1e+06")


# -------------------------------------------------------------- 7. bounded reads
def test_dev_zero_is_refused_at_once(tmp_path: Path) -> None:
    """/dev/zero as a mission was read until MemoryError."""
    started = time.monotonic()
    status, _, err = run_cli(["compile", "/dev/zero", "-o", str(tmp_path / "p.json")])
    assert_refusal(status, err, "/dev/zero", tmp_path, {})
    assert "not a regular file (a device, FIFO or socket)" in err
    assert time.monotonic() - started < 2.0


def test_fifo_is_refused_without_waiting_for_a_writer(tmp_path: Path) -> None:
    fifo = tmp_path / "m.yaml"
    os.mkfifo(fifo)
    for argv in (["compile", str(fifo), "-o", str(tmp_path / "p.json")],
                 ["export", str(fifo), "--csv", str(tmp_path / "x.csv")],
                 ["upload", str(fifo), "--connect", "udpout://127.0.0.1:9"]):
        status, _, err = run_cli(argv, seconds=2.0)
        assert status == 2 and "not a regular file" in err and str(fifo) in err


def test_a_mission_larger_than_the_cap_is_refused(tmp_path: Path) -> None:
    big = tmp_path / "big.yaml"
    with open(big, "wb") as handle:   # sparse: no 64 MiB written to disk
        handle.write(YAML.encode())
        handle.truncate(R.MAX_MISSION_FILE_BYTES + 1)
    status, _, err = run_cli(["compile", str(big), "-o", str(tmp_path / "p.json")])
    assert_refusal(status, err, big, tmp_path / "none", {})
    assert "file: larger than 64 MiB, the limit for a mission file" in err


def test_read_input_stops_at_its_cap(tmp_path: Path) -> None:
    file = tmp_path / "f"
    file.write_bytes(b"x" * 1000)
    assert read_input(file, 1000) == b"x" * 1000
    with pytest.raises(InputError, match="larger than 0 MiB, the limit for a plan file"):
        read_input(file, 999, "plan file")
    with pytest.raises(InputError, match="not a regular file \\(a directory\\)"):
        read_input(tmp_path, 1000)


@pytest.mark.parametrize("kind", ["mission", "plan"])
def test_json_with_more_values_than_any_file_is_refused_before_parsing(tmp_path: Path,
                                                                       kind: str) -> None:
    count = R.MAX_JSON_VALUES[kind] + 1
    text = '{"fileType": "Plan", "format": "mavplan.plan", "version": 1, "x": [' + "0," * count + "0]}"
    name, command = ("m.plan", "compile") if kind == "mission" else ("p.mavplan.json", "export")
    refused(tmp_path, name, text, "JSON values, the limit for a", command)


# ------------------------------------------------------------ 8. item-count caps
def test_a_million_yaml_waypoints_are_refused_quickly(tmp_path: Path) -> None:
    """1 000 000 YAML waypoints were killed at 120 s with 3 GB."""
    text = HOME + "waypoints:\n" + "".join(f"  - {{north_m: {i % 1000}, east_m: {i // 1000}, alt_m: 10}}\n"
                                           for i in range(R.MAX_MISSION_ITEMS + 5))
    started = time.monotonic()
    refused(tmp_path, "m.yaml", text,
            "line 3: a list of more than 100 000 entries (the limit for waypoints and items)")
    # a bound on the work, not a benchmark: the old readers ran 39-120 s (3 GB) before
    # failing; a refusal at the cap takes 2-6 s here, more on a loaded machine
    assert time.monotonic() - started < 40.0


def test_a_million_wpl_items_are_refused_quickly(tmp_path: Path) -> None:
    """1 000 000 WPL items at 20 m were refused after 39 s with "shorten the holds"."""
    rows = [f"{i}\t0\t3\t16\t0\t0\t0\t0\t{47 + (i % 2000) * 1.8e-4:.7f}\t{8 + (i // 2000) * 2.6e-4:.7f}\t20\t1"
            for i in range(1, R.MAX_MISSION_ITEMS + 5)]
    started = time.monotonic()
    refused(tmp_path, "m.waypoints", WPL.split("\n", 2)[0] + "\n" + WPL.splitlines()[1] + "\n"
            + "\n".join(rows) + "\n", "more than 100 000 items (the limit for one file)")
    # a bound on the work, not a benchmark: the old readers ran 39-120 s (3 GB) before
    # failing; a refusal at the cap takes 2-6 s here, more on a loaded machine
    assert time.monotonic() - started < 40.0


def test_qgc_plan_item_lists_are_capped(tmp_path: Path) -> None:
    doc = copy.deepcopy(PLAN_DOC)
    doc["mission"]["items"] = doc["mission"]["items"][1:2] * (R.MAX_MISSION_ITEMS + 1)
    refused(tmp_path, "m.plan", json.dumps(doc),
            "mission: more than 100 000 mission items (the limit for one file)")


def test_a_long_flight_without_holds_names_its_real_cause(tmp_path: Path) -> None:
    """The too-long message suggested shortening holds a mission did not have. A flight
    whose straight legs at the speed limits already take more than a day is refused before
    the trajectory is built; one whose curves make it too long, after."""
    rows = "".join(f"  - {{north_m: {60_000 * (k % 2)}, east_m: {k * 50}, alt_m: 10}}\n"
                   for k in range(1, 30))
    started = time.monotonic()
    err = refused(tmp_path, "m.yaml", HOME + "waypoints:\n  - {north_m: 0, east_m: 0, alt_m: 10}\n"
                  + rows, "more than a day (86400 s): flying its 30 waypoints takes at least")
    assert "split the mission or raise the speed limits" in err and "hold" not in err
    assert time.monotonic() - started < 2.0
    # 80 legs of 870 m at 1 m/s: 69 600 s in straight lines, but each stop adds its braking
    rows = "".join(f"  - {{north_m: {870 * (k % 2)}, east_m: {k * 0.0}, alt_m: 10, hold_s: 1}}\n"
                   .replace("east_m: 0.0", f"east_m: {k}") for k in range(1, 81))
    err = refused(tmp_path, "m.yaml", HOME + "limits: {horizontal_speed_m_s: 1, "
                  "horizontal_acceleration_m_s2: 0.1}\nwaypoints:\n"
                  "  - {north_m: 0, east_m: 0, alt_m: 10}\n" + rows,
                  "more than a day (86400 s): flying its 81 waypoints takes")
    assert "takes at least" not in err and "and holds of 80 s; split the mission" in err


def test_waypoints_too_far_to_fly_in_a_day_are_refused_before_building(tmp_path: Path) -> None:
    """20 000 WPL waypoints 200 m apart (4 000 km) are refused from the straight legs alone,
    without building the trajectory (which once ran for seconds before the refusal)."""
    from mavplan.compiler import compile_mission
    rows = [f"{i}\t0\t3\t16\t0\t0\t0\t0\t{47 + (i % 200) * 1.8e-3:.7f}\t"
            f"{8 + (i // 200) * 2.6e-3:.7f}\t20\t1" for i in range(1, 20_000)]
    file = tmp_path / "m.waypoints"
    file.write_text(WPL.split("\n", 2)[0] + "\n" + WPL.splitlines()[1] + "\n" + "\n".join(rows))
    mission = load_mission(file)
    started = time.monotonic()
    # 19 999 legs of 200 m and 99 returns of 40 km: about 8 000 km at 8 m/s
    with pytest.raises(InputError, match=r"more than a day .* flying its 20000 waypoints takes "
                                         r"at least 99\d{4} s at these limits"):
        compile_mission(mission)
    assert time.monotonic() - started < 0.5


# ---------------------------------------------- 10. a vehicle's malformed fence on download
def test_format_qgc_plan_writes_the_fence_it_can_and_names_the_rest() -> None:
    nan = math.nan
    fence = [MissionItem(0, 0, 5001, param1=nan, x=47.0, y=8.0, mission_type=1),
             *(MissionItem(k, 0, 5002, param1=3.0, x=47.0 + k * 1e-4, y=8.0, mission_type=1)
               for k in (1, 2, 3)),
             MissionItem(4, 0, 5003, param1=-5.0, x=47.0, y=8.0, mission_type=1),
             MissionItem(5, 0, 5004, param1=30.0, x=nan, y=8.0, mission_type=1),
             MissionItem(6, 0, 5003, param1=40.0, x=47.001, y=8.001, mission_type=1),
             MissionItem(7, 0, 5001, param1=4.0, x=47.0, y=8.0, mission_type=1)]
    rally = [MissionItem(0, 3, 5100, x=47.0, y=8.0, z=nan, mission_type=2)]
    text = format_qgc_plan(GeodeticPoint(47.0, 8.0, nan), [], fence, rally)
    doc = json.loads(text)
    assert [len(p["polygon"]) for p in doc["geoFence"]["polygons"]] == [3]
    assert [c["circle"]["radius"] for c in doc["geoFence"]["circles"]] == [40.0]
    assert doc["rallyPoints"]["points"] == [] and doc["mission"]["plannedHomePosition"][2] is None
    problems = unwritable_items(fence, rally)
    assert [p.split(":")[0] for p in problems] == ["fence item 0", "fence item 4", "fence item 5",
                                                   "fence item 7", "rally item 0"]


def test_download_plan_with_a_nan_fence_vertex_count_writes_what_it_can(tmp_path: Path) -> None:
    """`download X.plan` once died with ValueError in the writer on a NaN fence param1."""
    from pymavlink.dialects.v20 import common
    mav = common.MAVLink(None)

    def fence_item(seq: int, command: int, param1: float, lat: float, lon: float):
        return mav.mission_item_int_encode(1, 1, seq, 0, command, int(seq == 0), 1, param1,
                                           0, 0, 0, int(lat * 1e7), int(lon * 1e7), 0, 1)

    plan = tmp_path / "back.plan"
    with ScriptedVehicle(PX4) as vehicle:
        vehicle.missions[1] = [fence_item(0, 5003, math.nan, 47.3978, 8.5456),
                               fence_item(1, 5004, 25.0, 47.3979, 8.5457)]
        status, out, err = run_cli(["download", str(plan), "--connect", vehicle.url,
                                    "--timeout", "5"], seconds=30)
    assert status == 0, err
    warnings_ = [line for line in err.splitlines() if "warning" in line]
    assert len(warnings_) == 1 and "1 fence/rally item(s) not written" in warnings_[0]
    assert "fence item 0: circle at 47.39" in warnings_[0] and "radius nan m" in warnings_[0]
    fence = read_qgc_plan(plan).fence
    assert [(i.command, i.param1) for i in fence] == [(5004, 25.0)]


# ----------------------------------------------------------------- 11. fuzz suite
HOSTILE = [1e308, -1e308, 1e-300, -1e-300, 5e-324, BIG_INT, -BIG_INT, 2**31, 2**63, 2**64, -1, 0,
           65_536, 256, 0.5, 16.5, True, False, None, "16", "nan", "", "x" * 300, [], {}, [1, 2],
           {"a": 1}, math.inf, -math.inf, math.nan, 3.4028235677973366e38, 86_401, 1e6,
           # the edges of the ranges, which reach the maths
           0.1, 100, 2.0000001, 500, 89, 1, 10_000, -500, 90, -90, 180, -180, 86_400, 1e-6,
           -360, 360, 1000, 3.4028234663852886e38]
FUZZ = dict(deadline=None, derandomize=True, database=None,
            suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def _leaves(tree, prefix=()):
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _leaves(value, prefix + (key,))
    elif isinstance(tree, list):
        for index, value in enumerate(tree):
            yield from _leaves(value, prefix + (index,))
    else:
        yield prefix


def _replace_leaves(tree, draw) -> object:
    tree = copy.deepcopy(tree)
    paths = list(_leaves(tree))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(paths))
        node = tree
        for key in path[:-1]:
            node = node[key]
        if isinstance(node, (dict, list)) and (not isinstance(node, list) or path[-1] < len(node)):
            node[path[-1]] = draw(st.sampled_from(HOSTILE))
    return tree


def _yaml_scalar(value: object) -> str:
    if isinstance(value, bool) or value is None or isinstance(value, (list, dict, str)):
        return json.dumps(value)
    if isinstance(value, float) and not math.isfinite(value):
        return {math.inf: ".inf", -math.inf: "-.inf"}.get(value, ".nan")
    return repr(value) if isinstance(value, float) else str(value)


_YAML_DOC = {"name": "fuzz", "home": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_m": 488.0},
             "frame": "local", "takeoff_alt_m": 10,
             "waypoints": [{"north_m": 0, "east_m": 0, "alt_m": 10},
                           {"north_m": 30, "east_m": 10, "alt_m": 12, "speed_m_s": 3, "yaw_deg": 45},
                           {"north_m": 60, "east_m": -10, "alt_m": 15, "hold_s": 2,
                            "acceptance_radius_m": 1}],
             "limits": {"horizontal_speed_m_s": 8, "vertical_speed_m_s": 2,
                        "horizontal_acceleration_m_s2": 4, "vertical_acceleration_m_s2": 3,
                        "tilt_max_deg": 30},
             "weights": {"c1": 10, "c2": 100, "c3": 1}, "stream_rate_hz": 50, "end": "land"}


def _yaml_text(doc: dict) -> str:
    """Block-style YAML of `doc`, every scalar spelled by `_yaml_scalar` (keeps big ints exact)."""
    def block(value, indent: str) -> list[str]:
        if isinstance(value, dict) and value:
            lines = []
            for key, item in value.items():
                if isinstance(item, (dict, list)) and item:
                    lines += [f"{indent}{key}:"] + block(item, indent + "  ")
                else:
                    lines.append(f"{indent}{key}: {_yaml_scalar(item)}")
            return lines
        if isinstance(value, list) and value:
            lines = []
            for item in value:
                inner = block(item, indent + "  ")
                lines += ([f"{indent}- {inner[0].strip()}"] + inner[1:]
                          if isinstance(item, (dict, list)) and item else
                          [f"{indent}- {_yaml_scalar(item)}"])
            return lines
        return [f"{indent}{_yaml_scalar(value)}"]
    return "\n".join(block(doc, "")) + "\n"


def _yaml_tricks(text: str, draw) -> str:
    """Sometimes one YAML construct a mission never needs: anchors, aliases, duplicates."""
    trick = draw(st.sampled_from(["none", "none", "anchor", "alias", "duplicate", "tag", "long"]))
    lines = text.splitlines()
    line = draw(st.integers(0, len(lines) - 1))
    if trick == "anchor" and ": " in lines[line]:
        lines[line] = lines[line].replace(": ", ": &x ", 1)
    elif trick == "alias":
        lines.append("end: *x")
    elif trick == "duplicate":
        lines.insert(line, lines[line])
    elif trick == "tag" and ": " in lines[line]:
        lines[line] = lines[line].replace(": ", ": !!binary ", 1)
    elif trick == "long" and ": " in lines[line]:
        lines[line] = lines[line].split(": ")[0] + ": " + "7" * 1500
    return "\n".join(lines) + "\n"


def _check_cli(argv: list[str], file: Path, out: Path, *, vehicle_may_be_absent: bool = False) -> int:
    before = snapshot(out)
    status, stdout, err = run_cli(argv)
    event(f"{argv[0]} exit {status}")
    if status == 2:
        assert_refusal(status, err, file, out, before)
    elif vehicle_may_be_absent and status == 1:
        assert "no vehicle heartbeat" in err and snapshot(out) == before
    else:
        assert status == 0, err
        assert "Traceback" not in err
    return status


def _assert_items_on_the_globe(plan_path: Path) -> None:
    plan = load_plan(plan_path)
    for item in plan.items:
        if item.frame in R.GLOBAL_FRAMES and (item.x, item.y) != (0.0, 0.0):
            assert -90 <= item.x <= 90 and -180 <= item.y <= 180, item
    assert math.isfinite(plan.duration_s) and 2 < plan.stream_rate_hz <= 500


def _dirs(tmp_path: Path) -> tuple[Path, Path]:
    k = len(list(tmp_path.iterdir()))
    src, out = tmp_path / f"in{k}", tmp_path / f"out{k}"
    src.mkdir()
    out.mkdir()
    return src, out


@settings(max_examples=200, **FUZZ)
@given(data=st.data())
def test_fuzz_yaml_reader_with_hostile_values(tmp_path: Path, data: st.DataObject) -> None:
    src, out = _dirs(tmp_path)
    file = src / "m.yaml"
    file.write_text(_yaml_tricks(_yaml_text(_replace_leaves(_YAML_DOC, data.draw)), data.draw))
    plan = out / "p.mavplan.json"
    if _check_cli(["compile", str(file), "-o", str(plan), "-q"], file, out) == 0:
        assert sorted(snapshot(out)) == ["p.mavplan.json"]
        _assert_items_on_the_globe(plan)


@settings(max_examples=200, **FUZZ)
@given(data=st.data())
def test_fuzz_qgc_plan_reader_with_hostile_values(tmp_path: Path, data: st.DataObject) -> None:
    src, out = _dirs(tmp_path)
    file = src / "m.plan"
    file.write_text(json.dumps(_replace_leaves(PLAN_DOC, data.draw), allow_nan=True))
    plan = out / "p.mavplan.json"
    if _check_cli(["compile", str(file), "-o", str(plan), "-q"], file, out) == 0:
        assert sorted(snapshot(out)) == ["p.mavplan.json"]
        _assert_items_on_the_globe(plan)


def _wpl_fields() -> list[list[str]]:
    return [line.split("\t") for line in WPL.splitlines()[1:]]


_WPL_TOKENS = ["nan", "NaN", "-nan", "inf", "-inf", "1e308", "-1e308", "1e-320", "9" * 400,
               "-" + "9" * 400, "4294967296", "65536", "-1", "256", "16.5", "1e30", "0x10", "",
               "3.4028235677973366e38", "86401", "٣", "1_000", "+5", "0"]


@settings(max_examples=200, **FUZZ)
@given(data=st.data())
def test_fuzz_wpl_reader_with_hostile_values(tmp_path: Path, data: st.DataObject) -> None:
    rows = _wpl_fields()
    for _ in range(data.draw(st.integers(1, 3))):
        row = data.draw(st.integers(0, len(rows) - 1))
        rows[row][data.draw(st.integers(0, 11))] = data.draw(st.sampled_from(_WPL_TOKENS))
    src, out = _dirs(tmp_path)
    file = src / "m.waypoints"
    file.write_text("QGC WPL 110\n" + "\n".join(" \t".join(r) for r in rows) + "\n")
    plan = out / "p.mavplan.json"
    if _check_cli(["compile", str(file), "-o", str(plan), "-q"], file, out) == 0:
        assert sorted(snapshot(out)) == ["p.mavplan.json"]
        _assert_items_on_the_globe(plan)


@settings(max_examples=200, **FUZZ)
@given(data=st.data())
def test_fuzz_plan_file_reader_with_hostile_values(compiled: str, tmp_path: Path,
                                                   data: st.DataObject) -> None:
    doc = json.loads(compiled)
    # hostile values where the checks are: metadata, items, and a few trajectory numbers
    target = {k: doc[k] for k in ("home", "stream_rate_hz", "limits", "weights", "items",
                                  "fence", "rally", "metrics", "name", "autopilot")}
    target["waypoints"] = doc["waypoints"][:2]
    target["edge"] = {"b": doc["trajectory"]["breakpoints_s"][:2],
                      "c": doc["trajectory"]["coefficients"][0][0], "y": doc["yaw"]["yaw_rad"][:2]}
    hostile = _replace_leaves(target, data.draw)
    doc.update({k: v for k, v in hostile.items() if k not in ("waypoints", "edge")})
    doc["waypoints"][:2] = hostile["waypoints"]
    doc["trajectory"]["breakpoints_s"][:2] = hostile["edge"]["b"]
    doc["trajectory"]["coefficients"][0][0] = hostile["edge"]["c"]
    doc["yaw"]["yaw_rad"][:2] = hostile["edge"]["y"]
    src, out = _dirs(tmp_path)
    file = src / "p.mavplan.json"
    file.write_text(json.dumps(doc, allow_nan=True))
    command = data.draw(st.sampled_from(["export", "upload"]))
    if command == "export":
        if _check_cli(["export", str(file), "--csv", str(out / "sp.csv"), "--rate", "5"],
                      file, out) == 0:
            assert sorted(snapshot(out)) == ["sp.csv"]
    else:
        _check_cli(["upload", str(file), "--connect", f"udpin://127.0.0.1:{_free_udp_port()}",
                    "--timeout", "0.05"], file, out, vehicle_may_be_absent=True)


def test_range_table_names_every_range() -> None:
    table = R.range_table_markdown()
    assert table.count("\n") > 25
    for allowed in (R.LAT_DEG, R.HOME_ALT_AMSL_M, R.SPEED_LIMIT_M_S, R.STREAM_RATE_HZ,
                    R.HOLD_S, R.YAW_DEG, R.ENERGY_WEIGHT, R.COMMAND, R.FENCE_RADIUS_M):
        assert str(allowed) in table

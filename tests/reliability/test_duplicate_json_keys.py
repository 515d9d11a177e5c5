"""A key given twice in one JSON object is refused by every JSON reader (QGC .plan, the plan
file, the fleet plan file), as the YAML reader refuses a duplicate key: exit status 2, one
stderr line naming the file and the key, no traceback, nothing written. Python's `json`
would keep the last value silently, so a file could say two things and mean one.

Each case first runs the same document without the duplicate, so a refusal is the
duplicate's doing and not some other problem of the file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from test_fuzz_cli import _free_udp_port, assert_refusal, run_cli, snapshot

from mavplan.compiler import compile_mission
from mavplan.errors import InputError
from mavplan.fileio import loads_unique_keys
from mavplan.mission import load_mission
from mavplan.plan import plan_to_json

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def _with_duplicate(doc: dict, path: tuple, key: str, value: Any) -> str:
    """`doc` as JSON text in which the object at `path` gives `key` a second time, `value`
    coming after the original (the last one is what a silent reader would keep)."""
    target: Any = doc
    for step in path:
        target = target[step]
    assert key in target
    text = json.dumps(doc, indent=4)
    original = json.dumps(target, indent=4)
    # The object's own lines, as they sit at their depth in the document.
    depth = 4 * len(path)
    shown = original.replace("\n", "\n" + " " * depth)
    assert text.count(shown) == 1, "the object to edit is not unique in the document"
    extra = f',\n{" " * (depth + 4)}{json.dumps(key)}: {json.dumps(value)}\n{" " * depth}}}'
    return text.replace(shown, shown[:-(depth + 2)].rstrip() + extra)


def _refused(argv: list[str], file: Path, out: Path, key: str) -> None:
    before = snapshot(out)
    status, stdout, err = run_cli(argv)
    assert_refusal(status, err, file, out, before)
    assert f'duplicate key "{key}"' in err, err
    assert stdout == ""


# ------------------------------------------------------------------------- QGC .plan
@pytest.mark.parametrize("path, key, value", [((), "version", 1),           # same value
                                               ((), "fileType", "Plan"),
                                               (("mission", "items", 1), "command", 16),
                                               (("geoFence", "circles", 0, "circle"),
                                                "radius", 25.0)],
                         ids=["top-version", "top-fileType", "item-command", "fence-radius"])
def test_qgc_plan_with_a_duplicate_key_is_refused_at_compile(tmp_path: Path, path: tuple,
                                                             key: str, value: Any) -> None:
    doc = json.loads((MISSIONS / "campus_survey.plan").read_text())
    out = tmp_path / "out"
    out.mkdir()
    plain = tmp_path / "plain.plan"
    plain.write_text(json.dumps(doc, indent=4))
    assert run_cli(["compile", str(plain), "-o", str(out / "p.json"), "-q"])[0] == 0
    (out / "p.json").unlink()
    mission = tmp_path / "dup.plan"
    mission.write_text(_with_duplicate(doc, path, key, value))
    _refused(["compile", str(mission), "-o", str(out / "p.json"), "-q"], mission, out, key)


# ------------------------------------------------------------------------- plan file
@pytest.fixture(scope="module")
def plan_doc() -> dict:
    return json.loads(plan_to_json(compile_mission(load_mission(
        MISSIONS / "paper_three_sections.yaml"))))


@pytest.mark.parametrize("path, key, value", [((), "format", "mavplan.plan"),
                                               ((), "version", 2),
                                               (("home",), "lat_deg", 47.0)],
                         ids=["top-format", "top-version", "home-lat"])
def test_plan_file_with_a_duplicate_key_is_refused_at_export(tmp_path: Path, plan_doc: dict,
                                                             path: tuple, key: str,
                                                             value: Any) -> None:
    out = tmp_path / "out"
    out.mkdir()
    plain = tmp_path / "plain.mavplan.json"
    plain.write_text(json.dumps(plan_doc, indent=4))
    assert run_cli(["export", str(plain), "--csv", str(out / "x.csv"), "--rate", "5"])[0] == 0
    (out / "x.csv").unlink()
    plan = tmp_path / "dup.mavplan.json"
    plan.write_text(_with_duplicate(plan_doc, path, key, value))
    _refused(["export", str(plan), "--csv", str(out / "x.csv"), "--rate", "5"], plan, out, key)


def test_plan_file_duplicate_inside_a_waypoint_is_refused_at_upload(tmp_path: Path,
                                                                    plan_doc: dict) -> None:
    """`upload` reads the file before it listens for a vehicle: the refusal comes first."""
    waypoint = plan_doc["waypoints"][1]
    key = next(iter(waypoint))
    plan = tmp_path / "dup.mavplan.json"
    plan.write_text(_with_duplicate(plan_doc, ("waypoints", 1), key, waypoint[key]))
    _refused(["upload", str(plan), "--connect", f"udpin://127.0.0.1:{_free_udp_port()}",
              "--timeout", "0.05"], plan, tmp_path, key)


# -------------------------------------------------------------------- fleet plan file
def test_fleet_plan_file_with_a_duplicate_key_is_refused_at_upload(tmp_path: Path) -> None:
    (tmp_path / "v1.yaml").write_text((MISSIONS / "paper_three_sections.yaml").read_text())
    (tmp_path / "fleet.yaml").write_text("fleet:\n  separation_m: 3.0\n  vehicles:\n"
                                         "    - {system_id: 1, mission: v1.yaml}\n")
    compiled = tmp_path / "fleet.mavplan.json"
    assert run_cli(["compile", str(tmp_path / "fleet.yaml"), "-o", str(compiled), "-q"])[0] == 0
    doc = json.loads(compiled.read_text())
    for path, key in (((), "version"), (("origin",), "alt_m")):
        target = doc
        for step in path:
            target = target[step]
        fleet = tmp_path / f"dup-{key}.mavplan.json"
        fleet.write_text(_with_duplicate(doc, path, key, target[key]))
        _refused(["upload", str(fleet), "--connect", f"udpin://127.0.0.1:{_free_udp_port()}",
                  "--timeout", "0.05"], fleet, tmp_path, key)


# ----------------------------------------------------------------- the shared decoder
def test_the_same_key_in_different_objects_is_not_a_duplicate() -> None:
    text = '{"a": [{"k": 1}, {"k": 2}], "b": {"k": {"k": 3}}, "k": 4}'
    assert loads_unique_keys("f.json", text) == json.loads(text)


def test_a_duplicate_deep_in_lists_is_named_with_its_file() -> None:
    with pytest.raises(InputError) as caught:
        loads_unique_keys("deep.json", '{"a": [[{"x": 1, "y": 2, "x": 3}]]}')
    assert str(caught.value) == 'deep.json: file: duplicate key "x" in a JSON object'

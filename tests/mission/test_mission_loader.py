"""load_mission dispatch: content first, then extension; unreadable files are InputError."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mavplan.errors import InputError
from mavplan.mission import load_mission

WPL_TEXT = ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.0\t8.0\t400\t1\n"
            "1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10\t1\n")
PLAN_TEXT = ('{"fileType": "Plan", "version": 1, "mission": {"version": 2, '
             '"plannedHomePosition": [47.0, 8.0, 400], "items": [{"type": "SimpleItem", '
             '"command": 22, "frame": 3, "autoContinue": true, '
             '"params": [0, 0, 0, null, 47.0, 8.0, 12]}]}}')
YAML_TEXT = ("home: {lat_deg: 47.0, lon_deg: 8.0, alt_m: 400}\n"
             "waypoints: [{north_m: 0, east_m: 0, alt_m: 14}]\n")


@pytest.mark.parametrize("name, text, height", [
    ("a.waypoints", WPL_TEXT, 10.0), ("a.txt", WPL_TEXT, 10.0), ("a.plan", WPL_TEXT, 10.0),
    ("a.plan", PLAN_TEXT, 12.0), ("a.txt", PLAN_TEXT, 12.0), ("a.json", PLAN_TEXT, 12.0),
    ("a.yaml", YAML_TEXT, 14.0), ("a.yml", YAML_TEXT, 14.0),
    ("a.waypoints", "\ufeff" + WPL_TEXT.replace("\n", "\r\n"), 10.0),
])
def test_dispatch(tmp_path: Path, name: str, text: str, height: float) -> None:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    mission = load_mission(path)
    assert mission.waypoints[0].position.down_m == -height
    assert mission.source_path == path


@pytest.mark.parametrize("name, data, fragment", [
    ("a.kml", b"<kml/>", "unknown mission format (extension '.kml'"),
    ("a.plan", b"", "empty file"),
    ("a.plan", b"  \n\t\n", "empty file"),
    ("a.waypoints", b"QGC WPL 110\n\xff\xfe\n", "not UTF-8 text"),
])
def test_unreadable(tmp_path: Path, name: str, data: bytes, fragment: str) -> None:
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(InputError, match=re.escape(fragment)):
        load_mission(path)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError) as caught:
        load_mission(tmp_path / "nope.plan")
    assert str(caught.value).startswith(f"{tmp_path / 'nope.plan'}: cannot read: ")

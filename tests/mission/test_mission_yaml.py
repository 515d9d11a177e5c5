"""The native YAML format: content, take-off point, errors naming the key or item."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from mavplan.errors import InputError
from mavplan.mission import load_mission
from mavplan.mission.geodesy import ned_to_geodetic
from mavplan.mission.model import EndAction, GeodeticPoint, Limits, Weights

BASE = """\
name: test
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
waypoints:
  - {north_m: 10, east_m: 0, alt_m: 10}
  - {north_m: 40, east_m: 20, down_m: -15, speed_m_s: 3, hold_s: 0}
  - {north_m: 60, east_m: -10, alt_m: 15, hold_s: 5, yaw_deg: -90, acceptance_radius_m: 1}
"""


def _write(tmp_path: Path, text: str, name: str = "m.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_local_mission(tmp_path: Path) -> None:
    mission = load_mission(_write(tmp_path, BASE + "limits: {tilt_max_deg: 25}\n"
                                  "weights: {c1: 1, c2: 50}\nstream_rate_hz: 20\nend: rtl\n"))
    assert [w.position.as_tuple() for w in mission.waypoints] == [
        (0.0, 0.0, -10.0), (10.0, 0.0, -10.0), (40.0, 20.0, -15.0), (60.0, -10.0, -15.0)]
    take_off, first, second, last = mission.waypoints
    assert take_off.source_seq is None and first.source_seq == 0
    assert second.speed_m_s == 3.0 and last.speed_m_s is None
    assert (last.hold_s, last.yaw_deg, last.acceptance_radius_m) == (5.0, 270.0, 1.0)
    assert mission.limits == Limits(tilt_max_deg=25.0)
    assert mission.weights == Weights(c1=1.0, c2=50.0, c3=1.0)
    assert (mission.stream_rate_hz, mission.end_action, mission.name) == (
        20.0, EndAction.RTL, "test")
    commands = [i.command for i in mission.items]
    assert commands == [22, 16, 178, 16, 16, 20]  # upload items derived from waypoints
    assert mission.items[2].param2 == 3.0 and mission.items[5].seq == 5


def test_global_frame_and_takeoff_alt(tmp_path: Path) -> None:
    home = GeodeticPoint(47.397742, 8.545594, 488.0)
    lat, lon, _ = ned_to_geodetic(100.0, 50.0, 0.0, home)
    mission = load_mission(_write(tmp_path, f"""\
        home: {{lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}}
        frame: global
        takeoff_alt_m: 5
        waypoints:
          - {{lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 20}}
          - {{lat_deg: {lat!r}, lon_deg: {lon!r}, alt_m: 20}}
        end: land
        """))
    assert mission.waypoints[0].position.as_tuple() == (0.0, 0.0, -5.0)
    assert mission.waypoints[1].position.as_tuple() == (0.0, 0.0, -20.0)
    assert mission.waypoints[2].position.north_m == pytest.approx(100.0, abs=1e-6)
    assert mission.waypoints[2].position.east_m == pytest.approx(50.0, abs=1e-6)
    assert mission.end_action is EndAction.LAND and mission.name == "m"
    path_text = (tmp_path / "m.yaml").read_text().replace(
        f"lat_deg: {lat!r}, lon_deg: {lon!r}", "lat_deg: -47.397742, lon_deg: -171.454406")
    (tmp_path / "far.yaml").write_text(path_text)
    with pytest.raises(InputError, match=r"far\.yaml: waypoints\[1\]: 19\d{3} km from "
                       r"home \(limit 100 km\)"):
        load_mission(tmp_path / "far.yaml")
    wp = mission.items[2]
    assert (wp.x, wp.y, wp.z) == (pytest.approx(lat, abs=1e-12),
                                  pytest.approx(lon, abs=1e-12), pytest.approx(20.0))


def test_first_waypoint_above_home_is_the_takeoff_point(tmp_path: Path) -> None:
    mission = load_mission(_write(tmp_path, """\
        home: {lat_deg: 47.0, lon_deg: 8.0, alt_m: 400}
        waypoints:
          - {north_m: 0, east_m: 0, alt_m: 12, yaw_deg: 45}
          - {north_m: 30, east_m: 0, alt_m: 12}
          - {north_m: 30, east_m: 0, alt_m: 12, hold_s: 4}
        """))
    assert len(mission.waypoints) == 2
    assert mission.waypoints[0].source_seq == 0 and mission.waypoints[0].yaw_deg == 45.0
    assert mission.waypoints[1].hold_s == 4.0  # same point with a hold: merged


@pytest.mark.parametrize("edit, where, fragment", [
    (lambda t: t.replace("name: test", "nmae: test"), "mission",
     "unknown key 'nmae'"),
    (lambda t: t.replace("speed_m_s: 3", "sped_m_s: 3"), "waypoints[1]",
     "unknown key 'sped_m_s'"),
    (lambda t: t + "limits: {horizontal_sped_m_s: 3}\n", "limits",
     "did you mean 'horizontal_speed_m_s'?"),
    (lambda t: t + "weights: {c4: 1}\n", "weights", "unknown key 'c4'"),
    (lambda t: t.replace("home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}\n", ""),
     "mission", "missing key 'home'"),
    (lambda t: t.replace(", alt_m: 488.0", ""), "home", "missing key 'alt_m'"),
    (lambda t: t.replace("north_m: 40", "north_m: .nan"), "waypoints[1].north_m",
     "must be finite, got nan"),
    (lambda t: t.replace("alt_m: 488.0", "alt_m: .inf"), "home.alt_m", "must be finite"),
    (lambda t: t.replace("hold_s: 5", "hold_s: -5"), "waypoints[2].hold_s",
     "must be within [0, 86 400] s, got -5"),
    (lambda t: t.replace("north_m: 60", "north_m: '60'"), "waypoints[2].north_m",
     "expected a number"),
    (lambda t: t.replace("down_m: -15", "alt_m: 15, down_m: -15"), "waypoints[1]",
     "exactly one of 'alt_m' (up) or 'down_m'"),
    (lambda t: t.replace("north_m: 60, east_m: -10, alt_m: 15, hold_s: 5",
                         "north_m: 40, east_m: 20, alt_m: 15"), "waypoints[2]",
     "duplicate consecutive waypoint"),
    (lambda t: t.replace("north_m: 60", "north_m: 7000000"), "waypoints[2].north_m",
     "must be within [-100 000, 100 000] m, got 7000000"),
    (lambda t: t.replace("north_m: 60, east_m: -10", "north_m: 90000, east_m: 90000"),
     "waypoints[2]",
     "127 km from home (limit 100 km)"),
    (lambda t: t.replace("alt_m: 10}", "alt_m: 0.2}"), "waypoints[0]",
     "take-off height 0.2 m"),
    (lambda t: t + "frame: ned\n", "frame", "must be 'local' or 'global'"),
    (lambda t: t + "end: crash\n", "end", "must be hold, land or rtl"),
    (lambda t: t + "limits: {tilt_max_deg: 95}\n", "limits.tilt_max_deg",
     "must be within [1, 89] deg, got 95"),
    (lambda t: t + "limits: {vertical_speed_m_s: 0}\n", "limits.vertical_speed_m_s",
     "must be within [0.1, 100] m/s, got 0"),
    (lambda t: t + "stream_rate_hz: -1\n", "stream_rate_hz", "must be within (2, 500] Hz"),
    (lambda t: t.replace("speed_m_s: 3", "speed_m_s: 9"), "waypoints[1].speed_m_s",
     "9 m/s is above the horizontal speed limit 8 m/s"),
    (lambda t: t.replace("waypoints:", "waypoints: []\nx:"), "mission", "unknown key 'x'"),
    (lambda t: t + "  - [1, 2, 3]\n", "waypoints[3]", "expected a mapping"),
    (lambda t: t + "extra: [\n", "line 8", "not valid YAML"),
    (lambda t: "", "file", "empty file"),
])
def test_yaml_errors_name_the_key(tmp_path: Path, edit, where: str, fragment: str) -> None:
    path = _write(tmp_path, edit(BASE))
    with pytest.raises(InputError) as caught:
        load_mission(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: {where}: "), message
    assert fragment in message and "\n" not in message


def test_yml_extension_and_format_doc_is_valid(tmp_path: Path) -> None:
    """The module docstring's example (the README's format reference) loads as written."""
    from mavplan.mission import yaml_format

    doc = yaml_format.__doc__
    example = doc[doc.index("```yaml") + 7:doc.index("```", doc.index("```yaml") + 7)]
    mission = load_mission(_write(tmp_path, example, "doc.yml"))
    assert mission.name == "campus-loop" and len(mission.waypoints) == 3
    assert mission.limits == Limits() and mission.weights == Weights()

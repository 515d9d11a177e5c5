"""`mavplan compile FLEET.yaml`: missions from different homes in one frame, the delay that
separates a crossing, refusals, the fleet plan file, and the fleet file reader's refusals."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from mavplan.cli.main import main
from mavplan.fleet.compile import compile_fleet, fleet_arrays
from mavplan.fleet.fleet_file import load_fleet_plan
from mavplan.fleet.frame import vehicle_frame
from mavplan.fleet.schedule import DELAY_RESOLUTION_S, certify_pairs
from mavplan.fleet.yaml_format import load_fleet
from mavplan.mission.geodesy import geodetic_to_ned, ned_to_geodetic
from mavplan.mission.model import GeodeticPoint
from mavplan.trajectory.separation import sampled_separations, track_positions

HOME_A = GeodeticPoint(47.397742, 8.545594, 488.0)
# About 100 m south and 100 m east of HOME_A, 2 m higher.
HOME_B = GeodeticPoint(47.396843, 8.546917, 490.0)

EAST = """name: east
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
waypoints:
  - {north_m: 0, east_m: 0, alt_m: 20}
  - {north_m: 0, east_m: 200, alt_m: 20}
"""
# From ~100 m south of A's track to ~100 m north of it, crossing it at the same moment as A,
# 1 m lower than A (488 + 20 against 490 + 19 m AMSL).
NORTH = """name: north
home: {lat_deg: 47.396843, lon_deg: 8.546917, alt_m: 490.0}
waypoints:
  - {north_m: 0, east_m: 0, alt_m: 19}
  - {north_m: 200, east_m: 0, alt_m: 19}
"""


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def write_fleet(folder: Path, body: str, missions: dict[str, str] | None = None) -> Path:
    for name, text in (missions or {"east.yaml": EAST, "north.yaml": NORTH}).items():
        (folder / name).write_text(text)
    path = folder / "fleet.yaml"
    path.write_text(body)
    return path


CROSSING = """fleet:
  separation_m: 5
  separation_vertical_m: 2
  vehicles:
    - {system_id: 1, mission: east.yaml}
    - {system_id: 2, mission: north.yaml}
"""


def exact_and_sampled(fleet, starts, rate_hz=100.0):
    """The certificate (`certify_pairs`) and the dense samples of the first two vehicles when
    their plans start at `starts`."""
    taus, breaks, residual = fleet_arrays(fleet.vehicles[:2])
    exact = certify_pairs(taus, breaks, starts, residual, fleet.rule)
    sampled = sampled_separations(fleet.tracks(list(starts) + [v.start_s for v in
                                                               fleet.vehicles[2:]]),
                                  [[0, 1]], rate_hz, fleet.rule.horizontal_m)
    return exact, sampled


def sampled_conflict(sampled, rule):
    return bool(sampled.vertical_within_m[0] < rule.vertical_m)


def test_crossing_tracks_get_the_smallest_delay_that_separates_them(tmp_path, capsys):
    path = write_fleet(tmp_path, CROSSING)
    out_file, png = tmp_path / "fleet.mavplan.json", tmp_path / "fleet.png"
    code, out, err = run(["compile", path, "-o", out_file, "--plot", png], capsys)
    assert code == 0, err
    fleet = load_fleet_plan(out_file)
    first, later = fleet.vehicles
    assert first.start_s == 0.0 and later.requested_start_s == 0.0
    delay = later.start_s
    assert 0.0 < delay <= 1.0  # the first grid delay separates them, bisection refines it
    # Certified at the schedule, and dense sampling confirms (it never finds less).
    certified = fleet.separations
    assert not certified.conflict[0]
    assert 5.0 <= certified.horizontal_m[0] < 5.5
    exact, sampled = exact_and_sampled(fleet, [0.0, delay])
    assert exact.horizontal_m[0] == pytest.approx(certified.horizontal_m[0], abs=1e-9)
    assert sampled.horizontal_m[0] >= certified.horizontal_m[0]
    assert not sampled_conflict(sampled, fleet.rule)
    # Without the delay, and with one resolution step less, they conflict, exactly; the
    # samples see the conflict without the delay.
    for start in (0.0, delay - DELAY_RESOLUTION_S):
        exact, sampled = exact_and_sampled(fleet, [0.0, start])
        assert exact.conflict[0] and exact.horizontal_m[0] < 5.0
        assert exact.vertical_within_m[0] == pytest.approx(1.0, abs=1e-6)
    assert sampled_conflict(exact_and_sampled(fleet, [0.0, 0.0])[1], fleet.rule)
    assert f"+{delay:.2f} s" in out and "1 certified, no conflict" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    doc = json.loads(out_file.read_text())
    assert doc["format"] == "mavplan.fleet"
    assert doc["certificate"]["pairs"][0]["system_ids"] == [1, 2]
    assert doc["vehicles"][1]["plan"]["format"] == "mavplan.plan"


def test_different_homes_are_compared_in_the_first_home_frame(tmp_path):
    fleet = compile_fleet(load_fleet(write_fleet(tmp_path, CROSSING)))
    later = fleet.vehicles[1]
    tracks = fleet.tracks()
    # B's take-off point, 19 m above its home, where geodesy puts it in A's frame.
    n, e, _ = geodetic_to_ned(HOME_B.lat_deg, HOME_B.lon_deg, HOME_B.alt_m, HOME_A)
    np.testing.assert_allclose(track_positions(tracks, [0.0])[1, 0],
                               [n, e, HOME_A.alt_m - (HOME_B.alt_m + 19.0)], atol=1e-6)
    assert 90 < -n < 110 and 90 < e < 110
    # Along B's whole plan, the fleet frame agrees with the exact geodetic conversion.
    local = later.plan.evaluate(np.linspace(0.0, later.plan.duration_s, 50))
    lat, lon, alt = ned_to_geodetic(local[:, 0], local[:, 1], local[:, 2], HOME_B)
    exact = np.stack(geodetic_to_ned(lat, lon, alt, HOME_A), axis=1)
    assert np.abs(later.frame.points(local) - exact).max() < 1e-6
    assert later.frame.residual_m < 1e-6


def test_the_frame_map_is_affine_and_its_residual_bounds_the_error_far_from_home():
    # Homes 5 km apart, a track 2 km across: translating alone would be ~1 m off.
    lat, lon, _ = ned_to_geodetic(3000.0, 4000.0, 0.0, HOME_A)
    home = GeodeticPoint(float(lat), float(lon), 500.0)
    rng = np.random.default_rng(1)
    points = np.c_[rng.uniform(-1000, 1000, (200, 2)), -rng.uniform(10, 50, 200)]
    frame = vehicle_frame(home, HOME_A, points[:10], (-1000.0, -1000.0), (1000.0, 1000.0))
    g_lat, g_lon, g_alt = ned_to_geodetic(points[:, 0], points[:, 1], points[:, 2], home)
    exact = np.stack(geodetic_to_ned(g_lat, g_lon, g_alt, HOME_A), axis=1)
    mapped = frame.points(points)
    error = np.hypot(*(mapped - exact)[:, :2].T)
    assert error.max() <= frame.residual_m < 2e-3
    np.testing.assert_allclose(mapped[:, 2], exact[:, 2], atol=1e-9)  # heights above homes
    translated = points[:, :2] + frame.offset_ned_m[:2]
    assert np.hypot(*(translated - exact[:, :2]).T).max() > 0.5


def test_a_refused_conflict_names_the_pair_the_time_and_the_distance(tmp_path, capsys):
    body = CROSSING.replace("  vehicles:", "  on_conflict: refuse\n  vehicles:")
    path = write_fleet(tmp_path, body)
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = run(["compile", path, "-o", tmp_path / "f.mavplan.json"], capsys)
    assert code == 2 and out == "" and "Traceback" not in err
    line, = err.strip().splitlines()
    assert line.startswith(f"mavplan: error: {path}: systems 1 and 2 conflict: ")
    found = re.search(r"([\d.]+) m apart horizontally .* and ([\d.]+) m vertically .* at "
                      r"t = ([\d.]+) s \(on_conflict: refuse\)", line)
    assert found, line
    horizontal, vertical, time_s = (float(x) for x in found.groups())
    fleet = compile_fleet(load_fleet(write_fleet(tmp_path, CROSSING)))
    exact, sampled = exact_and_sampled(fleet, [0.0, 0.0], rate_hz=200.0)
    assert horizontal == pytest.approx(max(exact.conflict_horizontal_m[0], 0.0), abs=0.006)
    assert time_s == pytest.approx(exact.conflict_time_s[0], abs=0.006)
    assert vertical == pytest.approx(1.0, abs=0.006) and 15.0 < time_s < 35.0
    assert sampled.horizontal_m[0] == pytest.approx(exact.horizontal_m[0], abs=0.1)
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written


def test_a_conflict_no_delay_resolves_is_refused(tmp_path, capsys):
    # A ends resting on B's route and B passes there after A arrives: every later start of B
    # still passes A, so no delay up to max_delay_s helps.
    short_east = EAST.replace("east_m: 200", "east_m: 100")
    far_south = NORTH.replace("47.396843", "47.395045").replace("north_m: 200",
                                                                 "north_m: 400")
    body = CROSSING.replace("  vehicles:", "  max_delay_s: 20\n  vehicles:")
    path = write_fleet(tmp_path, body, {"east.yaml": short_east, "north.yaml": far_south})
    code, out, err = run(["compile", path, "-o", tmp_path / "f.mavplan.json"], capsys)
    assert code == 2 and out == ""
    line, = err.strip().splitlines()
    assert line.startswith(f"mavplan: error: {path}: systems 1 and 2 conflict: ")
    assert "no start delay of system 2 up to 20 s (fleet.max_delay_s)" in line
    assert not (tmp_path / "f.mavplan.json").exists()


def test_separated_fleet_keeps_its_starts_and_round_trips(tmp_path, capsys):
    # The crossing with vehicle 2 requested 30 s later (A is long past), and vehicle 7 from a
    # home 300 m north of A's, flying west from 100 s on: every pair is separated as asked.
    lat, lon, _ = ned_to_geodetic(300.0, 0.0, 0.0, HOME_A)
    west = EAST.replace("47.397742", repr(float(lat))).replace("8.545594", repr(float(lon)))
    west = west.replace("east_m: 200", "east_m: -200")
    body = CROSSING.replace("mission: north.yaml}", "mission: north.yaml, start_delay_s: 30}")
    body = body.replace("    - {system_id: 1", "    - {system_id: 7, mission: west.yaml, "
                        "start_delay_s: 100}\n    - {system_id: 1")
    path = write_fleet(tmp_path, body, {"east.yaml": EAST, "north.yaml": NORTH,
                                        "west.yaml": west})
    out_file = tmp_path / "fleet.mavplan.json"
    code, out, err = run(["compile", path, "-o", out_file, "-q"], capsys)
    assert code == 0 and out == "", err
    fleet = load_fleet_plan(out_file)
    assert [v.system_id for v in fleet.vehicles] == [7, 1, 2]
    assert [v.start_s for v in fleet.vehicles] == [100.0, 0.0, 30.0]
    compiled = compile_fleet(load_fleet(path))
    np.testing.assert_array_equal(fleet.separations.horizontal_m,
                                  compiled.separations.horizontal_m)
    np.testing.assert_array_equal(fleet.separations.pairs, [[0, 1], [0, 2], [1, 2]])
    for loaded, fresh in zip(fleet.vehicles, compiled.vehicles):
        np.testing.assert_array_equal(loaded.plan.trajectory.coefficients,
                                      fresh.plan.trajectory.coefficients)
        np.testing.assert_array_equal(loaded.frame.rotation, fresh.frame.rotation)
    # 7 waits 300 m north of 1's take-off point while 1 leaves it at rest: 300 m at t ≈ 0
    # (the distance is flat to the tenth of a micrometre over the first tens of ms).
    assert fleet.separations.horizontal_m[0] == pytest.approx(300.0, abs=1e-6)
    assert fleet.separations.time_s[0] < 0.1
    # 2 rests ≈ 100 m north and east of 1's home from its end on, while 7 waits at (300, 0):
    # √(200² + 100²) apart; and 2 waits ≈ 100 m south of 1's track while 1 passes it.
    assert fleet.separations.horizontal_m[1] == pytest.approx(np.hypot(200.0, 100.0), abs=0.5)
    assert fleet.separations.horizontal_m[2] == pytest.approx(100.0, abs=0.5)
    assert fleet.vehicles[1].start_s < fleet.separations.time_s[2] < fleet.vehicles[2].start_s


BAD_FLEETS = [
    ("fleet:\n  separation_m: 5\n  vehicles: [{system_id: 1, mission: east.yaml}]\n"
     "  seperation_vertical_m: 2\n", "fleet", "unknown key 'seperation_vertical_m'"),
    ("fleet:\n  vehicles: [{system_id: 1, mission: east.yaml}]\n", "fleet",
     "missing key 'separation_m'"),
    ("fleet:\n  separation_m: 0\n  vehicles: [{system_id: 1, mission: east.yaml}]\n",
     "fleet.separation_m", "must be in (0, 10000]"),
    ("fleet:\n  separation_m: .nan\n  vehicles: [{system_id: 1, mission: east.yaml}]\n",
     "fleet.separation_m", "must be finite"),
    ("fleet:\n  separation_m: 5\n  max_delay_s: 7200\n"
     "  vehicles: [{system_id: 1, mission: east.yaml}]\n", "fleet.max_delay_s",
     "must be in [0, 3600]"),
    ("fleet:\n  separation_m: 5\n  on_conflict: wait\n"
     "  vehicles: [{system_id: 1, mission: east.yaml}]\n", "fleet.on_conflict",
     "must be delay or refuse"),
    ("fleet:\n  separation_m: 5\n  vehicles: [{system_id: 1, mission: east.yaml},"
     " {system_id: 1, mission: north.yaml}]\n", "fleet.vehicles[1].system_id",
     "1 is also the system id of vehicles[0]"),
    ("fleet:\n  separation_m: 5\n  vehicles: [{system_id: 256, mission: east.yaml}]\n",
     "fleet.vehicles[0].system_id", "must be an integer in 1..255"),
    ("fleet:\n  separation_m: 5\n  vehicles: [{system_id: 1, mission: east.yaml,"
     " start_delay_s: -1}]\n", "fleet.vehicles[0].start_delay_s", "must be in [0, 86400]"),
    ("fleet:\n  separation_m: 5\n  vehicles: [{system_id: 1, mission: missing.plan}]\n",
     "fleet.vehicles[0].mission", "missing.plan does not exist"),
    ("fleet:\n  separation_m: 5\n  vehicles: [{system_id: 1, mission: fleet.yaml}]\n",
     "fleet.vehicles[0].mission", "is a fleet file, not a mission"),
    ("fleet:\n  separation_m: 5\n  vehicles: []\n", "fleet.vehicles", "must be a non-empty list"),
    ("fleet:\n  separation_m: &s 5\n  max_delay_s: *s\n"
     "  vehicles: [{system_id: 1, mission: east.yaml}]\n", "line 2", "YAML anchor '&s' is not allowed"),
    ("fleet:\n  separation_m: 5\n  separation_m: 6\n"
     "  vehicles: [{system_id: 1, mission: east.yaml}]\n", "line 3", "duplicate key"),
    ("fleet:\n  separation_m: 5\n  vehicles: [{system_id: 1, mission: east.yaml}]\n"
     "name: x\n", "file", "unknown key 'name'"),
    ("fleet: [1, 2\n", "line 2", "not valid YAML"),
]


@pytest.mark.parametrize("body, item, problem", BAD_FLEETS)
def test_the_fleet_file_reader_refuses_bad_files_in_one_line(tmp_path, capsys, body, item,
                                                             problem):
    path = write_fleet(tmp_path, body)
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = run(["compile", path, "-o", tmp_path / "f.mavplan.json"], capsys)
    assert code == 2 and out == "" and "Traceback" not in err
    line, = err.strip().splitlines()
    assert line.startswith(f"mavplan: error: {path}: {item}: "), line
    assert problem in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_mission_only_options_and_bad_missions_are_refused(tmp_path, capsys):
    path = write_fleet(tmp_path, CROSSING)
    code, out, err = run(["compile", path, "-o", tmp_path / "f.json", "--corridor", "3"], capsys)
    assert code == 2 and err.strip() == (f"mavplan: error: {path}: --corridor: applies to "
                                         "one mission; give it in each mission file of the "
                                         "fleet")
    # A mission's own error names the mission file.
    (tmp_path / "north.yaml").write_text(NORTH.replace("north_m: 200", "nort_m: 200"))
    code, out, err = run(["compile", path, "-o", tmp_path / "f.json"], capsys)
    assert code == 2 and err.startswith(f"mavplan: error: {tmp_path / 'north.yaml'}: ")
    # The output may not overwrite a mission of the fleet.
    (tmp_path / "north.yaml").write_text(NORTH)
    code, out, err = run(["compile", path, "-o", tmp_path / "east.yaml"], capsys)
    assert code == 2 and "would overwrite the input" in err
    assert (tmp_path / "east.yaml").read_text() == EAST

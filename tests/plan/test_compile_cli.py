"""`mavplan compile` / `mavplan export` end to end (in-process through main(argv), once as a
subprocess) on the example missions, every shared test mission, and bad input."""

from __future__ import annotations

import csv
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mavplan.cli.main import main
from mavplan.plan import load_plan, save_plan

REPO = Path(__file__).resolve().parents[2]


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(code, out, err, source, tmp_path, before=None):
    """Exit 2, one stderr line naming the file, no traceback, nothing new written."""
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"mavplan: error: {source}: "), lines[0]
    assert "Traceback" not in err and out == ""
    if before is not None:
        assert sorted(p.name for p in tmp_path.iterdir()) == before
    return lines[0]


def test_example_missions_compile_with_report_and_plot(missions_dir, tmp_path, capsys):
    missions = sorted(p for p in missions_dir.iterdir() if p.is_file())
    assert len(missions) >= 3
    compiled = 0
    for index, mission in enumerate(missions):
        out_path, png = tmp_path / f"{mission.name}.json", tmp_path / f"{mission.name}.png"
        plot = ["--plot", png] if index == 0 else []  # one plot is enough (drawing is slow)
        code, out, err = run(["compile", mission, "-o", out_path] + plot, capsys)
        if code != 0:  # refused missions must still fail cleanly
            assert_refused(code, out, err, mission, tmp_path)
            assert not out_path.exists() and not png.exists()
            continue
        compiled += 1
        plan = load_plan(out_path)
        for word in ("segments", "duration", "distance", "energy", "horizontal speed",
                     "tilt", "items kept but not flown"):
            assert word in out
        assert f"{plan.metrics.duration_s:.2f} s" in out
        if plot:
            assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        for _, limit, margin in plan.metrics.margins(plan.limits).values():
            assert margin >= -1e-9 * limit
    assert compiled >= 2


def test_every_shared_mission_compiles_or_is_refused_in_one_line(testdata, tmp_path, capsys):
    files = sorted(p for p in (testdata / "missions").rglob("*") if p.is_file())
    assert len(files) >= 20
    outcomes = {}
    for mission in files:
        out_path = tmp_path / "out.json"
        code, out, err = run(["compile", mission, "-o", out_path, "-q"], capsys)
        if code == 0:
            plan = load_plan(out_path)
            assert plan.duration_s > 0 and err == ""
            out_path.unlink()
            outcomes[mission.name] = "compiled"
        else:
            line = assert_refused(code, out, err, mission, tmp_path, before=[])
            assert any(w in line for w in ("item", "segment", "mission", "file")), line
            outcomes[mission.name] = line
    assert sum(v == "compiled" for v in outcomes.values()) >= 8, outcomes
    jump = outcomes["ardupilot_copter_terrain_mission.txt"]  # waypoints ~7 000 km from home
    assert re.search(r": item \d+: .*\d{4} km", jump), jump


def test_items_kept_but_not_flown_are_listed_with_reasons(testdata, tmp_path, capsys):
    mission = testdata / "missions" / "wpl" / "ardupilot_copter_AVC2013_mission.txt"
    code, out, _ = run(["compile", mission, "-o", tmp_path / "avc.json"], capsys)
    assert code == 0
    plan = load_plan(tmp_path / "avc.json")
    assert plan.not_flown
    for n in plan.not_flown:
        assert f"item {n.item.seq}: {n.reason}" in out


YAML_HEAD = "home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}\n"
BAD_MISSIONS = {
    "empty.yaml": "",
    "nan.yaml": YAML_HEAD + "waypoints:\n  - {north_m: 0, east_m: 0, alt_m: 10}\n"
                            "  - {north_m: .nan, east_m: 5, alt_m: 10}\n",
    "duplicate.yaml": YAML_HEAD + "waypoints:\n  - {north_m: 0, east_m: 0, alt_m: 10}\n"
                                  "  - {north_m: 20, east_m: 5, alt_m: 10}\n"
                                  "  - {north_m: 20, east_m: 5, alt_m: 10}\n",
    "frame.yaml": YAML_HEAD + "frame: sideways\nwaypoints:\n  - {north_m: 0, east_m: 0, alt_m: 10}\n",
    "jump.yaml": YAML_HEAD + "frame: global\nwaypoints:\n  - {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 10}\n"
                             "  - {lat_deg: 36.32, lon_deg: 138.65, alt_m: 10}\n",
    "truncated.plan": '{"fileType": "Plan", "mission": {"items": [{"type": "SimpleItem", ',
    "frame.waypoints": "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.39\t8.54\t488\t1\n"
                       "1\t0\t77\t16\t0\t0\t0\t0\t47.391\t8.541\t20\t1\n",
}


@pytest.mark.parametrize("name", sorted(BAD_MISSIONS))
def test_bad_missions_exit_2_with_one_line_and_no_output(name, tmp_path, capsys):
    src = tmp_path / name
    src.write_text(BAD_MISSIONS[name])
    before = sorted(p.name for p in tmp_path.iterdir())
    code, out, err = run(["compile", src, "-o", tmp_path / "out.json", "--plot", tmp_path / "o.png"],
                         capsys)
    line = assert_refused(code, out, err, src, tmp_path, before=before)
    expected = {"empty.yaml": "empty", "nan.yaml": "finite", "duplicate.yaml": "same",
                "frame.yaml": "frame", "jump.yaml": "km", "truncated.plan": "JSON",
                "frame.waypoints": "77"}[name]
    assert expected.lower() in line.lower(), line


def test_export_csv_matches_plan(missions_dir, tmp_path, capsys):
    from test_plan_factory import make_plan
    plan_path = save_plan(make_plan(), tmp_path / "p.json")
    code, out, err = run(["export", plan_path, "--csv", tmp_path / "p.csv", "--rate", "7.5"], capsys)
    assert code == 0 and err == "" and "p.csv" in out
    with open(tmp_path / "p.csv", newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "yaw"]
    data = np.array(rows[1:], dtype=float)
    plan = load_plan(plan_path)
    # every value is written with 6 decimals (no 0.10000000000000001, no -0.000000)
    numbers = [field for row in rows[1:] for field in row]
    assert all(re.fullmatch(r"-?\d+\.\d{6}", f) for f in numbers)
    assert "-0.000000" not in numbers
    t = plan.sample(7.5).time_s                  # the exact sample times
    assert data[0, 0] == 0.0 and data[-1, 0] == pytest.approx(plan.duration_s, abs=5e-7)
    half_unit = 5e-7 + 1e-12
    np.testing.assert_allclose(data[:, 0], t, rtol=0, atol=half_unit)
    np.testing.assert_allclose(data[:, 1:4], plan.evaluate(t), rtol=0, atol=half_unit)
    np.testing.assert_allclose(data[:, 7:10], plan.evaluate(t, 2), rtol=0, atol=half_unit)
    np.testing.assert_allclose(data[:, 10], plan.yaw_at(t)[0], rtol=0, atol=half_unit)
    assert data.shape[0] == math.floor(plan.duration_s * 7.5) + 2
    code, *_ = run(["export", plan_path, "--csv", tmp_path / "d.csv"], capsys)
    assert code == 0
    assert len((tmp_path / "d.csv").read_text().splitlines()) == 49 * 50 + 2


def test_export_bad_input(tmp_path, capsys):
    from test_plan_factory import make_plan
    good = save_plan(make_plan(), tmp_path / "good.json").read_text()
    cut = tmp_path / "cut.json"
    cut.write_text(good[: len(good) // 2])
    code, out, err = run(["export", cut, "--csv", tmp_path / "x.csv"], capsys)
    assert "truncated" in assert_refused(code, out, err, cut, tmp_path, before=["cut.json", "good.json"])
    code, out, err = run(["export", tmp_path / "good.json", "--csv", tmp_path / "x.csv", "--rate", "0"],
                         capsys)
    assert code == 2 and err.startswith("mavplan: error: --rate: ") and not (tmp_path / "x.csv").exists()
    code, out, err = run(["export", tmp_path / "good.json", "--csv", tmp_path / "no" / "x.csv"], capsys)
    assert code == 2 and "does not exist" in err and len(err.splitlines()) == 1


def test_help_is_complete(capsys):
    for argv, words in ((["--help"], ["compile", "export"]),
                        (["compile", "--help"], ["MISSION", "-o PLAN", "--plot", "exit status 2"]),
                        (["export", "--help"], ["--csv", "--rate", "t,x,y,z,vx,vy,vz,ax,ay,az,yaw"])):
        with pytest.raises(SystemExit) as info:
            main(argv)
        assert info.value.code == 0
        out = " ".join(capsys.readouterr().out.split())
        for word in words:
            assert word in out, (argv, word)


def test_subprocess_end_to_end(missions_dir, tmp_path):
    mission = missions_dir / "campus_loop.waypoints"
    out = tmp_path / "c.json"
    done = subprocess.run([sys.executable, "-m", "mavplan", "compile", str(mission), "-o", str(out)],
                          capture_output=True, text=True, timeout=60, cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert "duration" in done.stdout and load_plan(out).duration_s > 0


def test_compile_output_problems_are_refused_before_anything_is_written(missions_dir, tmp_path, capsys):
    mission = tmp_path / "m.waypoints"
    mission.write_bytes((missions_dir / "campus_loop.waypoints").read_bytes())
    before = ["m.waypoints"]
    for argv, words in (([mission, "-o", mission], "overwrite the input"),
                        ([mission, "-o", tmp_path / "no" / "p.json"], "does not exist"),
                        ([mission, "-o", tmp_path / "p.json", "--plot", tmp_path / "no" / "p.png"],
                         "does not exist"),
                        ([mission, "-o", tmp_path], "is a directory")):
        code, out, err = run(["compile", *argv], capsys)
        assert code == 2 and words in err and len(err.splitlines()) == 1 and out == ""
        assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert mission.read_bytes() == (missions_dir / "campus_loop.waypoints").read_bytes()

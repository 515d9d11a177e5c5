"""`mavplan compile` and `export` as a new user meets them: --json with the text report's
figures, --home for a file without one, the plot's labels and legends, CSV precision and
suffix, and items named by the numbers QGC shows."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mavplan.cli.main import main
from mavplan.compiler import compile_mission
from mavplan.mission import load_mission, write_qgc_plan
from mavplan.mission.qgc_plan import FLATTENED_COMPLEX_TYPES
from mavplan.mission.wpl import read_wpl_items
from mavplan.report.plan_plot import plan_figure, waypoint_labels


def run(argv, capsys):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# -- item 8: --json ------------------------------------------------------------------------

def test_compile_json_carries_the_text_reports_figures_and_the_certificate(
        missions_dir: Path, tmp_path: Path, capsys) -> None:
    mission = missions_dir / "campus_survey.plan"      # fences, corridors, a survey
    code, text, _ = run(["compile", mission, "-o", tmp_path / "t.json"], capsys)
    assert code == 0
    code, out, err = run(["compile", mission, "-o", tmp_path / "j.json", "--json"], capsys)
    assert code == 0 and err == f"wrote {tmp_path / 'j.json'}\n"
    data = json.loads(out)                             # stdout is only the JSON
    assert data["plan_file"] == str(tmp_path / "j.json") and data["certified"] is True
    assert f"duration  {data['duration_s']:.2f} s" in text
    assert f"distance  {data['distance_m']:.1f} m" in text
    assert f"energy    {data['energy_m2_s3']:.4g} m²/s³" in text
    assert f"segments  {data['segments']} ({data['waypoints']} waypoints" in text
    assert len(data["peaks"]) == 5
    for peak in data["peaks"].values():
        assert (f"{peak['label']:<30}{peak['value']:>9.3f}{peak['limit']:>9.3f}"
                f"{peak['margin']:>9.3f}") in text
    fences = data["certificate"]["fences"]
    assert len(fences) == 2
    for fence in fences:
        assert f"{fence['clearance_m']:>9.2f}m{fence['required_m']:>7.2f}m  {fence['leg_name']}" \
            in text
    worst = data["worst_horizontal"]
    assert (f"worst horizontal {worst['horizontal_m']:8.2f} m of "
            f"{worst['allowed_horizontal_m']:g} m ({worst['leg_name']})") in text
    assert f"{data['certificate']['legs_checked']} legs, each within its corridor" in text
    assert f"items kept but not flown: {len(data['not_flown'])}" in text
    for item in data["not_flown"]:
        assert f"  item {item['item']}: {item['reason']}" in text
    # the same numbers as the plan file's own certificate
    plan_file = json.loads((tmp_path / "j.json").read_text())
    assert plan_file["certificate"] == data["certificate"]


# -- item 11: --home -----------------------------------------------------------------------

NO_HOME_WPL = """QGC WPL 110
0\t1\t5\t22\t0\t0\t0\t0\t47.3978101\t8.5455380\t15\t1
1\t0\t5\t16\t0\t0\t0\t0\t47.3977992\t8.5454669\t15\t1
2\t0\t5\t16\t0\t0\t0\t0\t47.3977883\t8.5453958\t15\t1
3\t0\t5\t20\t0\t0\t0\t0\t47.3977774\t8.5453247\t0\t1
"""   # MAVSDK's mission_planner_sample: row 0 is the take-off, AMSL altitudes, no home


def test_a_file_without_a_home_compiles_with_home(tmp_path: Path, capsys) -> None:
    mission = tmp_path / "sample.txt"
    mission.write_text(NO_HOME_WPL)
    code, _, err = run(["compile", mission, "-o", tmp_path / "p.json"], capsys)
    assert code == 2 and "gives no home altitude" in err and "--home LAT,LON,ALT" in err
    code, out, _ = run(["compile", mission, "-o", tmp_path / "p.json", "--home",
                        "47.39780,8.54555,5", "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    plan = json.loads((tmp_path / "p.json").read_text())
    assert plan["home"] == {"lat_deg": 47.3978, "lon_deg": 8.54555, "alt_m": 5.0}
    assert data["end_action"] == "rtl" and data["peaks"]["vertical_speed_m_s"]["value"] < 1e-9
    assert plan["waypoints"][0]["position_ned_m"][2] == pytest.approx(-10.0)  # 15 m AMSL - 5 m


def test_home_never_replaces_a_files_own(missions_dir: Path, tmp_path: Path, capsys) -> None:
    for name, words in (("campus_loop.waypoints", "the file has a home (row 0: 47.3977"),
                        ("campus_survey.plan", "the file has a home (47.3977"),
                        ("paper_three_sections.yaml", "a YAML mission gives its home")):
        code, out, err = run(["compile", missions_dir / name, "-o", tmp_path / "p.json",
                              "--home", "47,8,400"], capsys)
        assert code == 2 and out == "" and words in err and ": --home: " in err, err
        assert not (tmp_path / "p.json").exists()


# -- item 9: plot, CSV, item numbers --------------------------------------------------------

def _plan(tmp_path: Path, waypoints: str):
    path = tmp_path / "m.yaml"
    path.write_text("name: m\nhome: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}\n"
                    f"waypoints:\n{waypoints}")
    return compile_mission(load_mission(path))


def test_plot_labels_use_mission_numbers_and_share_a_place(tmp_path: Path) -> None:
    back_home = _plan(tmp_path, "  - {north_m: 0, east_m: 0, alt_m: 10}\n"
                                "  - {north_m: 60, east_m: 0, alt_m: 10}\n"
                                "  - {north_m: 0, east_m: 0, alt_m: 20}\n")
    labels = {text: (e, n) for e, n, text in waypoint_labels(back_home)}
    assert set(labels) == {"0, 2", "1"}                 # one label over home, not two on top
    assert labels["1"] == pytest.approx((0.0, 60.0))
    synthesised = _plan(tmp_path, "  - {north_m: 40, east_m: 0, alt_m: 10}\n"
                                  "  - {north_m: 0, east_m: 30, alt_m: 15}\n")
    assert sorted(t for _, _, t in waypoint_labels(synthesised)) == ["0", "1", "take-off"]
    figure = plan_figure(back_home)
    top = figure.axes[0]
    assert sorted(a.get_text() for a in top.texts) == ["0, 2", "1"]
    legends = [t.get_text() for ax in figure.axes[2:] for t in ax.get_legend().get_texts()]
    for limit in ("horizontal limit", "vertical limit", "tilt limit"):
        assert limit in legends, legends


def test_the_plot_numbers_qgc_items_as_qgc_shows_them(missions_dir: Path) -> None:
    plan = compile_mission(load_mission(missions_dir / "campus_survey.plan"))
    texts = [t for _, _, t in waypoint_labels(plan)]
    numbers = sorted(int(n) for t in texts for n in t.split(", "))
    assert numbers[0] == 1                      # QGC's first item, not 0
    assert set(numbers) <= {i.seq for i in plan.items}


def test_export_refuses_another_format_and_writes_six_decimals(
        missions_dir: Path, tmp_path: Path, capsys) -> None:
    assert main(["compile", str(missions_dir / "campus_loop.waypoints"), "-o",
                 str(tmp_path / "p.json"), "-q"]) == 0
    code, out, err = run(["export", tmp_path / "p.json", "--csv", tmp_path / "x.kml"], capsys)
    assert code == 2 and out == "" and not (tmp_path / "x.kml").exists()
    assert err == (f"mavplan: error: {tmp_path / 'x.kml'}: --csv: the file name must end in "
                   ".csv: what is written is CSV\n")
    code, out, _ = run(["export", tmp_path / "p.json", "--csv", tmp_path / "x.CSV", "--rate",
                        "10"], capsys)
    assert code == 0
    rows = (tmp_path / "x.CSV").read_text().splitlines()
    assert rows[2].startswith("0.100000,")                      # not 0.10000000000000001
    assert max(len(row) for row in rows) < 11 * 16


def test_errors_name_the_item_qgc_shows_in_plan_and_wpl_alike(missions_dir: Path,
                                                             tmp_path: Path) -> None:
    home_row, items = read_wpl_items(missions_dir / "campus_loop.waypoints")
    assert [i.seq for i in items] == list(range(1, 10))       # QGC: home 0, items from 1
    bad = [i if i.seq != 5 else type(i)(**{**vars(i), "frame": 10}) for i in items]
    wpl = tmp_path / "bad.waypoints"
    wpl.write_text("QGC WPL 110\n" + "\n".join(
        "\t".join(str(v) for v in (i.seq, i.current, i.frame, i.command, i.param1, i.param2,
                                   i.param3, i.param4, i.x, i.y, i.z, i.autocontinue))
        for i in [home_row, *bad]) + "\n")
    plan = write_qgc_plan(tmp_path / "bad.plan", load_mission(missions_dir /
                                                              "campus_loop.waypoints").home, bad)
    for path in (wpl, plan):
        with pytest.raises(Exception) as caught:
            load_mission(path)
        assert f"{path}: item 5: GLOBAL_TERRAIN_ALT (10)" in str(caught.value)


# -- item 12: the ComplexItems the reader flattens are the ones it names ----------------------

def test_the_complex_item_refusal_names_exactly_the_flattened_types(tmp_path: Path) -> None:
    doc = json.loads((Path(__file__).resolve().parents[2] / "missions" /
                      "campus_survey.plan").read_text())
    (survey,) = [i for i in doc["mission"]["items"] if i.get("type") == "ComplexItem"]
    for kind in FLATTENED_COMPLEX_TYPES:                          # each one compiles
        survey["complexItemType"] = kind
        path = tmp_path / f"{kind}.plan"
        path.write_text(json.dumps(doc))
        assert compile_mission(load_mission(path)).duration_s > 0
    assert set(FLATTENED_COMPLEX_TYPES) == {"survey", "CorridorScan"}
    survey["complexItemType"] = "StructureScan"
    path = tmp_path / "structure.plan"
    path.write_text(json.dumps(doc))
    with pytest.raises(Exception) as caught:
        load_mission(path)
    assert f"(supported: {', '.join(FLATTENED_COMPLEX_TYPES)})" in str(caught.value)

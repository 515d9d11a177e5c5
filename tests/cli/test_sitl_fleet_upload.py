"""`mavplan upload/download --target-system` against `sitl --vehicles 3`: one endpoint, three
vehicles, and the mission goes to the one named and to no other."""

from __future__ import annotations

from pathlib import Path

from mavplan.cli.main import main
from mavplan.demo import start_sitl
from mavplan.mission.geodesy import point_to_ned
from mavplan.mission.model import GeodeticPoint

SPEED = 5.0


def _items(path: Path) -> list[list[str]]:
    """The QGC WPL 110 lines after the header, as fields (line 0 is home)."""
    lines = path.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    return [line.split("\t") for line in lines[1:] if line.strip()]


def test_upload_to_vehicle_3_reads_back_from_3_while_1_and_2_stay_empty(tmp_path, missions_dir) -> None:
    mission = missions_dir / "campus_loop.waypoints"
    sent = _items(mission)
    with start_sitl(speed=SPEED, vehicles=3) as sitl:
        assert main(["upload", str(mission), "--connect", sitl.url, "--target-system", "3",
                     "--type", "mission", "-q"]) == 0
        for sysid in (1, 2, 3):
            assert main(["download", str(tmp_path / f"v{sysid}.waypoints"), "--connect", sitl.url,
                         "--target-system", str(sysid), "-q"]) == 0
    got = {sysid: _items(tmp_path / f"v{sysid}.waypoints") for sysid in (1, 2, 3)}
    assert len(got[3]) == len(sent) and len(sent) > 5
    assert [row[3] for row in got[3][1:]] == [row[3] for row in sent[1:]]          # commands
    for row_got, row_sent in zip(got[3][1:], sent[1:]):
        for column in (8, 9, 10):                                                   # lat, lon, alt
            assert abs(float(row_got[column]) - float(row_sent[column])) < 1e-6
    assert len(got[1]) == 1 and len(got[2]) == 1     # their home line only: no mission items
    homes = [GeodeticPoint(*(float(got[sysid][0][c]) for c in (8, 9, 10))) for sysid in (1, 2, 3)]
    for index, home in enumerate(homes):              # each vehicle's own home, 5 m apart eastwards
        offset = point_to_ned(home, homes[0])
        assert abs(offset.north_m) < 0.02 and abs(offset.east_m - 5.0 * index) < 0.02
        assert abs(offset.down_m) < 0.02


def test_mavplan_sitl_passes_the_fleet_options_and_refuses_their_ranges(capsys) -> None:
    assert main(["sitl", "--vehicles", "65"]) == 2
    err = capsys.readouterr().err
    assert err == "mavplan: error: --vehicles: must be a whole number within 1..64, not '65' " \
                  "(see mavplan sitl --help)\n"
    assert main(["sitl", "--vehicles", "2", "--spacing", "0"]) == 2
    assert "--spacing: must be a finite number of metres above 0" in capsys.readouterr().err

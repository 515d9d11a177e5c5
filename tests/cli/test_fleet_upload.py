"""`mavplan upload FLEET.mavplan.json`: each vehicle's mission to that vehicle, over one
connection to `sitl --vehicles 2`."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from mavplan.cli.main import main
from mavplan.demo import start_sitl

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fly"))
from test_fly_fleet import HOME, SPACING_M, compiled_fleet  # noqa: E402


def _waypoint_altitudes(path: Path) -> list[float]:
    rows = [line.split("\t") for line in path.read_text().splitlines()[1:] if line.strip()]
    return [float(row[10]) for row in rows[1:]]   # row 0 is home


@pytest.mark.parametrize("source", ["fleet.mavplan.json", "fleet.yaml"])
def test_a_fleet_file_uploads_each_vehicle_its_own_mission(tmp_path: Path, capsys,
                                                            source: str) -> None:
    compiled_fleet(tmp_path, 2)   # vehicle i flies at 5 + i m
    fleet_path = tmp_path / source
    with start_sitl(speed=5.0, home=HOME, vehicles=2, spacing_m=SPACING_M) as sitl:
        assert main(["upload", str(fleet_path), "--connect", sitl.url, "--type", "mission"]) == 0
        out = capsys.readouterr().out
        for system_id in (1, 2):
            assert main(["download", str(tmp_path / f"v{system_id}.waypoints"), "--connect",
                         sitl.url, "--target-system", str(system_id), "-q"]) == 0
    for system_id in (1, 2):
        assert f"vehicle {system_id}: uploaded {tmp_path / f'v{system_id}.yaml'} (2 mission" in out
    first, second = (_waypoint_altitudes(tmp_path / f"v{i}.waypoints") for i in (1, 2))
    assert first and set(first) == {5.0}
    assert second and set(second) == {6.0}

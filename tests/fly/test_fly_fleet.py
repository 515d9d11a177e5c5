"""`mavplan fly FLEET.mavplan.json` against `sitl --vehicles N`: every vehicle over one
connection, one common start moment, one tlog, a summary per vehicle; and the
hold-the-others rule when one vehicle fails."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mavplan.cli.main import main
from mavplan.demo import start_sitl
from mavplan.fleet.fleet_file import load_fleet_plan
from mavplan.link.connection import Connection
from mavplan.link.fleet_flight import fly_fleet
from mavplan.link.fly import FlyOptions
from mavplan.mission.geodesy import ned_to_geodetic
from mavplan.mission.model import GeodeticPoint
from mavplan.tlog import Tlog
from sitl.vehicle.server import FLEET_BOOT_STAGGER_S

HOME = GeodeticPoint(47.397742, 8.545594, 488.0)
SPACING_M = 5.0
# Three vehicles in one simulator at 3x is 9x the physics of one real-time vehicle: within
# what a loaded 2-core CI machine serves without the simulator slipping behind its pace.
SPEED = 3.0


def mission(index: int, north_m: float = 12.0) -> str:
    lat, lon, _ = ned_to_geodetic(0.0, index * SPACING_M, 0.0, HOME)
    return f"""name: v{index + 1}
home: {{lat_deg: {lat!r}, lon_deg: {lon!r}, alt_m: {HOME.alt_m!r}}}
frame: local
waypoints:
  - {{north_m: 0, east_m: 0, alt_m: {5 + index}}}
  - {{north_m: {north_m}, east_m: 0, alt_m: {5 + index}}}
limits: {{horizontal_speed_m_s: 4.0, vertical_speed_m_s: 2.0,
         horizontal_acceleration_m_s2: 2.5, vertical_acceleration_m_s2: 2.0}}
end: hold
"""


def compiled_fleet(folder: Path, count: int, separation_m: float = 3.0) -> Path:
    lines = ["fleet:", f"  separation_m: {separation_m}", "  vehicles:"]
    for index in range(count):
        (folder / f"v{index + 1}.yaml").write_text(mission(index))
        lines.append(f"    - {{system_id: {index + 1}, mission: v{index + 1}.yaml}}")
    (folder / "fleet.yaml").write_text("\n".join(lines) + "\n")
    out = folder / "fleet.mavplan.json"
    assert main(["compile", str(folder / "fleet.yaml"), "-o", str(out), "-q"]) == 0
    return out


def setpoint_targets(tlog: Path) -> set[int]:
    log = Tlog.open(tlog)
    targets = log.select("SET_POSITION_TARGET_LOCAL_NED")
    return set(np.unique(targets["target_system"]).tolist())


def test_three_vehicles_fly_over_one_connection_from_one_moment(tmp_path: Path, capsys) -> None:
    fleet_path = compiled_fleet(tmp_path, 3)
    tlog = tmp_path / "fleet.tlog"
    with start_sitl(speed=SPEED, home=HOME, vehicles=3, spacing_m=SPACING_M) as sitl:
        code = main(["fly", str(fleet_path), "--connect", sitl.url, "--tlog", str(tlog),
                     "--json", "-q"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0, report
    assert report["outcome"] == "completed" and sorted(report["vehicles"]) == ["1", "2", "3"]
    starts = []
    for sysid, summary in sorted(report["vehicles"].items()):
        assert summary["outcome"] == "completed", summary["message"]
        assert summary["tlog_path"] == str(tlog)
        print(f"vehicle RMS {summary['rms_tracking_error_m']:.3f} m, max "
              f"{summary['max_tracking_error_m']:.3f} m")
        assert summary["rms_tracking_error_m"] < 0.15   # 3x, three vehicles in one simulator
        # Back on the simulation's clock: vehicle k booted k × FLEET_BOOT_STAGGER_S earlier.
        starts.append(summary["plan_start_vehicle_s"]
                      - (int(sysid) - 1) * FLEET_BOOT_STAGGER_S)
    # Each vehicle's clock reads differently, and all start at one moment (no delays).
    assert max(starts) - min(starts) < 0.05
    assert setpoint_targets(tlog) == {1, 2, 3}    # one tlog holds every vehicle's stream


def test_when_one_vehicle_fails_the_others_hold(tmp_path: Path) -> None:
    """Vehicle 2's ground-station side fails mid-plan (its event hook raises when it starts
    streaming): it ends as a failed flight, vehicles 1 and 3 stop streaming and hold."""
    fleet = load_fleet_plan(compiled_fleet(tmp_path, 3))

    def events(text: str) -> None:
        if text.startswith("vehicle 2: switching"):
            raise RuntimeError("injected fault")
    with start_sitl(speed=SPEED, home=HOME, vehicles=3, spacing_m=SPACING_M) as sitl, \
            Connection(sitl.url) as connection:
        summary = fly_fleet(connection, fleet, FlyOptions(), events=events)
        modes = {system_id: connection.vehicles[system_id].autopilot.current_mode().value
                 for system_id in (1, 3)}
    flights = summary.flights
    assert not summary.completed
    assert flights[2].outcome == "aborted" and "injected fault" in flights[2].message
    for system_id in (1, 3):
        assert flights[system_id].outcome == "held", flights[system_id].message
        assert "vehicle 2 aborted" in flights[system_id].message
        assert "commanded to hold" in flights[system_id].message
    assert modes == {1: "hold", 3: "hold"}

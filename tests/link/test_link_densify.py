"""Densified waypoints follow the compiled trajectory within the tolerance."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from link_scripted_vehicle import ScriptedVehicle

from mavplan.cli.main import main
from mavplan.densify import chord_error_m, densified_mission_items, densify
from mavplan.mission.geodesy import geodetic_to_ned


@pytest.fixture(scope="module")
def plan(missions_dir: Path):
    from mavplan.compiler import compile_mission
    from mavplan.mission import load_mission
    return compile_mission(load_mission(missions_dir / "campus_loop.waypoints"))


@pytest.mark.parametrize("tolerance_m", [0.1, 0.5, 2.0])
def test_every_chord_stays_within_tolerance(plan, tolerance_m: float) -> None:
    times, points = densify(plan.trajectory, tolerance_m)
    assert np.all(np.diff(times) > 0)
    assert set(np.round(plan.trajectory.breakpoints_s, 9)) <= set(np.round(times, 9))
    np.testing.assert_allclose(points, plan.trajectory.evaluate(times), atol=1e-12)
    # Check far more densely than the subdivision samples: 200 points per chord.
    worst = max(chord_error_m(plan.trajectory, a, b, samples=200)
                for a, b in zip(times[:-1], times[1:]))
    assert worst <= tolerance_m * 1.05


def test_tighter_tolerance_needs_more_waypoints(plan) -> None:
    counts = [len(densify(plan.trajectory, tol)[0]) for tol in (2.0, 0.5, 0.1)]
    assert counts[0] < counts[1] < counts[2]


def test_mission_items_map_back_onto_the_trajectory(plan) -> None:
    items = densified_mission_items(plan, 0.5)
    assert items[0].command == 22 and items[0].current == 1
    waypoints = [i for i in items if i.command == 16]
    times, points = densify(plan.trajectory, 0.5)
    assert len(waypoints) == len(times) - 1
    north, east, down = geodetic_to_ned(np.array([w.x for w in waypoints]),
                                        np.array([w.y for w in waypoints]),
                                        plan.home.alt_m + np.array([w.z for w in waypoints]),
                                        plan.home)
    np.testing.assert_allclose(np.column_stack([north, east, down]), points[1:], atol=0.01)
    speeds = [i.param2 for i in items if i.command == 178]
    assert speeds and max(speeds) <= plan.limits.horizontal_speed_m_s + plan.limits.vertical_speed_m_s
    assert [i.seq for i in items] == list(range(len(items)))


def test_upload_densify_via_cli(missions_dir: Path, capsys) -> None:
    with ScriptedVehicle() as vehicle:
        status = main(["upload", str(missions_dir / "campus_loop.waypoints"), "--densify",
                       "--tolerance", "1.0", "--type", "mission", "--connect", vehicle.url])
        assert status == 0
        stored = vehicle.missions[0]
        assert stored[0].command == 22 and sum(m.command == 16 for m in stored) > 5
    assert "(verified)" in capsys.readouterr().out


def test_upload_a_compiled_plan_file_sends_its_items(plan, tmp_path: Path) -> None:
    from mavplan.link.mission_wire import WireItem, decode_item
    from mavplan.plan import save_plan
    path = save_plan(plan, tmp_path / "loop.mavplan.json")
    with ScriptedVehicle() as vehicle:
        assert main(["upload", str(path), "--connect", vehicle.url]) == 0
        assert [WireItem.of(decode_item(m)) for m in vehicle.missions[0]] == \
            [WireItem.of(i) for i in plan.items]

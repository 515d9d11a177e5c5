"""The example missions in missions/: load, stay near home, and compile with their limits."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from mavplan.mission import load_mission
from mavplan.mission.model import EndAction, GRAVITY_M_S2

EXAMPLES = {"paper_three_sections.yaml": (10, EndAction.LAND),
            "campus_survey.plan": (13, EndAction.RTL),
            "campus_loop.waypoints": (7, EndAction.RTL)}


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_example_loads_near_home(missions_dir: Path, name: str) -> None:
    mission = load_mission(missions_dir / name)
    count, end = EXAMPLES[name]
    assert len(mission.waypoints) == count and mission.end_action is end
    reach = max(math.hypot(w.position.north_m, w.position.east_m) for w in mission.waypoints)
    assert 100.0 < reach < 400.0  # campus scale
    assert all(-60.0 <= w.position.down_m <= -5.0 for w in mission.waypoints)


def test_paper_mission_limits_and_sections(missions_dir: Path) -> None:
    mission = load_mission(missions_dir / "paper_three_sections.yaml")
    limits = mission.limits
    assert limits.tilt_max_deg == 30.0
    assert 4.0 <= limits.horizontal_acceleration_m_s2 <= GRAVITY_M_S2 * math.tan(
        math.radians(30.0))
    first, last = mission.waypoints[0].position, mission.waypoints[-1].position
    assert (first.north_m, first.east_m) == (last.north_m, last.east_m) == (0.0, 0.0)


def test_survey_plan_fence_and_rally(missions_dir: Path) -> None:
    mission = load_mission(missions_dir / "campus_survey.plan")
    assert [f.command for f in mission.fence] == [5001] * 4 + [5004]
    assert len(mission.rally) == 1 and mission.limits.horizontal_speed_m_s == 6.0


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_example_compiles(missions_dir: Path, name: str) -> None:
    compiler = pytest.importorskip("mavplan.compiler")
    mission = load_mission(missions_dir / name)
    plan = compiler.compile_mission(mission)
    # Every mission waypoint is a plan waypoint; knots the compiler inserted come between.
    index = plan.corridors.waypoint_index
    assert index.size == len(mission.waypoints)
    assert np.array_equal(plan.waypoints_ned_m[index],
                          [w.position.as_tuple() for w in mission.waypoints])
    assert plan.certificate.ok
    assert plan.trajectory.duration_s > 10.0


def test_example_wpl_loads_in_pymavlink(missions_dir: Path) -> None:
    from pymavlink import mavwp

    loader = mavwp.MAVWPLoader()
    assert loader.load(str(missions_dir / "campus_loop.waypoints")) == 10
    assert [loader.wp(i).command for i in range(10)] == [16, 22, 178, 16, 16, 16, 16, 16,
                                                         19, 20]

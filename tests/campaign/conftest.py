"""A short plan for the campaign tests: three waypoints, 20 m legs, ending in hold."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

SHORT_MISSION = """\
name: campaign-short
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
frame: local
waypoints:
  - {north_m: 0, east_m: 0, alt_m: 8}
  - {north_m: 20, east_m: 0, alt_m: 8}
  - {north_m: 20, east_m: 15, alt_m: 9}
limits: {horizontal_speed_m_s: 6.0, vertical_speed_m_s: 2.0,
         horizontal_acceleration_m_s2: 3.0, vertical_acceleration_m_s2: 2.0}
end: hold
"""


@pytest.fixture(scope="session")
def short_mission(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("campaign") / "short.yaml"
    path.write_text(SHORT_MISSION)
    return path


@pytest.fixture(scope="session")
def short_plan(short_mission: Path) -> Any:
    from mavplan.compiler import compile_mission
    from mavplan.mission import load_mission
    return compile_mission(load_mission(short_mission))

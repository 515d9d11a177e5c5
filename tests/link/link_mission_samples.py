"""Mission items used by the link tests."""

from __future__ import annotations

import math

from mavplan.mission.model import MissionItem

NAV_WAYPOINT, NAV_TAKEOFF, NAV_RTL, DO_CHANGE_SPEED = 16, 22, 20, 178
FENCE_VERTEX_INCLUSION, RALLY_POINT = 5001, 5100


def survey(count: int, lat0: float = 47.397742, lon0: float = 8.545594) -> list[MissionItem]:
    """A take-off, `count - 3` waypoints on a lawn-mower pattern, a speed change, RTL."""
    items = [MissionItem(0, 6, NAV_TAKEOFF, param4=math.nan, x=lat0, y=lon0, z=10.0,
                         current=1)]
    for k in range(count - 3):
        row, col = divmod(k, 8)
        east = col if row % 2 == 0 else 7 - col
        items.append(MissionItem(len(items), 6, NAV_WAYPOINT, param1=0.5 * (k % 3),
                                 param2=2.0, param4=math.nan, x=lat0 + row * 1.1e-4 + k * 1e-7,
                                 y=lon0 + east * 1.3e-4, z=10.0 + 0.25 * k))
    items.append(MissionItem(len(items), 2, DO_CHANGE_SPEED, param1=1, param2=5.5, param3=-1))
    items.append(MissionItem(len(items), 2, NAV_RTL))
    return items


def fence(lat0: float = 47.397742, lon0: float = 8.545594) -> list[MissionItem]:
    corners = [(1, 1), (1, -1), (-1, -1), (-1, 1)]
    return [MissionItem(k, 5, FENCE_VERTEX_INCLUSION, param1=4, x=lat0 + 1e-3 * a,
                        y=lon0 + 1e-3 * b, mission_type=1) for k, (a, b) in enumerate(corners)]


def rally(lat0: float = 47.397742, lon0: float = 8.545594) -> list[MissionItem]:
    return [MissionItem(0, 6, RALLY_POINT, x=lat0 + 5e-4, y=lon0, z=15.0, mission_type=2)]

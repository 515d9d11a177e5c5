"""The shared item semantics (mavplan.mission.build / commands) on hand-made items."""

from __future__ import annotations

import math

import pytest

from mavplan.errors import InputError
from mavplan.mission.build import build_mission
from mavplan.mission.commands import Support, command_name, rule_for, support_table_markdown
from mavplan.mission.geodesy import ned_to_geodetic
from mavplan.mission.model import EndAction, GeodeticPoint, Limits, MissionItem

HOME = GeodeticPoint(47.397742, 8.545594, 488.0)


def at(north: float, east: float) -> tuple[float, float]:
    lat, lon, _ = ned_to_geodetic(north, east, 0.0, HOME)
    return float(lat), float(lon)


def item(seq: int, command: int, north_east=None, z: float = 0.0, frame: int = 3,
         **params: float) -> MissionItem:
    x, y = at(*north_east) if north_east is not None else (0.0, 0.0)
    return MissionItem(seq=seq, frame=frame, command=command, x=x, y=y, z=z, **params)


def build(*items: MissionItem, **options):
    return build_mission("t.plan", HOME, list(items), **options)


def downs(mission) -> list[float]:
    return [round(w.position.down_m, 6) for w in mission.waypoints]


def test_takeoff_then_waypoints_land_at_a_position() -> None:
    m = build(item(0, 22, z=10, param4=90), item(1, 16, (50, 0), 20, param1=3, param2=2,
                                                 param4=45),
              item(2, 21, (80, 10), 0), item(3, 16, (0, 80), 20))
    assert downs(m) == [-10.0, -20.0, -20.0]
    assert m.waypoints[0].yaw_deg == 90.0
    assert (m.waypoints[1].hold_s, m.waypoints[1].acceptance_radius_m,
            m.waypoints[1].yaw_deg) == (3.0, 2.0, 45.0)
    assert m.waypoints[2].position.north_m == pytest.approx(80.0, abs=1e-6)
    assert m.end_action is EndAction.LAND
    assert [n.item.seq for n in m.not_flown] == [3]
    assert "after NAV_LAND (21) (item 2)" in m.not_flown[0].reason


def test_takeoff_position_away_from_home_is_flown_to() -> None:
    m = build(item(0, 22, (30, 40), 15), item(1, 20))
    assert [w.position.as_tuple()[:2] for w in m.waypoints] == [
        (0.0, 0.0), (pytest.approx(30.0, abs=1e-6), pytest.approx(40.0, abs=1e-6))]
    assert m.end_action is EndAction.RTL


def test_no_takeoff_synthesises_one_at_the_first_waypoint_height() -> None:
    m = build(item(0, 16, (40, 0), 25), item(1, 16, (40, 40), 30))
    assert downs(m) == [-25.0, -25.0, -30.0]
    assert m.waypoints[0].source_seq is None


def test_do_change_speed_sets_through_speed_capped_at_limit() -> None:
    m = build(item(0, 22, z=10), item(1, 178, param1=1, param2=5), item(2, 16, (50, 0), 10),
              item(3, 16, (50, 50), 10, param1=2), item(4, 178, param1=0, param2=30),
              item(5, 16, (0, 50), 10), item(6, 178, param1=2, param2=1),
              item(7, 16, (0, 90), 10), item(8, 16, (0, 130), 10),
              limits=Limits(horizontal_speed_m_s=7.0))
    assert [w.speed_m_s for w in m.waypoints] == [None, 5.0, 0.0, 6.3, 6.3, None]
    reasons = {n.item.seq: n.reason for n in m.not_flown}
    assert "30 m/s capped at 6.3 m/s, 90% of the horizontal speed limit 7 m/s" in reasons[4]
    assert "no change" in reasons[6] and 1 not in reasons


def test_delays_and_loiters() -> None:
    m = build(item(0, 22, z=10), item(1, 16, (50, 0), 10), item(2, 93, param1=7),
              item(3, 19, None, 10, param1=4), item(4, 31, (90, 0), 30),
              item(5, 17, (90, 60), 30), item(6, 16, (0, 0), 30))
    assert [w.hold_s for w in m.waypoints] == [0.0, 11.0, 0.0, 0.0]
    assert m.waypoints[2].speed_m_s == 0.0  # LOITER_TO_ALT: a stop at its altitude
    assert m.end_action is EndAction.HOLD  # LOITER_UNLIM never ends
    reasons = {n.item.seq: n.reason for n in m.not_flown}
    assert set(reasons) == {4, 5, 6}
    assert reasons[4].startswith("NAV_LOITER_TO_ALT (31): a stop")


@pytest.mark.parametrize("items, where, fragment", [
    ([item(0, 22, z=10), item(1, 93, param1=-1)], "item 1", "until a time of day"),
    ([item(0, 22, z=10), item(1, 16, (50, 0), 10, param1=math.inf)], "item 1 hold",
     "must be finite, got inf (range [0, 86 400] s)"),
    ([item(0, 22, z=10), item(1, 16, (50, 0), 10, param1=-2)], "item 1 hold",
     "must be within [0, 86 400] s, got -2"),
    ([item(0, 22, z=10), item(1, 16, (50, 0), 10, param1=86_401)], "item 1 hold",
     "must be within [0, 86 400] s, got 86401"),
    ([item(0, 22, z=10), item(1, 16, (50, 0), 10, param1=1e-300)], "item 1 hold",
     "must be 0 or within [0.001, 86 400] s, got 1e-300"),
    ([item(0, 22, z=10), item(1, 93, param1=1e-4)], "item 1 delay",
     "must be 0 or within [0.001, 86 400] s, got 0.0001"),
    ([item(0, 22, z=10), item(1, 16, (50, 0), 10, param4=400)], "item 1",
     "yaw must be within [-360, 360] deg, got 400"),
    ([item(0, 22, z=10), item(1, 16, (50, 0), 10, param2=-1)], "item 1",
     "acceptance radius (param2) must be within (0, 1 000] m"),
    ([item(0, 22, z=10), item(1, 22, z=20)], "item 1", "after the mission has started"),
    ([item(0, 22, z=0.5)], "item 0", "take-off altitude 0.5 m above home"),
    ([item(0, 22, z=10), item(1, 16, (150_000, 0), 10)], "item 1", "150 km from home"),
    ([item(0, 22, z=10), item(1, 16, (50, 0), 20_000)], "item 1", "beyond +-10000 m"),
    ([item(0, 22, z=10), item(1, 16, (50, 0), 10, frame=2)], "item 1", "MISSION (2) is not"),
    ([item(0, 22, z=10), item(1, 84, (50, 0), 10)], "item 1", "VTOL_TAKEOFF (84)"),
    ([item(0, 22, z=10), item(1, 99, (50, 0), 10)], "item 1", "command 99 cannot be flown"),
    ([item(0, 16, (50, 0), 500, frame=0)], "item 0", "AMSL but the file gives no home"),
    ([item(0, 178, param1=1, param2=3)], "mission", "no waypoints to fly"),
])
def test_refusals_name_the_item(items, where, fragment) -> None:
    home_known = not any(i.frame == 0 for i in items)
    with pytest.raises(InputError) as caught:
        build(*items, home_alt_known=home_known)
    assert str(caught.value).startswith(f"t.plan: {where}: ")
    assert fragment in str(caught.value)


def test_yaw_zero_or_nan_means_not_given_and_nan_hold_is_zero() -> None:
    m = build(item(0, 22, z=10), item(1, 16, (50, 0), 10, param1=math.nan, param4=0.0),
              item(2, 16, (50, 50), 10, param4=math.nan), item(3, 16, (0, 50), 10,
                                                              param4=-30.0))
    assert [w.yaw_deg for w in m.waypoints] == [None, None, None, 330.0]
    assert m.waypoints[1].hold_s == 0.0


def test_command_table() -> None:
    assert rule_for(18).support is Support.REFUSE and rule_for(36).support is Support.REFUSE
    assert rule_for(17).support is Support.APPROXIMATE
    assert rule_for(115).support is Support.KEEP and rule_for(2000).support is Support.KEEP
    assert rule_for(116).support is Support.KEEP and command_name(116) == "command 116"
    assert command_name(22) == "NAV_TAKEOFF (22)"
    table = support_table_markdown()
    for name in ("NAV_WAYPOINT (16)", "NAV_LOITER_TURNS (18)", "DO_CHANGE_SPEED (178)",
                 "NAV_SPLINE_WAYPOINT (82)", "DO_JUMP (177)"):
        assert f"| {name} |" in table


def test_waypoint_at_the_takeoff_point_merges_and_items_after_the_end_are_kept() -> None:
    m = build(item(0, 22, z=10), item(1, 16, (0, 0), 10), item(2, 16, (40, 0), 10),
              item(3, 20), item(4, 18, (40, 40), 10), item(5, 16, (0, 40), 10))
    assert [w.source_seq for w in m.waypoints] == [0, 2]
    reasons = {n.item.seq: n.reason for n in m.not_flown}
    assert "merged" in reasons[1]
    assert reasons[4].startswith("NAV_LOITER_TURNS (18): after NAV_RETURN_TO_LAUNCH (20)")
    assert 5 in reasons and m.end_action is EndAction.RTL

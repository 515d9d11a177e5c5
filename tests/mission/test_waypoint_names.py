"""How errors and reports name waypoints: by the file's item numbers, as QGC shows them."""

from __future__ import annotations

from mavplan.mission.model import PositionNed, Waypoint, waypoint_names


def _at(seq: int | None) -> Waypoint:
    return Waypoint(PositionNed(0.0, 0.0, 0.0), source_seq=seq)


def test_the_points_one_item_gives_are_told_apart() -> None:
    # A take-off (item 1) gives its ground point and its climb; the loader adds a return leg.
    names = waypoint_names([_at(1), _at(1), _at(2), _at(3), _at(3), _at(3), _at(None)])
    assert names == ["item 1", "item 1 (point 2)", "item 2", "item 3", "item 3 (point 2)",
                     "item 3 (point 3)", "waypoint 6"]
    assert len(set(names)) == len(names)

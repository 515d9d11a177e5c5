"""FENCE mission items -> `Airspace` in the mission's local frame; corridor overrides.

The readers turn a file's fence into FENCE items for upload (mission type 1, as MAVSDK
does: each polygon vertex a NAV_FENCE_POLYGON_VERTEX_INCLUSION/EXCLUSION item with
param1 = the polygon's vertex count, each circle a NAV_FENCE_CIRCLE_INCLUSION/EXCLUSION
with param1 = radius m). `airspace_from_fence` reads the shapes back from exactly those
items, so what is uploaded and what the plan is checked against cannot differ. Vertices
and centres are projected like waypoints (`geodesy.geodetic_to_ned` at the home altitude)
and must lie within `MAX_DISTANCE_FROM_HOME_M` of home, where that projection holds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from mavplan.errors import InputError
from mavplan.mission import commands as C
from mavplan.mission.airspace import (DEFAULT_FENCE_MARGIN_M, Airspace, FenceCircle,
                                      FencePolygon, check_corridor, validate_airspace)
from mavplan.mission.build import MAX_DISTANCE_FROM_HOME_M
from mavplan.mission.geodesy import geodetic_to_ned, ground_distance_m
from mavplan.mission.model import GeodeticPoint, Mission, MissionItem

POLYGON_COMMANDS = {C.NAV_FENCE_POLYGON_VERTEX_INCLUSION: True,
                    C.NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False}  # command -> inclusion
CIRCLE_COMMANDS = {C.NAV_FENCE_CIRCLE_INCLUSION: True, C.NAV_FENCE_CIRCLE_EXCLUSION: False}


def fence_shapes(source: str | Path | None, fence: Sequence[MissionItem]
                 ) -> tuple[list[tuple[bool, list[MissionItem]]], list[tuple[bool, MissionItem]]]:
    """Group FENCE items into polygons [(inclusion, vertex items)] and circles
    [(inclusion, item)], in order. Raises InputError for items that are not shapes or a
    polygon whose items disagree with its vertex count."""
    polygons: list[tuple[bool, list[MissionItem]]] = []
    circles: list[tuple[bool, MissionItem]] = []
    index = 0
    while index < len(fence):
        item = fence[index]
        if item.command in CIRCLE_COMMANDS:
            circles.append((CIRCLE_COMMANDS[item.command], item))
            index += 1
            continue
        if item.command not in POLYGON_COMMANDS:
            raise InputError(source, f"command {item.command} is not a fence shape",
                             item=f"fence item {item.seq}")
        count = int(item.param1) if item.param1 >= 1 else 1
        vertices = list(fence[index:index + count])
        if len(vertices) != count or any(v.command != item.command or v.param1 != item.param1
                                         for v in vertices):
            raise InputError(source, f"polygon of {count} vertices is not {count} consecutive "
                             "vertex items", item=f"fence item {item.seq}")
        polygons.append((POLYGON_COMMANDS[item.command], vertices))
        index += count
    return polygons, circles


def airspace_from_fence(source: str | Path | None, fence: Sequence[MissionItem],
                        home: GeodeticPoint, *, label_prefix: str = "geoFence",
                        polygon_labels: Sequence[str] | None = None,
                        circle_labels: Sequence[str] | None = None,
                        max_alt_m: float | None = None,
                        margin_m: float = DEFAULT_FENCE_MARGIN_M,
                        max_alt_item: str = "fence max_alt_m",
                        margin_item: str = "fence margin_m") -> Airspace:
    """The validated Airspace of `fence` (FENCE items) around `home`.

    Shapes are labelled `polygon_labels[i]` / `circle_labels[i]`, by default
    "{label_prefix} polygon {i}" / "{label_prefix} circle {i}" (the .plan reader's names).
    Raises InputError naming the file and the shape (see `airspace.validate_airspace`).
    """
    polygon_groups, circle_items = fence_shapes(source, fence)
    polygon_labels = polygon_labels or [f"{label_prefix} polygon {i}"
                                        for i in range(len(polygon_groups))]
    circle_labels = circle_labels or [f"{label_prefix} circle {i}"
                                      for i in range(len(circle_items))]
    polygons = []
    for (inclusion, vertices), label in zip(polygon_groups, polygon_labels, strict=True):
        north_east = _local(source, [(v.x, v.y) for v in vertices], home, label, "vertex")
        polygons.append(FencePolygon(tuple(north_east), inclusion, label))
    circles = []
    for (inclusion, item), label in zip(circle_items, circle_labels, strict=True):
        (center,) = _local(source, [(item.x, item.y)], home, label, "centre")
        circles.append(FenceCircle(center, float(item.param1), inclusion, label))
    airspace = Airspace(tuple(circles), tuple(polygons), max_alt_m=max_alt_m,
                        margin_m=margin_m)
    validate_airspace(source, airspace, max_alt_item=max_alt_item, margin_item=margin_item)
    return airspace


def _local(source: str | Path | None, lat_lon: list[tuple[float, float]],
           home: GeodeticPoint, label: str, what: str) -> list[tuple[float, float]]:
    """(lat°, lon°) points -> local (north, east) m, each within range of home."""
    for index, (lat, lon) in enumerate(lat_lon):
        distance = ground_distance_m(lat, lon, home)
        if distance > MAX_DISTANCE_FROM_HOME_M:
            which = f"{what} {index}" if what == "vertex" else what
            raise InputError(source, f"{which} is {distance / 1000:.0f} km from home (limit "
                             f"{MAX_DISTANCE_FROM_HOME_M / 1000:.0f} km)", item=label)
    lat, lon = np.asarray(lat_lon, dtype=float).reshape(-1, 2).T
    north, east, _ = geodetic_to_ned(lat, lon, np.full_like(lat, home.alt_m), home)
    return [(float(n), float(e)) for n, e in zip(north, east)]


def with_corridors(mission: Mission, corridor_m: float | None = None,
                   corridor_vertical_m: float | None = None, *,
                   names: tuple[str, str] = ("corridor_m", "corridor_vertical_m")) -> Mission:
    """`mission` with its mission-wide corridor half-width / half-height replaced (None:
    keep). Waypoints' own corridors stay. `names` say where the values came from in
    error messages (e.g. the command-line options)."""
    changes = {}
    if corridor_m is not None:
        changes["corridor_m"] = check_corridor(None, corridor_m, names[0])
    if corridor_vertical_m is not None:
        changes["corridor_vertical_m"] = check_corridor(None, corridor_vertical_m, names[1])
    return replace(mission, **changes) if changes else mission

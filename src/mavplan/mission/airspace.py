"""The airspace a mission allows: geofences, a ceiling, and the corridor defaults.

Frame: the mission's local NED about home (`mavplan.mission.geodesy`, the same projection
as the waypoints); home is the origin. Everything here is plain numbers in metres:
turning file contents (latitude/longitude, FENCE mission items) into these shapes is
`mavplan.mission.fences`.

What a plan promises about an `Airspace`: it stays inside every inclusion fence and outside
every exclusion fence, at least `margin_m` from each boundary, and below `max_alt_m`
(metres above home). "Inside every inclusion fence" is ArduPilot's rule; PX4 accepts being
inside any one of them, so the stricter rule holds for both autopilots. Fences are
vertical prisms/cylinders without a floor or top (an exclusion fence excludes its whole
column). The ceiling is not uploaded: set PX4's GF_MAX_VER_DIST or ArduPilot's
FENCE_ALT_MAX on the vehicle.

Validation (`validate_airspace`, `check_corridor`) is the one implementation every reader
calls: polygons need at least 3 vertices, no two consecutive ones within 1 cm of each other
(the closing vertex is implicit: repeating the first one at the end is an error), a
non-zero area (not all on one line) and no crossing or touching edges; circle radii are
finite and > 0; every inclusion fence contains home and no exclusion fence does; the
ceiling is finite and > 0; the margin finite and >= 0; corridors finite and > 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from mavplan.errors import InputError

DEFAULT_CORRIDOR_M = 10.0
"""Horizontal corridor half-width (m) of a leg: PX4's NAV_ACC_RAD default, since a PX4
vehicle in AUTO itself starts its turn 10 m before a waypoint."""
DEFAULT_CORRIDOR_VERTICAL_M = 5.0
"""Vertical corridor half-height (m) of a leg."""
DEFAULT_FENCE_MARGIN_M = 1.0
"""Clearance (m) the plan keeps from every fence boundary and the ceiling."""
SAME_VERTEX_M = 0.01
"""Polygon vertices (and edges) closer than this are the same point (touching)."""
MAX_POLYGON_VERTICES = 10_000
"""More than any autopilot stores (PX4 and ArduPilot keep tens to hundreds of fence
points); keeps the O(V²) edge-crossing check bounded."""
_PAIR_BLOCK = 256  # edges per block of the pairwise crossing check: bounded memory


@dataclass(frozen=True)
class FenceCircle:
    """A circular fence: local north/east centre and radius in metres."""

    center_ne_m: tuple[float, float]
    radius_m: float
    inclusion: bool  # True: stay inside; False: stay outside (exclusion)
    label: str  # how messages name it, e.g. "geoFence circle 0", "fence circle 'tower'"


@dataclass(frozen=True)
class FencePolygon:
    """A polygonal fence: `vertices_ne_m` (V >= 3) local north/east metres, open (the
    closing edge from the last vertex back to the first is implicit)."""

    vertices_ne_m: tuple[tuple[float, float], ...]
    inclusion: bool
    label: str


@dataclass(frozen=True)
class Airspace:
    """Fences, ceiling (metres above home, as PX4 GF_MAX_VER_DIST and ArduPilot
    FENCE_ALT_MAX) and the clearance the plan keeps from them (see the module docstring)."""

    circles: tuple[FenceCircle, ...] = ()
    polygons: tuple[FencePolygon, ...] = ()
    max_alt_m: float | None = None
    margin_m: float = DEFAULT_FENCE_MARGIN_M

    @property
    def empty(self) -> bool:
        """True when nothing constrains the plan (no fence and no ceiling)."""
        return not self.circles and not self.polygons and self.max_alt_m is None


def check_corridor(source: str | Path | None, value: float, item: str) -> float:
    """`value` as a corridor half-width in metres; InputError unless finite and > 0."""
    if not (math.isfinite(value) and value > 0):
        raise InputError(source, f"corridor must be a finite number of metres > 0, got "
                         f"{value:g}", item=item)
    return float(value)


def validate_airspace(source: str | Path | None, airspace: Airspace, *,
                      max_alt_item: str = "fence max_alt_m",
                      margin_item: str = "fence margin_m") -> None:
    """Raise InputError (file, the fence's label, problem) unless `airspace` is sound.

    `max_alt_item` / `margin_item` name where the ceiling and margin came from.
    """
    margin = airspace.margin_m
    if not (math.isfinite(margin) and margin >= 0):
        raise InputError(source, f"margin must be a finite number of metres >= 0, got "
                         f"{margin:g}", item=margin_item)
    ceiling = airspace.max_alt_m
    if ceiling is not None and not (math.isfinite(ceiling) and ceiling > 0):
        raise InputError(source, f"ceiling must be a finite height above home > 0 m, got "
                         f"{ceiling:g}", item=max_alt_item)
    for circle in airspace.circles:
        problem = circle_problem(circle)
        if problem:
            raise InputError(source, problem, item=circle.label)
    for polygon in airspace.polygons:
        problem = polygon_problem(polygon.vertices_ne_m) or _home_problem(polygon)
        if problem:
            raise InputError(source, problem, item=polygon.label)


def radius_problem(radius_m: float) -> str | None:
    """What is wrong with a circle radius, or None."""
    if not (math.isfinite(radius_m) and radius_m > 0):
        return f"radius must be a finite number of metres > 0, got {radius_m:g}"
    return None


def circle_problem(circle: FenceCircle) -> str | None:
    """What is wrong with `circle` (radius, home on the wrong side), or None."""
    radius = circle.radius_m
    problem = radius_problem(radius)
    if problem:
        return problem
    if not all(math.isfinite(v) for v in circle.center_ne_m):
        return f"centre must be finite, got {circle.center_ne_m}"
    inside_by_m = radius - math.hypot(*circle.center_ne_m)
    if circle.inclusion and inside_by_m <= 0:
        return (f"inclusion fence leaves out home (home is {-inside_by_m:.2f} m outside "
                f"the {radius:g} m circle)")
    if not circle.inclusion and inside_by_m >= 0:
        return (f"exclusion fence contains home (home is {inside_by_m:.2f} m inside the "
                f"{radius:g} m circle)")
    return None


def polygon_problem(vertices_ne_m: Sequence[tuple[float, float]]) -> str | None:
    """What makes `vertices_ne_m` (V, 2) not a simple polygon, or None.

    Checked in this order: vertex count, finiteness, repeated consecutive vertices
    (cyclically: a closing vertex equal to the first is one), zero area (all vertices on
    one line), edges that fold back onto each other, cross or touch (within
    `SAME_VERTEX_M`).
    """
    count = len(vertices_ne_m)
    if count < 3:
        return (f"has {count} {'vertex' if count == 1 else 'vertices'}; a polygon needs at "
                "least 3 distinct vertices")
    if count > MAX_POLYGON_VERTICES:
        return (f"has {count} vertices, more than {MAX_POLYGON_VERTICES} (no autopilot stores "
                "that many)")
    points = np.asarray(vertices_ne_m, dtype=float).reshape(count, 2)
    if not np.isfinite(points).all():
        return "vertex positions must be finite"
    following = np.roll(points, -1, axis=0)
    edge_length = np.hypot(*(following - points).T)
    repeated = np.flatnonzero(edge_length <= SAME_VERTEX_M)
    if repeated.size:
        i = int(repeated[0])
        j = (i + 1) % count
        hint = (" (do not repeat the first vertex at the end: the closing edge is implicit)"
                if j == 0 else "")
        return (f"vertices {i} and {j} are the same point (within "
                f"{SAME_VERTEX_M * 100:g} cm){hint}")
    # Zero area: every vertex within 1 cm of the line through vertex 0 and the vertex
    # farthest from it. (The signed area would not do: a symmetric bow-tie's is zero.)
    offsets = points - points[0]
    far = offsets[int(np.argmax(np.hypot(*offsets.T)))]
    off_line = np.abs(offsets[:, 0] * far[1] - offsets[:, 1] * far[0]) / math.hypot(*far)
    if off_line.max() < SAME_VERTEX_M:
        return (f"has zero area (its vertices lie on one line, within "
                f"{SAME_VERTEX_M * 100:g} cm)")
    return _crossing_problem(points, following)


def _point_segment_distance(p: npt.NDArray[np.float64], a: npt.NDArray[np.float64],
                            b: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Distance from points `p` to segments `a`-`b`, all (..., 2), broadcast."""
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    return np.hypot(*np.moveaxis(a + t[..., None] * ab - p, -1, 0))


def _orientation(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64],
                 c: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Twice the signed area of triangles a, b, c (..., 2): > 0 counter-clockwise."""
    return ((b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1])
            - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0]))


def _crossing_problem(start: npt.NDArray[np.float64],
                      end: npt.NDArray[np.float64]) -> str | None:
    count = len(start)
    # Adjacent edges share a vertex; they only touch elsewhere when the boundary turns
    # back on itself (the far end of one lies on the other).
    after = np.roll(end, -1, axis=0)  # end of the edge after edge i
    folds = np.minimum(_point_segment_distance(after, start, end),
                       _point_segment_distance(start, end, after)) <= SAME_VERTEX_M
    if folds.any():
        i = int(np.flatnonzero(folds)[0])
        return (f"self-intersecting: the boundary turns back on itself at vertex "
                f"{(i + 1) % count} (edges {_edge(i, count)} and {_edge(i + 1, count)} overlap)")
    low = np.minimum(start, end) - SAME_VERTEX_M  # (V, 2) edge bounding boxes, widened
    high = np.maximum(start, end) + SAME_VERTEX_M
    columns = np.arange(count)
    for first in range(0, count, _PAIR_BLOCK):
        rows = np.arange(first, min(first + _PAIR_BLOCK, count))
        gap = (columns[None, :] - rows[:, None]) % count
        keep = (columns[None, :] > rows[:, None]) & (gap != 1) & (gap != count - 1)
        for axis in (0, 1):  # only pairs whose boxes overlap can cross or touch
            keep &= low[None, :, axis] <= high[rows, None, axis]
            keep &= low[rows, None, axis] <= high[None, :, axis]
        i, j = np.nonzero(keep)  # each non-adjacent pair once
        if not i.size:
            continue
        i = rows[i]
        a, b, c, d = start[i], end[i], start[j], end[j]
        o1, o2 = _orientation(c, d, a), _orientation(c, d, b)
        o3, o4 = _orientation(a, b, c), _orientation(a, b, d)
        crossing = (o1 * o2 < 0) & (o3 * o4 < 0)
        near = np.minimum.reduce([_point_segment_distance(a, c, d),
                                  _point_segment_distance(b, c, d),
                                  _point_segment_distance(c, a, b),
                                  _point_segment_distance(d, a, b)]) <= SAME_VERTEX_M
        hit = np.flatnonzero(crossing | near)
        if hit.size:
            k = int(hit[0])
            how = "cross" if crossing[k] else "touch"
            return (f"self-intersecting: edges {_edge(int(i[k]), count)} and "
                    f"{_edge(int(j[k]), count)} {how}")
    return None


def _edge(index: int, count: int) -> str:
    return f"{index % count}-{(index + 1) % count}"


def _home_problem(polygon: FencePolygon) -> str | None:
    """Home (the origin) on the wrong side of a valid polygon, or None."""
    points = np.asarray(polygon.vertices_ne_m, dtype=float)
    following = np.roll(points, -1, axis=0)
    distance = float(_point_segment_distance(np.zeros(2), points, following).min())
    inside = polygon_contains(points, np.zeros(2))
    if polygon.inclusion and not (inside and distance > 0):
        where = "on its boundary" if distance == 0 else f"{distance:.2f} m outside it"
        return f"inclusion fence leaves out home (home is {where})"
    if not polygon.inclusion and (inside or distance == 0):
        where = "on its boundary" if distance == 0 else f"{distance:.2f} m inside it"
        return f"exclusion fence contains home (home is {where})"
    return None


def polygon_contains(vertices_ne_m: npt.ArrayLike,
                     points_ne_m: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """Even-odd test: are `points_ne_m` (..., 2) inside the polygon `vertices_ne_m` (V, 2)?
    Points exactly on the boundary may fall either way."""
    vertices = np.asarray(vertices_ne_m, dtype=float)
    points = np.asarray(points_ne_m, dtype=float)[..., None, :]  # (..., 1, 2)
    a, b = vertices, np.roll(vertices, -1, axis=0)
    north, east = points[..., 0], points[..., 1]
    straddles = (a[:, 0] > north) != (b[:, 0] > north)
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing_east = a[:, 1] + (north - a[:, 0]) * (b[:, 1] - a[:, 1]) / (b[:, 0] - a[:, 0])
    crossings = straddles & (east < crossing_east)
    return np.count_nonzero(crossings, axis=-1) % 2 == 1

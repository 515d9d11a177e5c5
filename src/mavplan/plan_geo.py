"""A plan on a map: its trajectory, waypoints, home and fences in WGS-84 (`geo_formats`).

The trajectory is sampled at `TRACK_RATE_HZ` (at most MAX_TRACK_POINTS points: a slower
rate for very long plans), always ending at the plan's end; positions and fence vertices go
from the plan's local NED to latitude/longitude through `mission.geodesy.ned_to_geodetic`,
the projection the plan was compiled in. Altitudes are AMSL (home altitude + height).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mavplan.geo_formats import MapFeatures, MapFence, MapPoint, circle_ring
from mavplan.mission.geodesy import ned_to_geodetic
from mavplan.plan import sample_times

TRACK_RATE_HZ = 5.0
MAX_TRACK_POINTS = 200_000


def _geodetic(ne_or_ned_m: np.ndarray, home: Any) -> np.ndarray:
    """(k, 2|3) north, east[, down] m -> (k, 3) latitude, longitude, altitude AMSL."""
    points = np.asarray(ne_or_ned_m, dtype=float)
    down = points[:, 2] if points.shape[1] > 2 else np.zeros(points.shape[0])
    lat, lon, alt = ned_to_geodetic(points[:, 0], points[:, 1], down, home)
    return np.stack([np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt)], axis=1)


def plan_features(plan: Any) -> MapFeatures:
    """The map features of a Plan (mavplan.plan.Plan)."""
    home = plan.home
    rate = min(TRACK_RATE_HZ, MAX_TRACK_POINTS / max(plan.duration_s, 1e-9))
    track = _geodetic(plan.evaluate(sample_times(plan.duration_s, rate), 0), home)
    points = [MapPoint(home.lat_deg, home.lon_deg, home.alt_m, "home", {"kind": "home"})]
    waypoints = _geodetic(plan.waypoints_ned_m, home)
    for k, ((lat, lon, alt), t, hold) in enumerate(zip(waypoints.tolist(),
                                                        plan.waypoint_times_s.tolist(),
                                                        plan.waypoint_hold_s.tolist())):
        seq = plan.waypoint_source_seq[k]
        points.append(MapPoint(lat, lon, alt, f"waypoint {k}", {
            "kind": "waypoint", "index": k, "mission_seq": seq,
            "height_m": round(-float(plan.waypoints_ned_m[k][2]), 3),
            "time_s": round(float(t), 3), "hold_s": round(float(hold), 3)}))
    fences = []
    space = plan.airspace
    for polygon in space.polygons:
        fences.append(MapFence(_geodetic(np.asarray(polygon.vertices_ne_m), home)[:, :2],
                               polygon.inclusion, polygon.label, {"shape": "polygon"}))
    for circle in space.circles:
        fences.append(MapFence(_geodetic(circle_ring(circle.center_ne_m, circle.radius_m),
                                         home)[:, :2], circle.inclusion, circle.label,
                               {"shape": "circle", "radius_m": circle.radius_m}))
    properties: dict[str, Any] = {"source": "mavplan plan", "plan": plan.name,
                                  "duration_s": round(plan.duration_s, 3),
                                  "fence_margin_m": space.margin_m}
    if space.max_alt_m is not None:
        properties["ceiling_m_above_home"] = space.max_alt_m
    return MapFeatures(plan.name, track, "planned trajectory", tuple(points), tuple(fences),
                       properties)

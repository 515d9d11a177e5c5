"""Geodetic (WGS-84) <-> local NED around the mission's home, through pymap3d.

The local frame follows the autopilots' convention (PX4 and ArduPilot local position):
north/east are the tangent-plane coordinates of the point taken at the home's altitude
(pymap3d ``geodetic2ned``), and down is exactly ``home.alt_m - alt_m``. Altitude therefore
stays "height above home" however far the point is; the plain tangent plane would put a
point at 30 m relative altitude 10 km away 7.8 m lower (the Earth's curvature), which is
not what the vehicle flies. The inverse (``ned_to_geodetic``) inverts the same mapping with
pymap3d ``ned2geodetic`` and a fixed-point correction for that curvature drop; the round
trip is well within 1 mm over 10 km (tests/mission/test_mission_geodesy.py).

Arrays broadcast: every function accepts floats or numpy arrays of matching shape.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import pymap3d

from mavplan.mission.model import GeodeticPoint, PositionNed

ArrayLike = float | npt.NDArray[np.float64]

EARTH_MEAN_RADIUS_M = 6_371_008.8
_INVERSE_ITERATIONS = 3  # curvature correction converges ~1e-6 per step at 10 km


def geodetic_to_ned(lat_deg: ArrayLike, lon_deg: ArrayLike, alt_m: ArrayLike,
                    home: GeodeticPoint) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """(lat°, lon°, alt m AMSL) -> (north m, east m, down m) relative to `home`."""
    north, east, _curvature_drop = pymap3d.geodetic2ned(
        lat_deg, lon_deg, home.alt_m, home.lat_deg, home.lon_deg, home.alt_m)
    down = home.alt_m - np.asarray(alt_m, dtype=float)
    if np.ndim(down) == 0 and np.ndim(north) == 0:
        return float(north), float(east), float(down)
    return np.asarray(north), np.asarray(east), np.broadcast_to(down, np.shape(north)).copy()


def ned_to_geodetic(north_m: ArrayLike, east_m: ArrayLike, down_m: ArrayLike,
                    home: GeodeticPoint) -> tuple[ArrayLike, ArrayLike, ArrayLike]:
    """(north m, east m, down m) relative to `home` -> (lat°, lon°, alt m AMSL).

    Inverse of `geodetic_to_ned`: finds the point at the home's altitude whose tangent-plane
    north/east are the given ones, then sets the altitude to ``home.alt_m - down_m``.
    """
    north = np.asarray(north_m, dtype=float)
    east = np.asarray(east_m, dtype=float)
    drop = np.zeros_like(north)  # tangent-plane depth of the home-altitude surface
    for _ in range(_INVERSE_ITERATIONS):
        lat, lon, _alt = pymap3d.ned2geodetic(north, east, drop,
                                              home.lat_deg, home.lon_deg, home.alt_m)
        _n, _e, drop = pymap3d.geodetic2ned(lat, lon, home.alt_m,
                                            home.lat_deg, home.lon_deg, home.alt_m)
    lat, lon, _alt = pymap3d.ned2geodetic(north, east, drop,
                                          home.lat_deg, home.lon_deg, home.alt_m)
    alt = home.alt_m - np.asarray(down_m, dtype=float)
    if np.ndim(alt) == 0 and np.ndim(lat) == 0:
        return float(lat), float(lon), float(alt)
    return np.asarray(lat), np.asarray(lon), alt


def point_to_ned(point: GeodeticPoint, home: GeodeticPoint) -> PositionNed:
    """One geodetic point -> PositionNed relative to `home`."""
    north, east, down = geodetic_to_ned(point.lat_deg, point.lon_deg, point.alt_m, home)
    return PositionNed(float(north), float(east), float(down))


def ned_to_point(position: PositionNed, home: GeodeticPoint) -> GeodeticPoint:
    """One PositionNed relative to `home` -> geodetic point."""
    lat, lon, alt = ned_to_geodetic(position.north_m, position.east_m, position.down_m, home)
    return GeodeticPoint(float(lat), float(lon), float(alt))


def ground_distance_m(lat_deg: ArrayLike, lon_deg: ArrayLike, home: GeodeticPoint) -> Any:
    """Distance in metres from home to the point along the ground: the great-circle arc
    of the mean Earth radius over the exact (ellipsoidal) chord. Equal to the geodesic to
    within 0.1 % up to 1 000 km and 0.5 % up to 10 000 km; it is used for the range check
    and its message.

    The tangent plane alone would not do for a range check: an antipode has
    north = east = 0. Arrays give an array (one vectorised pass), scalars a float.
    """
    north, east, drop = pymap3d.geodetic2ned(lat_deg, lon_deg, home.alt_m,
                                             home.lat_deg, home.lon_deg, home.alt_m)
    chord = np.sqrt(north * north + east * east + drop * drop)
    arc = 2.0 * EARTH_MEAN_RADIUS_M * np.arcsin(np.minimum(1.0, chord / (2.0 * EARTH_MEAN_RADIUS_M)))
    return float(arc) if np.ndim(arc) == 0 else arc

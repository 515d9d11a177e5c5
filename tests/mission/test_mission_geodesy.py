"""Geodetic <-> local NED: round trips within 1 mm over 10 km, and the frame convention."""

from __future__ import annotations

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavplan.mission.geodesy import (geodetic_to_ned, ground_distance_m, ned_to_geodetic,
                                     ned_to_point, point_to_ned)
from mavplan.mission.model import GeodeticPoint, PositionNed

_homes = st.builds(GeodeticPoint, st.floats(-80, 80), st.floats(-180, 180),
                   st.floats(-400, 5000))


@settings(max_examples=100, deadline=None, derandomize=True)
@given(home=_homes, north=st.floats(-10_000, 10_000), east=st.floats(-10_000, 10_000),
       up=st.floats(-500, 3000))
def test_ned_round_trip_within_1mm_over_10km(home, north, east, up) -> None:
    lat, lon, alt = ned_to_geodetic(north, east, -up, home)
    back = geodetic_to_ned(lat, lon, alt, home)
    assert np.max(np.abs(np.subtract(back, (north, east, -up)))) < 1e-3
    assert alt == pytest.approx(home.alt_m + up, abs=1e-9)


@settings(max_examples=100, deadline=None, derandomize=True)
@given(home=_homes, dlat=st.floats(-0.09, 0.09), dlon=st.floats(-0.09, 0.09),
       up=st.floats(-500, 3000))
def test_geodetic_round_trip_within_1mm(home, dlat, dlon, up) -> None:
    point = GeodeticPoint(home.lat_deg + dlat, home.lon_deg + dlon, home.alt_m + up)
    back = ned_to_point(point_to_ned(point, home), home)
    north_err, east_err, down_err = pymap3d.geodetic2ned(
        back.lat_deg, back.lon_deg, back.alt_m, point.lat_deg, point.lon_deg, point.alt_m)
    assert max(abs(north_err), abs(east_err), abs(down_err)) < 1e-3


def test_altitude_is_height_above_home_not_the_tangent_plane() -> None:
    home = GeodeticPoint(47.397742, 8.545594, 488.0)
    lat, lon, _ = ned_to_geodetic(10_000.0, 0.0, 0.0, home)
    position = point_to_ned(GeodeticPoint(lat, lon, 518.0), home)
    assert position.down_m == -30.0  # 30 m above home, whatever the distance
    assert position.north_m == pytest.approx(10_000.0, abs=1e-3)
    # the plain tangent plane would put it ~7.8 m lower: the curvature drop
    _, _, tangent_down = pymap3d.geodetic2ned(lat, lon, 518.0, *vars(home).values())
    assert tangent_down == pytest.approx(-30.0 + 7.85, abs=0.05)


def test_vectorised_and_distance() -> None:
    home = GeodeticPoint(-35.363262, 149.165237, 584.0)
    north = np.array([0.0, 100.0, -2500.0])
    east = np.array([0.0, -50.0, 7000.0])
    lat, lon, alt = ned_to_geodetic(north, east, np.array([0.0, -10.0, -20.0]), home)
    n2, e2, d2 = geodetic_to_ned(lat, lon, alt, home)
    assert np.allclose(n2, north, atol=1e-3) and np.allclose(e2, east, atol=1e-3)
    assert np.array_equal(d2, [0.0, -10.0, -20.0])
    assert ground_distance_m(lat[2], lon[2], home) == pytest.approx(np.hypot(2500, 7000),
                                                                    rel=1e-5)
    # an antipode is ~12 700 km away, not 0 (the tangent plane alone would say 0)
    assert ground_distance_m(35.363262, 149.165237 - 180.0, home) > 12_000_000
    assert point_to_ned(home, home) == PositionNed(0.0, 0.0, 0.0)

"""The report's track is in the planner's local frame (mavplan.mission.geodesy)."""

from __future__ import annotations

import numpy as np

from mavplan.mission.geodesy import geodetic_to_ned
from mavplan.mission.model import GeodeticPoint
from mavplan.report.flight import extract_flight
from mavplan.tlog import Tlog
from mavplan.tlog.synthetic import flight_packets
from mavplan.tlog.writer import tlog_bytes


def test_track_down_is_height_difference_without_curvature_drop() -> None:
    # A 2 km circle: the tangent plane would put the far side over a metre below home.
    log = tlog_bytes(flight_packets(100.0, radius_m=2000.0))
    track = extract_flight(Tlog(log)).track
    assert track.source == "GLOBAL_POSITION_INT" and track.origin is not None
    lat, lon, alt = track.geodetic.T
    assert float(np.max(np.hypot(track.position_ned_m[:, 0], track.position_ned_m[:, 1]))) > 3000
    np.testing.assert_allclose(track.position_ned_m[:, 2], track.origin[2] - alt, atol=1e-9)
    north, east, _ = geodetic_to_ned(lat, lon, alt, GeodeticPoint(*track.origin))
    np.testing.assert_allclose(track.position_ned_m[:, :2], np.stack([north, east], axis=1),
                               atol=1e-9)

"""A flown track on a map (`report --geojson`): the vehicle's GLOBAL_POSITION_INT track, its
home (the report's origin), start and end, as a GeoJSON FeatureCollection (`geo_formats`)."""

from __future__ import annotations

from mavplan.errors import InputError
from mavplan.geo_formats import MapFeatures, MapPoint, to_geojson
from mavplan.report.flight import Flight


def flight_features(flight: Flight, name: str) -> MapFeatures:
    """The map features of a flight; InputError if the log has no GPS track."""
    track = flight.track
    if track.geodetic is None or track.geodetic.shape[0] == 0:
        raise InputError(name, "no GLOBAL_POSITION_INT track to put on a map (--geojson)")
    lat, lon, alt = track.origin if track.origin is not None else track.geodetic[0]
    first, last = track.geodetic[0], track.geodetic[-1]
    points = (MapPoint(float(lat), float(lon), float(alt), "home", {"kind": "home"}),
              MapPoint(*map(float, first), "start", {"kind": "start",
                                                     "t_s": round(float(track.t_s[0]), 3)}),
              MapPoint(*map(float, last), "end", {"kind": "end",
                                                  "t_s": round(float(track.t_s[-1]), 3)}))
    properties = {"source": "mavplan report", "tlog": name, "samples": int(track.t_s.size),
                  "clock": flight.clock.describe()}
    if flight.stride and flight.stride.get("GLOBAL_POSITION_INT", 1) > 1:
        properties["decimated_every"] = flight.stride["GLOBAL_POSITION_INT"]
    return MapFeatures(f"flight {name}", track.geodetic, "flown track", points, (), properties)


def flight_geojson(flight: Flight, name: str) -> str:
    return to_geojson(flight_features(flight, name))

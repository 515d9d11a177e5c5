"""Map files: GeoJSON (RFC 7946) and KML 2.2 of a track, its waypoints and fences.

Both writers take the same `MapFeatures`, already in WGS-84 (latitude, longitude degrees,
altitude metres above mean sea level, as MAVLink gives them), so a plan (`plan_geo`) and a
flown track (`report.geo`) are written by one implementation each:
- GeoJSON: a FeatureCollection; positions are [longitude, latitude, altitude] (RFC 7946
  §3.1.1); the track is a LineString, each waypoint and the home a Point, each fence a
  Polygon whose ring is closed and counterclockwise (the right-hand rule of §3.1.6; a circle
  becomes a CIRCLE_SIDES-gon around it); properties say what each feature is.
- KML 2.2 (Google Earth, QGIS): a Document with the track as a LineString at absolute
  altitude, folders of waypoint Points and fence Polygons (on the ground: fences are columns
  without floor or top), and line/polygon styles; inclusion fences green, exclusion red.
Coordinates are written with 7 decimals of a degree (about 1 cm) and 2 of a metre.
A track crossing the antimeridian is written as it is (no splitting).
"""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Any

import numpy as np

KML_NS = "http://www.opengis.net/kml/2.2"
CIRCLE_SIDES = 72


@dataclass(frozen=True)
class MapPoint:
    lat_deg: float
    lon_deg: float
    alt_m: float
    name: str
    properties: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class MapFence:
    """ring: (m, 2) latitude, longitude degrees, open (the closing vertex is implicit)."""

    ring: np.ndarray
    inclusion: bool
    name: str
    properties: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class MapFeatures:
    """What a map file shows. track: (k, 3) latitude, longitude, altitude AMSL (k >= 2 to be
    written as a line)."""

    name: str
    track: np.ndarray
    track_name: str
    points: tuple[MapPoint, ...] = ()
    fences: tuple[MapFence, ...] = ()
    properties: dict[str, Any] = field(default_factory=dict)


def circle_ring(center_ne_m: tuple[float, float], radius_m: float,
                sides: int = CIRCLE_SIDES) -> np.ndarray:
    """(sides, 2) north, east metres of a regular polygon through the circle, counterclockwise
    seen from above (north up, east right)."""
    angle = np.linspace(0.0, 2 * math.pi, sides, endpoint=False)
    # counterclockwise on a map: east = cos, north = sin
    return np.stack([center_ne_m[0] + radius_m * np.sin(angle),
                     center_ne_m[1] + radius_m * np.cos(angle)], axis=1)


def _counterclockwise(ring_lat_lon: np.ndarray) -> np.ndarray:
    """The ring in counterclockwise order (longitude x, latitude y; shoelace sign)."""
    x, y = ring_lat_lon[:, 1], ring_lat_lon[:, 0]
    area2 = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return ring_lat_lon if area2 > 0 else ring_lat_lon[::-1]


def _position(lat: float, lon: float, alt: float | None = None) -> list[float]:
    out = [round(float(lon), 7), round(float(lat), 7)]
    if alt is not None:
        out.append(round(float(alt), 2))
    return out


def _closed(ring: np.ndarray) -> list[list[float]]:
    ring = _counterclockwise(np.asarray(ring, dtype=float))
    positions = [_position(lat, lon) for lat, lon in ring.tolist()]
    return positions + [positions[0]]


def to_geojson(features: MapFeatures) -> str:
    """The GeoJSON FeatureCollection text (RFC 7946) of `features`."""
    out: list[dict[str, Any]] = []
    track = np.asarray(features.track, dtype=float).reshape(-1, 3)
    if track.shape[0] >= 2:
        out.append({"type": "Feature", "properties": {"kind": "track",
                                                      "name": features.track_name},
                    "geometry": {"type": "LineString",
                                 "coordinates": [_position(*p) for p in track.tolist()]}})
    for point in features.points:
        out.append({"type": "Feature", "properties": {"name": point.name, **point.properties},
                    "geometry": {"type": "Point",
                                 "coordinates": _position(point.lat_deg, point.lon_deg,
                                                          point.alt_m)}})
    for fence in features.fences:
        out.append({"type": "Feature",
                    "properties": {"kind": "fence", "name": fence.name,
                                   "inclusion": fence.inclusion, **fence.properties},
                    "geometry": {"type": "Polygon", "coordinates": [_closed(fence.ring)]}})
    collection = {"type": "FeatureCollection", "name": features.name,
                  "properties": features.properties, "features": out}
    return json.dumps(collection, separators=(",", ":"), allow_nan=False) + "\n"


def _kml_coordinates(rows: list[list[float]]) -> str:
    return " ".join(",".join(f"{v:.7f}" if k < 2 else f"{v:.2f}" for k, v in enumerate(row))
                    for row in rows)


def _sub(parent: ET.Element, tag: str, text: str | None = None) -> ET.Element:
    element = ET.SubElement(parent, tag)
    if text is not None:
        element.text = text
    return element


def _style(document: ET.Element, style_id: str, line_color: str, width: float,
           fill_color: str | None = None) -> None:
    style = _sub(document, "Style")
    style.set("id", style_id)
    line = _sub(style, "LineStyle")
    _sub(line, "color", line_color)
    _sub(line, "width", f"{width:g}")
    if fill_color is not None:
        poly = _sub(style, "PolyStyle")
        _sub(poly, "color", fill_color)


def _description(properties: dict[str, Any]) -> str:
    return "; ".join(f"{k}: {v}" for k, v in properties.items())


def to_kml(features: MapFeatures) -> str:
    """The KML 2.2 document text of `features`."""
    # Plain tags under a root declaring KML's namespace as the default: the document's
    # elements are KML's, and `Style id` stays a plain attribute.
    root = ET.Element("kml", {"xmlns": KML_NS})
    document = _sub(root, "Document")
    _sub(document, "name", features.name)
    if features.properties:
        _sub(document, "description", _description(features.properties))
    # KML colours are aabbggrr
    _style(document, "track", "ff0000ff", 3)
    _style(document, "inclusion", "ff00aa00", 2, "3300aa00")
    _style(document, "exclusion", "ff0000ff", 2, "330000ff")
    track = np.asarray(features.track, dtype=float).reshape(-1, 3)
    if track.shape[0] >= 2:
        placemark = _sub(document, "Placemark")
        _sub(placemark, "name", features.track_name)
        _sub(placemark, "styleUrl", "#track")
        line = _sub(placemark, "LineString")
        _sub(line, "altitudeMode", "absolute")
        _sub(line, "coordinates", _kml_coordinates([_position(*p) for p in track.tolist()]))
    if features.points:
        folder = _sub(document, "Folder")
        _sub(folder, "name", "waypoints")
        for point in features.points:
            placemark = _sub(folder, "Placemark")
            _sub(placemark, "name", point.name)
            if point.properties:
                _sub(placemark, "description", _description(point.properties))
            geometry = _sub(placemark, "Point")
            _sub(geometry, "altitudeMode", "absolute")
            _sub(geometry, "coordinates", _kml_coordinates(
                [_position(point.lat_deg, point.lon_deg, point.alt_m)]))
    if features.fences:
        folder = _sub(document, "Folder")
        _sub(folder, "name", "fences")
        for fence in features.fences:
            placemark = _sub(folder, "Placemark")
            _sub(placemark, "name", fence.name)
            _sub(placemark, "description", _description(
                {"inclusion": fence.inclusion, **fence.properties}))
            _sub(placemark, "styleUrl", "#inclusion" if fence.inclusion else "#exclusion")
            polygon = _sub(placemark, "Polygon")
            _sub(polygon, "tessellate", "1")
            _sub(polygon, "altitudeMode", "clampToGround")
            ring = _sub(_sub(polygon, "outerBoundaryIs"), "LinearRing")
            _sub(ring, "coordinates", _kml_coordinates(_closed(fence.ring)))
    text = ET.tostring(root, encoding="unicode")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + text + "\n"

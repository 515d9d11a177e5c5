"""The plan file's "airspace" and "certificate" sections (plan file version 2).

    "airspace": {"circles": [{"center_ne_m": [n, e], "radius_m", "inclusion", "label"}],
                 "polygons": [{"vertices_ne_m": [[n, e], ...], "inclusion", "label"}],
                 "max_alt_m": number | null, "margin_m": number}     local metres from home
    "certificate": null | {
        "fences": [{"label", "kind": "circle" | "polygon" | "ceiling", "inclusion",
                    "clearance_m", "required_m", "time_s", "leg"}],
        "worst_legs": [{"leg", "horizontal_m", "allowed_horizontal_m", "vertical_m",
                        "allowed_vertical_m", "leg_name"}],
        "legs_checked": int, "repairs": [str], "warnings": [str]}
    "corridors": null | {"waypoint_index": [L+1 ints], "horizontal_m": [L], "vertical_m": [L]}
                     leg j runs from waypoint waypoint_index[j] to waypoint_index[j+1]

A certificate is null only for a plan made from a trajectory the compiler did not build
(`compiler.plan_from_trajectory`, e.g. a re-flown tlog).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mavplan.certify import Certificate, CorridorEntry, Corridors, FenceClearance
from mavplan.errors import InputError
from mavplan.mission.airspace import Airspace, FenceCircle, FencePolygon, validate_airspace

_KINDS = ("circle", "polygon", "ceiling")


def airspace_json(airspace: Airspace) -> dict[str, Any]:
    return {
        "circles": [{"center_ne_m": list(c.center_ne_m), "radius_m": c.radius_m,
                     "inclusion": c.inclusion, "label": c.label} for c in airspace.circles],
        "polygons": [{"vertices_ne_m": [list(v) for v in p.vertices_ne_m],
                      "inclusion": p.inclusion, "label": p.label} for p in airspace.polygons],
        "max_alt_m": airspace.max_alt_m, "margin_m": airspace.margin_m,
    }


def certificate_json(certificate: Certificate | None) -> dict[str, Any] | None:
    if certificate is None:
        return None
    return {
        "fences": [{"label": f.label, "kind": f.kind, "inclusion": f.inclusion,
                    "clearance_m": f.clearance_m, "required_m": f.required_m,
                    "time_s": f.time_s, "leg": f.leg, "leg_name": f.leg_name}
                   for f in certificate.fences],
        "worst_legs": [{"leg": e.leg, "horizontal_m": e.horizontal_m,
                        "allowed_horizontal_m": e.allowed_horizontal_m,
                        "vertical_m": e.vertical_m, "allowed_vertical_m": e.allowed_vertical_m,
                        "leg_name": e.leg_name}
                       for e in certificate.worst_legs],
        "legs_checked": certificate.legs_checked,
        "repairs": list(certificate.repairs),
        "warnings": list(certificate.warnings),
    }


def _num(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}: expected a number, got {value!r}")
    try:
        number = float(value)
    except OverflowError:
        raise ValueError(f"{where}: out of range") from None
    if not math.isfinite(number):
        raise ValueError(f"{where}: not finite")
    return number


def _int(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or abs(value) > 2**31:
        raise ValueError(f"{where}: expected an integer")
    return value


def _str(value: Any, where: str, max_chars: int = 200) -> str:
    if not isinstance(value, str) or len(value) > max_chars:
        raise ValueError(f"{where}: expected a short string")
    return value


def _bool(value: Any, where: str) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"{where}: expected true or false")
    return value


def _obj(value: Any, keys: tuple[str, ...], where: str) -> dict[str, Any]:
    if not isinstance(value, dict) or set(value) != set(keys):
        raise ValueError(f"{where}: expected an object with fields {', '.join(keys)}")
    return value


def _list(value: Any, where: str) -> list:
    if not isinstance(value, list):
        raise ValueError(f"{where}: expected a list")
    return value


def airspace_from_json(value: Any) -> Airspace:
    """The Airspace of a plan file; ValueError naming the field or the fence."""
    doc = _obj(value, ("circles", "polygons", "max_alt_m", "margin_m"), "airspace")
    circles = []
    for i, c in enumerate(_list(doc["circles"], "airspace.circles")):
        w = f"airspace.circles[{i}]"
        c = _obj(c, ("center_ne_m", "radius_m", "inclusion", "label"), w)
        centre = _list(c["center_ne_m"], f"{w}.center_ne_m")
        if len(centre) != 2:
            raise ValueError(f"{w}.center_ne_m: expected [north, east]")
        circles.append(FenceCircle((_num(centre[0], w), _num(centre[1], w)),
                                   _num(c["radius_m"], f"{w}.radius_m"),
                                   _bool(c["inclusion"], f"{w}.inclusion"), _str(c["label"], w)))
    polygons = []
    for i, p in enumerate(_list(doc["polygons"], "airspace.polygons")):
        w = f"airspace.polygons[{i}]"
        p = _obj(p, ("vertices_ne_m", "inclusion", "label"), w)
        vertices = []
        for v in _list(p["vertices_ne_m"], f"{w}.vertices_ne_m"):
            if not isinstance(v, list) or len(v) != 2:
                raise ValueError(f"{w}.vertices_ne_m: expected [north, east] pairs")
            vertices.append((_num(v[0], w), _num(v[1], w)))
        polygons.append(FencePolygon(tuple(vertices), _bool(p["inclusion"], f"{w}.inclusion"),
                                     _str(p["label"], w)))
    max_alt = doc["max_alt_m"]
    airspace = Airspace(tuple(circles), tuple(polygons),
                        None if max_alt is None else _num(max_alt, "airspace.max_alt_m"),
                        _num(doc["margin_m"], "airspace.margin_m"))
    try:  # the same checks a mission's fences pass
        validate_airspace(None, airspace, max_alt_item="airspace.max_alt_m",
                          margin_item="airspace.margin_m")
    except InputError as error:
        raise ValueError(f"airspace: {error}") from None
    return airspace


def certificate_from_json(value: Any) -> Certificate | None:
    if value is None:
        return None
    doc = _obj(value, ("fences", "worst_legs", "legs_checked", "repairs", "warnings"),
               "certificate")
    fences = []
    for i, f in enumerate(_list(doc["fences"], "certificate.fences")):
        w = f"certificate.fences[{i}]"
        f = _obj(f, ("label", "kind", "inclusion", "clearance_m", "required_m", "time_s", "leg",
                     "leg_name"), w)
        if f["kind"] not in _KINDS:
            raise ValueError(f"{w}.kind: expected one of {', '.join(_KINDS)}")
        fences.append(FenceClearance(_str(f["label"], w), f["kind"], _bool(f["inclusion"], w),
                                     _num(f["clearance_m"], w), _num(f["required_m"], w),
                                     _num(f["time_s"], w), _int(f["leg"], w),
                                     _str(f["leg_name"], w)))
    legs = []
    for i, e in enumerate(_list(doc["worst_legs"], "certificate.worst_legs")):
        w = f"certificate.worst_legs[{i}]"
        e = _obj(e, ("leg", "horizontal_m", "allowed_horizontal_m", "vertical_m",
                     "allowed_vertical_m", "leg_name"), w)
        legs.append(CorridorEntry(_int(e["leg"], w), _num(e["horizontal_m"], w),
                                  _num(e["allowed_horizontal_m"], w), _num(e["vertical_m"], w),
                                  _num(e["allowed_vertical_m"], w), _str(e["leg_name"], w)))
    repairs = tuple(_str(r, "certificate.repairs", 400)
                    for r in _list(doc["repairs"], "certificate.repairs"))
    warnings = tuple(_str(w, "certificate.warnings", 400)
                     for w in _list(doc["warnings"], "certificate.warnings"))
    return Certificate(tuple(fences), tuple(legs), _int(doc["legs_checked"],
                                                        "certificate.legs_checked"), repairs,
                       warnings)


def corridors_json(corridors: Corridors | None) -> dict[str, Any] | None:
    if corridors is None:
        return None
    return {"waypoint_index": corridors.waypoint_index.tolist(),
            "horizontal_m": corridors.horizontal_m.tolist(),
            "vertical_m": corridors.vertical_m.tolist()}


def corridors_from_json(value: Any, waypoint_count: int) -> Corridors | None:
    if value is None:
        return None
    doc = _obj(value, ("waypoint_index", "horizontal_m", "vertical_m"), "corridors")
    index = [_int(i, "corridors.waypoint_index") for i in _list(doc["waypoint_index"],
                                                                 "corridors.waypoint_index")]
    legs = len(index) - 1
    if legs < 0 or any(b <= a for a, b in zip(index, index[1:])) or index[0] != 0 \
            or index[-1] != waypoint_count - 1:
        raise ValueError("corridors.waypoint_index: expected increasing waypoint indices from "
                         "the first waypoint to the last")
    widths = []
    for key in ("horizontal_m", "vertical_m"):
        values = [_num(v, f"corridors.{key}") for v in _list(doc[key], f"corridors.{key}")]
        if len(values) != legs or any(v <= 0 for v in values):
            raise ValueError(f"corridors.{key}: expected {legs} positive half-widths")
        widths.append(np.array(values, dtype=float))
    return Corridors(np.array(index, dtype=np.intp), widths[0], widths[1])

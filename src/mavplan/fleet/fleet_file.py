"""The fleet plan file (`*.mavplan.json` with "format": "mavplan.fleet"): `fleet_to_json`,
`load_fleet_plan`.

UTF-8 JSON (strict: no NaN/Infinity literals), one object, written atomically:

    {
      "format": "mavplan.fleet", "version": 1, "generator": "mavplan 0.1.0",
      "name": str, "source": str | null             fleet name and the fleet file
      "origin": {"lat_deg", "lon_deg", "alt_m"}    the fleet frame's origin (first home)
      "frame": "local_ned_m_from_origin"
      "separation": {"horizontal_m": number, "vertical_m": number | null,
                     "on_conflict": "delay" | "refuse", "max_delay_s": number}
      "vehicles": [{
          "system_id": int, "mission": str,
          "requested_start_s": number, "start_s": number     fleet time of the plan's start
          "frame": {"offset_ned_m": [n, e, d], "rotation": [[a, b], [c, d]],
                    "residual_m": number}                    vehicle frame → fleet frame
          "plan": {...}                                      a plan file's object
                                                             (mavplan.plan_file), in the
                                                             vehicle's own home frame
      }],
      "certificate": {
          "assumption": str,
          "pairs": [{"system_ids": [a, b], "horizontal_m": number, "time_s": number,
                     "vertical_m": number, "vertical_within_m": number | null}]
      }                                  every pair, in vehicle order
    }

A pair's horizontal_m is its certified closest horizontal approach (at any altitudes), exact
from the polynomials, rounded down and less both vehicles' frame residuals (so a lower bound,
slightly negative for tracks that meet horizontally); time_s the fleet
time of it and vertical_m the vertical distance then. vertical_within_m (with
separation.vertical_m) is the certified smallest vertical distance while the pair is
horizontally within separation.horizontal_m; null when it never is, or without a vertical
rule. A written fleet plan has no conflict: every pair has horizontal_m ≥ the horizontal
separation or vertical_within_m ≥ the vertical one.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from mavplan.errors import InputError
from mavplan.fileio import loads_unique_keys
from mavplan.fleet.compile import FleetPlan, FleetVehicle
from mavplan.fleet.frame import VehicleFrame
from mavplan.fleet.schedule import PairSeparations, SeparationRule
from mavplan.fleet.yaml_format import (MAX_DELAY_LIMIT_S, MAX_SEPARATION_M, MAX_VEHICLES,
                                       ON_CONFLICT)
from mavplan.mission.model import GeodeticPoint
from mavplan.plan_file import plan_document, plan_from_document

FLEET_FORMAT = "mavplan.fleet"
FLEET_VERSION = 1
ASSUMPTION = ("before its start a vehicle is at its plan's first point, after its end at its "
              "plan's last point; a conflict needs the horizontal distance below "
              "horizontal_m and, with vertical_m, the vertical distance below vertical_m at "
              "the same moment")
MAX_FLEET_FILE_BYTES = 1 << 30


def _finite_or_null(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def fleet_document(fleet: FleetPlan) -> dict[str, object]:
    from mavplan import __version__
    sep = fleet.separations
    ids = [v.system_id for v in fleet.vehicles]
    return {
        "format": FLEET_FORMAT, "version": FLEET_VERSION, "generator": f"mavplan {__version__}",
        "name": fleet.name, "source": fleet.source,
        "origin": {"lat_deg": fleet.origin.lat_deg, "lon_deg": fleet.origin.lon_deg,
                   "alt_m": fleet.origin.alt_m},
        "frame": "local_ned_m_from_origin",
        "separation": {"horizontal_m": fleet.rule.horizontal_m,
                       "vertical_m": fleet.rule.vertical_m, "on_conflict": fleet.on_conflict,
                       "max_delay_s": fleet.max_delay_s},
        "vehicles": [{"system_id": v.system_id, "mission": v.mission,
                      "requested_start_s": v.requested_start_s, "start_s": v.start_s,
                      "frame": {"offset_ned_m": v.frame.offset_ned_m.tolist(),
                                "rotation": v.frame.rotation.tolist(),
                                "residual_m": v.frame.residual_m},
                      "plan": plan_document(v.plan)} for v in fleet.vehicles],
        "certificate": {
            "assumption": ASSUMPTION,
            "pairs": [{"system_ids": [ids[a], ids[b]], "horizontal_m": h, "time_s": t,
                       "vertical_m": z, "vertical_within_m": _finite_or_null(w)}
                      for (a, b), h, t, z, w in zip(sep.pairs.tolist(), sep.horizontal_m.tolist(),
                                                    sep.time_s.tolist(), sep.vertical_m.tolist(),
                                                    sep.vertical_within_m.tolist())],
        },
    }


def fleet_to_json(fleet: FleetPlan) -> str:
    """The fleet plan as fleet-file JSON text (module docstring)."""
    return json.dumps(fleet_document(fleet), allow_nan=False, separators=(",", ":")) + "\n"


def is_fleet_plan_document(doc: object) -> bool:
    return isinstance(doc, dict) and doc.get("format") == FLEET_FORMAT


def _number(value: object, where: str, low: float = -math.inf, high: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}: expected a number, got {value!r:.40}")
    number = float(value)
    if not (math.isfinite(number) and low <= number <= high):
        raise ValueError(f"{where}: must be finite and in [{low:g}, {high:g}]")
    return number


def _vehicle(raw: object, index: int, path: Path) -> FleetVehicle:
    where = f"vehicles[{index}]"
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: expected an object")
    sysid = raw["system_id"]
    if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
        raise ValueError(f"{where}.system_id: expected an integer in 1..255")
    if not isinstance(raw["mission"], str):
        raise ValueError(f"{where}.mission: expected a string")
    frame = raw["frame"]
    offset = np.array([_number(x, f"{where}.frame.offset_ned_m") for x in frame["offset_ned_m"]])
    rotation = np.array([[_number(x, f"{where}.frame.rotation") for x in row]
                         for row in frame["rotation"]])
    if offset.shape != (3,) or rotation.shape != (2, 2):
        raise ValueError(f"{where}.frame: expected a 3-vector offset and a 2 × 2 rotation")
    plan = plan_from_document(raw["plan"], path, item=f"{where}.plan")
    return FleetVehicle(sysid, raw["mission"], plan,
                        VehicleFrame(offset, rotation,
                                     _number(frame["residual_m"], f"{where}.frame.residual_m",
                                             0.0)),
                        _number(raw["requested_start_s"], f"{where}.requested_start_s", 0.0),
                        _number(raw["start_s"], f"{where}.start_s", 0.0))


def _fleet_from_doc(doc: dict, path: Path) -> FleetPlan:
    raw = doc["vehicles"]
    if not isinstance(raw, list) or not 1 <= len(raw) <= MAX_VEHICLES:
        raise ValueError(f"vehicles: expected a list of 1 to {MAX_VEHICLES}")
    vehicles = tuple(_vehicle(v, i, path) for i, v in enumerate(raw))
    ids = [v.system_id for v in vehicles]
    if len(set(ids)) != len(ids):
        raise ValueError("vehicles: duplicate system_id")
    sep = doc["separation"]
    vertical = sep["vertical_m"]
    rule = SeparationRule(_number(sep["horizontal_m"], "separation.horizontal_m", 0.0,
                                  MAX_SEPARATION_M),
                          None if vertical is None else _number(vertical,
                                                                "separation.vertical_m", 0.0,
                                                                MAX_SEPARATION_M))
    if sep["on_conflict"] not in ON_CONFLICT:
        raise ValueError("separation.on_conflict: expected delay or refuse")
    index = {sysid: i for i, sysid in enumerate(ids)}
    pairs = doc["certificate"]["pairs"]
    n = len(vehicles)
    if not isinstance(pairs, list) or len(pairs) != n * (n - 1) // 2:
        raise ValueError(f"certificate.pairs: expected {n * (n - 1) // 2} pairs")
    table = np.array([[index[p["system_ids"][0]], index[p["system_ids"][1]]] for p in pairs],
                     dtype=np.intp).reshape(-1, 2)
    expected = np.c_[np.triu_indices(n, 1)]
    if not np.array_equal(table, expected):
        raise ValueError("certificate.pairs: expected every pair once, in vehicle order")
    horizontal = np.array([_number(p["horizontal_m"], "certificate.pairs.horizontal_m")
                           for p in pairs])
    within = np.array([math.inf if p["vertical_within_m"] is None
                       else _number(p["vertical_within_m"], "certificate.pairs.vertical_within_m",
                                    0.0) for p in pairs])
    close = horizontal < rule.horizontal_m
    if rule.vertical_m is None:
        broken = close
        within[:] = math.nan
    else:  # a pair that close must be certified vertically apart
        broken = close & ~(within >= rule.vertical_m) | (~close & np.isfinite(within))
    if np.any(broken):
        raise ValueError("certificate.pairs: a pair breaks the separation rule or its "
                         "vertical separation does not match its closest approach")
    origin = doc["origin"]
    name, source = doc["name"], doc["source"]
    if not isinstance(name, str) or not (source is None or isinstance(source, str)):
        raise ValueError("name/source: expected strings")
    if doc["frame"] != "local_ned_m_from_origin":
        raise ValueError(f"frame: unknown frame {doc['frame']!r:.40}")
    return FleetPlan(
        name, source,
        GeodeticPoint(*(_number(origin[k], f"origin.{k}") for k in ("lat_deg", "lon_deg",
                                                                    "alt_m"))),
        rule, sep["on_conflict"],
        _number(sep["max_delay_s"], "separation.max_delay_s", 0.0, MAX_DELAY_LIMIT_S),
        vehicles,
        PairSeparations(table, horizontal,
                        np.array([_number(p["time_s"], "certificate.pairs.time_s") for p in pairs]),
                        np.array([_number(p["vertical_m"], "certificate.pairs.vertical_m", 0.0)
                                  for p in pairs]),
                        within, np.zeros(len(pairs), bool), *(np.full(len(pairs), math.nan)
                                                              for _ in range(3))))


def load_fleet_plan(path: str | Path) -> FleetPlan:
    """Read a fleet plan file; InputError naming the file on any problem (unreadable, not
    JSON, wrong format or version, missing or malformed fields, a bad embedded plan)."""
    source = Path(path)
    try:
        with open(source, "rb") as handle:
            raw = handle.read(MAX_FLEET_FILE_BYTES + 1)
    except OSError as error:
        raise InputError(source, f"cannot read fleet plan file: {error.strerror or error}") \
            from None
    if len(raw) > MAX_FLEET_FILE_BYTES:
        raise InputError(source, f"fleet plan file larger than {MAX_FLEET_FILE_BYTES} bytes")
    try:
        doc = loads_unique_keys(source, raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as error:   # JSONDecodeError too
        raise InputError(source, f"not a fleet plan file ({type(error).__name__})") from None
    if not is_fleet_plan_document(doc):
        raise InputError(source, f'not a mavplan fleet plan file (expected "format": '
                                 f'"{FLEET_FORMAT}")')
    if doc.get("version") != FLEET_VERSION or isinstance(doc.get("version"), bool):
        raise InputError(source, f"unsupported fleet plan file version {doc.get('version')!r:.20}"
                                 f" (this mavplan reads version {FLEET_VERSION})")
    try:
        return _fleet_from_doc(doc, source)
    except KeyError as error:
        raise InputError(source, f"bad fleet plan file: missing field {error.args[0]!r}") \
            from None
    except (TypeError, ValueError, AttributeError, IndexError) as error:
        raise InputError(source, f"bad fleet plan file: {error}") from None

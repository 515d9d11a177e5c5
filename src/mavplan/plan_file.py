"""The versioned plan file: `plan_to_json`, `save_plan` (atomic) and `load_plan`.

Plan file format, version 2
---------------------------
UTF-8 JSON (strict: no NaN/Infinity literals), one object, written atomically:

    {
      "format": "mavplan.plan",          exact string
      "version": 2,                       integer; 1 (no airspace, no certificate) is read
                                          too, others are refused
      "generator": "mavplan 0.1.0",      informative
      "name": str, "source": str | null   mission name and the file it was compiled from
      "home": {"lat_deg", "lon_deg", "alt_m"}            WGS-84, metres AMSL
      "frame": "local_ned_m_from_home"                    every position below
      "stream_rate_hz": number, "end_action": "hold" | "land" | "rtl",
      "autopilot": int | null                             MAV_AUTOPILOT of the source
      "limits": {"horizontal_speed_m_s", "vertical_speed_m_s",
                 "horizontal_acceleration_m_s2", "vertical_acceleration_m_s2",
                 "tilt_max_deg"}
      "weights": {"c1", "c2", "c3"}        number or the string "inf"
      "trajectory": {
        "breakpoints_s": [K+1 numbers, strictly increasing, from 0],
        "coefficients": [6][K][3]          c[j][k][axis], highest power first, in local
                                           time s = t − breakpoints_s[k]; axes N, E, D:
                                           x_axis(t) = Σ_j c[j][k][axis]·s^(5−j)
                                           (scipy.interpolate.PPoly layout per axis)
      },
      "waypoints": [{"position_ned_m": [n, e, d], "time_s": arrival time,
                     "hold_s": number, "yaw_deg": number | null,
                     "source_seq": int | null}],
      "yaw": {"times_s": [M], "yaw_rad": [M]}   keyframes, unwrapped (continuous) radians,
                                                 0 = north, clockwise; evaluated by PCHIP
                                                 (scipy PchipInterpolator), held outside
      "metrics": {name: number}                  see PlanMetrics
      "items", "fence", "rally": [item]          MISSION_ITEM_INT fields: seq, frame,
                                                 command, param1..param4, x, y, z,
                                                 autocontinue, current, mission_type
      "not_flown": [{"item": item, "reason": str}]
      "airspace", "certificate", "corridors"     see mavplan.certificate_json
    }

Item parameters may be the strings "NaN", "inf", "-inf" (QGC leaves parameters unset as
NaN). Numbers are written with Python's shortest round-trip repr, so load(save(plan))
reproduces every float bit for bit. Frames, gain schedules and the acceleration profile
are derived from the stored data on load.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from mavplan.certificate_json import (airspace_from_json, airspace_json, certificate_from_json,
                                      certificate_json, corridors_from_json, corridors_json)
from mavplan.mission.model import EndAction, GeodeticPoint, Limits, MissionItem, NotFlown, Weights
from mavplan.plan_check import check_trajectory
from mavplan.trajectory.piecewise import PiecewiseQuintic

if TYPE_CHECKING:
    from mavplan.plan import Plan

PLAN_FORMAT = "mavplan.plan"
PLAN_VERSION = 2
READABLE_VERSIONS = (1, 2)  # version 1: no airspace, no certificate
_ITEM_FIELDS = ("seq", "frame", "command", "param1", "param2", "param3", "param4", "x", "y", "z",
                "autocontinue", "current", "mission_type")
_INT_ITEM_FIELDS = {"seq", "frame", "command", "autocontinue", "current", "mission_type"}
_SPECIAL = {"NaN": math.nan, "inf": math.inf, "-inf": -math.inf}


def _special(x: float) -> float | str:
    """Finite floats as numbers, others as "NaN" / "inf" / "-inf" (strict JSON)."""
    if math.isnan(x):
        return "NaN"
    return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")


def _item_json(item: MissionItem) -> dict[str, object]:
    return {f: (getattr(item, f) if f in _INT_ITEM_FIELDS else _special(float(getattr(item, f))))
            for f in _ITEM_FIELDS}


def plan_to_json(plan: Plan) -> str:
    """The plan as plan-file JSON text (see the module docstring)."""
    return json.dumps(plan_document(plan), allow_nan=False, separators=(",", ":")) + "\n"


def plan_document(plan: Plan) -> dict[str, object]:
    """The plan as the plan file's JSON object (a fleet file embeds one per vehicle)."""
    from mavplan import __version__
    from mavplan.plan import PlanMetrics
    metrics = {name: getattr(plan.metrics, name) for name in PlanMetrics.__dataclass_fields__}
    doc = {
        "format": PLAN_FORMAT, "version": PLAN_VERSION, "generator": f"mavplan {__version__}",
        "name": plan.name, "source": plan.source,
        "home": {"lat_deg": plan.home.lat_deg, "lon_deg": plan.home.lon_deg, "alt_m": plan.home.alt_m},
        "frame": "local_ned_m_from_home",
        "stream_rate_hz": plan.stream_rate_hz, "end_action": EndAction(plan.end_action).value,
        "autopilot": plan.autopilot,
        "limits": {name: getattr(plan.limits, name) for name in Limits.__dataclass_fields__},
        "weights": {name: _special(getattr(plan.weights, name)) for name in ("c1", "c2", "c3")},
        "trajectory": {"breakpoints_s": plan.trajectory.breakpoints_s.tolist(),
                       "coefficients": plan.trajectory.coefficients.tolist()},
        "waypoints": [{"position_ned_m": p, "time_s": t, "hold_s": h,
                       "yaw_deg": None if math.isnan(y) else y, "source_seq": q}
                      for p, t, h, y, q in zip(plan.waypoints_ned_m.tolist(),
                                               plan.waypoint_times_s.tolist(),
                                               plan.waypoint_hold_s.tolist(),
                                               plan.waypoint_yaw_deg.tolist(),
                                               plan.waypoint_source_seq)],
        "yaw": {"times_s": plan.yaw.times_s.tolist(), "yaw_rad": plan.yaw.yaw_rad.tolist()},
        "metrics": metrics,
        "items": [_item_json(i) for i in plan.items],
        "not_flown": [{"item": _item_json(n.item), "reason": n.reason} for n in plan.not_flown],
        "fence": [_item_json(i) for i in plan.fence],
        "rally": [_item_json(i) for i in plan.rally],
        "airspace": airspace_json(plan.airspace),
        "certificate": certificate_json(plan.certificate),
        "corridors": corridors_json(plan.corridors),
    }
    return doc


def save_plan(plan: Plan, path: str | Path) -> Path:
    """Write `plan` to `path` atomically (temporary file + rename)."""
    from mavplan.fileio import write_atomic
    return write_atomic(path, plan_to_json(plan))


def _number(value: object, where: str, *, special: bool = False) -> float:
    if isinstance(value, str) and special and value in _SPECIAL:
        return _SPECIAL[value]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where}: expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{where}: not finite")
    return number


def _array(value: object, shape: tuple[int | None, ...], where: str) -> NDArray[np.float64]:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: expected an array of numbers") from None
    if arr.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, arr.shape)):
        raise ValueError(f"{where}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{where}: not finite")
    return arr


def _item(value: object, where: str) -> MissionItem:
    if not isinstance(value, dict) or set(value) != set(_ITEM_FIELDS):
        raise ValueError(f"{where}: expected an item with fields {', '.join(_ITEM_FIELDS)}")
    kwargs: dict[str, float | int] = {}
    for f in _ITEM_FIELDS:
        v = value[f]
        if f in _INT_ITEM_FIELDS:
            if isinstance(v, bool) or not isinstance(v, int):
                raise ValueError(f"{where}.{f}: expected an integer")
            kwargs[f] = v
        else:
            kwargs[f] = _number(v, f"{where}.{f}", special=True)
    return MissionItem(**kwargs)  # type: ignore[arg-type]


def _plan_from_doc(doc: dict) -> Plan:
    from mavplan.plan import Plan, PlanMetrics, YawSchedule
    t = doc["trajectory"]
    breaks = _array(t["breakpoints_s"], (None,), "trajectory.breakpoints_s")
    coef = _array(t["coefficients"], (6, breaks.size - 1, 3), "trajectory.coefficients")
    wps = doc["waypoints"]
    if not isinstance(wps, list) or not wps:
        raise ValueError("waypoints: expected a non-empty list")
    yaw_deg = [math.nan if w["yaw_deg"] is None else _number(w["yaw_deg"], "waypoints.yaw_deg")
               for w in wps]
    seqs = tuple(w["source_seq"] for w in wps)
    if not all(s is None or (isinstance(s, int) and not isinstance(s, bool)) for s in seqs):
        raise ValueError("waypoints.source_seq: expected an integer or null")
    metrics = doc["metrics"]
    if set(metrics) != set(PlanMetrics.__dataclass_fields__):
        raise ValueError("metrics: unexpected or missing fields")
    limits = doc["limits"]
    if not isinstance(limits, dict):
        raise ValueError("limits: expected an object")
    home = doc["home"]
    name, source = doc["name"], doc["source"]
    if not isinstance(name, str) or not (source is None or isinstance(source, str)):
        raise ValueError("name/source: expected strings")
    autopilot = doc["autopilot"]
    if autopilot is not None and (isinstance(autopilot, bool) or not isinstance(autopilot, int)):
        raise ValueError("autopilot: expected an integer or null")
    if doc["frame"] != "local_ned_m_from_home":
        raise ValueError(f"frame: unknown frame {doc['frame']!r}")
    not_flown = []
    for i, n in enumerate(doc["not_flown"]):
        if not isinstance(n.get("reason"), str):
            raise ValueError(f"not_flown[{i}].reason: expected a string")
        not_flown.append(NotFlown(_item(n["item"], f"not_flown[{i}].item"), n["reason"]))
    rate = _number(doc["stream_rate_hz"], "stream_rate_hz")
    if rate <= 0:
        raise ValueError("stream_rate_hz: must be positive")
    return Plan(
        home=GeodeticPoint(*(_number(home[k], f"home.{k}") for k in ("lat_deg", "lon_deg", "alt_m"))),
        trajectory=PiecewiseQuintic(breaks, coef),
        waypoints_ned_m=_array([w["position_ned_m"] for w in wps], (len(wps), 3), "waypoints.position_ned_m"),
        waypoint_times_s=np.array([_number(w["time_s"], "waypoints.time_s") for w in wps]),
        waypoint_hold_s=np.array([_number(w["hold_s"], "waypoints.hold_s") for w in wps]),
        waypoint_yaw_deg=np.array(yaw_deg),
        waypoint_source_seq=seqs,
        yaw=YawSchedule(_array(doc["yaw"]["times_s"], (None,), "yaw.times_s"),
                        _array(doc["yaw"]["yaw_rad"], (None,), "yaw.yaw_rad")),
        limits=Limits(**{k: _number(v, f"limits.{k}") for k, v in limits.items()}),
        weights=Weights(**{k: _number(doc["weights"][k], f"weights.{k}", special=True)
                           for k in ("c1", "c2", "c3")}),
        metrics=PlanMetrics(**{k: (int(v) if k.endswith("_count") else _number(v, f"metrics.{k}"))
                               for k, v in metrics.items()}),
        stream_rate_hz=rate,
        end_action=EndAction(doc["end_action"]),
        name=name, source=source, autopilot=autopilot,
        items=tuple(_item(v, f"items[{i}]") for i, v in enumerate(doc["items"])),
        not_flown=tuple(not_flown),
        fence=tuple(_item(v, f"fence[{i}]") for i, v in enumerate(doc["fence"])),
        rally=tuple(_item(v, f"rally[{i}]") for i, v in enumerate(doc["rally"])),
        **_certified(doc),
    )


def _certified(doc: dict) -> dict:
    """Airspace and certificate of a version-2 file (a version-1 file has neither)."""
    if doc["version"] == 1:
        return {}
    return {"airspace": airspace_from_json(doc["airspace"]),
            "certificate": certificate_from_json(doc["certificate"]),
            "corridors": corridors_from_json(doc["corridors"], len(doc["waypoints"]))}


def load_plan(path: str | Path) -> Plan:
    """Read a plan file; InputError naming the file on any problem (unreadable, not JSON,
    truncated, wrong format or version, missing or malformed fields)."""
    from mavplan.errors import InputError
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except OSError as error:
        raise InputError(path, f"cannot read plan file: {error.strerror or error}") from None
    except UnicodeDecodeError:
        raise InputError(path, "not a plan file (not UTF-8 text)") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as error:
        # An error at the very end, or in a string never closed, is a cut-off file.
        # An error in the last few characters (inside a literal such as `nul`) of a document
        # that is not closed is a cut too.
        body = text.strip()
        cut = (error.pos >= len(body) - 1 or error.msg.startswith("Unterminated string")
               or (len(body) > 64 and error.pos >= len(body) - 8 and not body.endswith("}")))
        what = "truncated" if cut else "not valid JSON"
        raise InputError(path, f"plan file {what} (line {error.lineno} column {error.colno}: "
                               f"{error.msg})") from None
    except RecursionError:
        raise InputError(path, "not a plan file (JSON nested too deeply)") from None
    return plan_from_document(doc, path)


def plan_from_document(doc: object, path: str | Path, item: str | None = None) -> Plan:
    """The Plan of a plan file's JSON object (`plan_document`), checked as `load_plan`
    checks a file; InputError naming `path` (and `item`, e.g. a fleet file's vehicle)."""
    from mavplan.errors import InputError
    if isinstance(doc, dict) and doc.get("format") == "mavplan.fleet":
        raise InputError(path, "a fleet plan file (mavplan.fleet), not one vehicle's plan",
                         item=item)
    if not isinstance(doc, dict) or doc.get("format") != PLAN_FORMAT:
        raise InputError(path, f'not a mavplan plan file (expected "format": "{PLAN_FORMAT}")',
                         item=item)
    version = doc.get("version")
    if version not in READABLE_VERSIONS or isinstance(version, bool):
        raise InputError(path, f"unsupported plan file version {version!r} "
                               f"(this mavplan reads versions 1 and {PLAN_VERSION})", item=item)
    try:
        plan = _plan_from_doc(doc)
        check_trajectory(plan)
        return plan
    except KeyError as error:
        raise InputError(path, f"bad plan file: missing field {error.args[0]!r}",
                         item=item) from None
    except (TypeError, ValueError, AttributeError) as error:
        raise InputError(path, f"bad plan file: {error}", item=item) from None

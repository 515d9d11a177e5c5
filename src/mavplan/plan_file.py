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
      "metrics": {name: number}                  see PlanMetrics (the certificate's three
                                                 headline figures may be null)
      "items", "fence", "rally": [item]          MISSION_ITEM_INT fields: seq, frame,
                                                 command, param1..param4, x, y, z,
                                                 autocontinue, current, mission_type
      "not_flown": [{"item": item, "reason": str}]
      "airspace", "certificate", "corridors"     see mavplan.certificate_json
    }

Item parameters may be the strings "NaN", "inf", "-inf" (QGC leaves parameters unset as
NaN). Numbers are written so that they read back bit for bit, so load(save(plan))
reproduces every float: the large arrays (trajectory, waypoints, yaw keyframes, items) with
17 significant digits ("%.17g", whole numbers as "20.0"), one format per array
(`mavplan.json_numbers`), the rest with Python's shortest round-trip repr. Frames, gain schedules and the acceleration profile
are derived from the stored data on load.

Loading checks every field against the same ranges as the mission readers
(`mavplan.mission.ranges`: home, limits, weights, stream rate, holds, yaws, every item
against MISSION_ITEM_INT), reads at most `MAX_PLAN_FILE_BYTES` (256 MiB) of a regular file,
and then checks that the trajectory is the one its waypoints describe (`plan_check`).
"""

from __future__ import annotations

import json
import math
import secrets
from itertools import chain
from operator import attrgetter
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mavplan.certificate_json import (airspace_from_json, airspace_json, certificate_from_json,
                                      certificate_json, corridors_from_json, corridors_json)
from mavplan.errors import InputError
from mavplan.json_numbers import (NAN_NULL, json_float_array, json_objects, json_rows,
                                  number_codes)
from mavplan.mission import ranges as R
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
_HARD_TERMINAL = {"inf": math.inf}   # c1, c2 = inf: a hard terminal constraint


def _special(x: float) -> float | str:
    """Finite floats as numbers, others as "NaN" / "inf" / "-inf" (strict JSON)."""
    if math.isnan(x):
        return "NaN"
    return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")


def _item_json(item: MissionItem) -> dict[str, object]:
    return {f: (getattr(item, f) if f in _INT_ITEM_FIELDS else _special(float(getattr(item, f))))
            for f in _ITEM_FIELDS}


def _items_text(items: tuple[MissionItem, ...]) -> str:
    """`[_item_json(i) for i in items]` as JSON text, its numbers formatted array-wise."""
    if len(items) < 64:
        return json.dumps([_item_json(i) for i in items], allow_nan=False,
                          separators=(",", ":"))
    rows = list(map(_ITEM_VALUES, items))
    floats = np.array([row[3:10] for row in rows], dtype=np.float64)
    codes = np.empty((len(rows), len(_ITEM_FIELDS)), dtype="S16")
    codes[:] = b"%d"                       # seq, frame, command, flags, mission_type
    codes[:, 3:10] = number_codes(floats)  # param1..param4, x, y, z
    return json_objects(_ITEM_FIELDS, codes, list(chain.from_iterable(rows)))


_ITEM_VALUES = attrgetter(*_ITEM_FIELDS)
_WAYPOINT_PREFIXES = ('{"position_ned_m":[', ",", ",", '],"time_s":', ',"hold_s":',
                      ',"yaw_deg":', ',"source_seq":')


def _waypoints_text(plan: Plan) -> str:
    """The "waypoints" list as JSON text, its numbers formatted array-wise."""
    if len(plan.waypoints_ned_m) < 64:
        return json.dumps(_document(plan, None)["waypoints"], allow_nan=False,
                          separators=(",", ":"))
    p = np.asarray(plan.waypoints_ned_m, dtype=np.float64).reshape(-1, 3)
    columns = np.column_stack([p, plan.waypoint_times_s, plan.waypoint_hold_s,
                               plan.waypoint_yaw_deg])
    codes = np.empty((len(p), 7), dtype="S16")
    codes[:, :5] = number_codes(columns[:, :5])
    codes[:, 5] = number_codes(columns[:, 5], NAN_NULL)      # yaw_deg: NaN is null
    codes[:, 6] = [b"null%.0s" if q is None else b"%d" for q in plan.waypoint_source_seq]
    values = chain.from_iterable(zip(*columns.T.tolist(), plan.waypoint_source_seq))
    return json_rows(_WAYPOINT_PREFIXES, codes, list(values))


def plan_to_json(plan: Plan) -> str:
    """The plan as plan-file JSON text (see the module docstring).

    The large parts (trajectory, waypoints, yaw keyframes, items) are formatted array-wise
    (`json_numbers`: every number reads back as the same double) and put in place of
    placeholders in the text json writes for the rest."""
    texts = {"breakpoints": json_float_array(plan.trajectory.breakpoints_s),
             "coefficients": json_float_array(plan.trajectory.coefficients),
             "waypoints": _waypoints_text(plan),
             "yaw_times": json_float_array(plan.yaw.times_s),
             "yaw_rad": json_float_array(plan.yaw.yaw_rad),
             "items": _items_text(plan.items)}
    nonce = secrets.token_hex(16)
    large = {key: f"mavplan-{nonce}-{key}" for key in texts}
    text = json.dumps(_document(plan, large), allow_nan=False, separators=(",", ":"))
    places = []
    for key, token in large.items():
        quoted = json.dumps(token)
        if text.count(quoted) != 1:   # cannot happen (a random token), but never guess
            raise AssertionError(f"plan file placeholder {key} not found once")
        start = text.index(quoted)
        places.append((start, start + len(quoted), texts[key]))
    pieces, done = [], 0
    for start, end, part in sorted(places):
        pieces += [text[done:start], part]
        done = end
    return "".join(pieces) + text[done:] + "\n"


def plan_document(plan: Plan) -> dict[str, object]:
    """The plan as the plan file's JSON object (a fleet file embeds one per vehicle)."""
    return _document(plan, None)


def _document(plan: Plan, large: dict[str, str] | None) -> dict[str, object]:
    """The plan file's object; with `large`, its large parts are those placeholders."""
    from mavplan import __version__
    from mavplan.plan import PlanMetrics
    metrics = {name: getattr(plan.metrics, name) for name in PlanMetrics.__dataclass_fields__}
    if large is None:
        parts: dict[str, object] = {
            "breakpoints": plan.trajectory.breakpoints_s.tolist(),
            "coefficients": plan.trajectory.coefficients.tolist(),
            "waypoints": [{"position_ned_m": p, "time_s": t, "hold_s": h,
                           "yaw_deg": None if math.isnan(y) else y, "source_seq": q}
                          for p, t, h, y, q in zip(plan.waypoints_ned_m.tolist(),
                                                   plan.waypoint_times_s.tolist(),
                                                   plan.waypoint_hold_s.tolist(),
                                                   plan.waypoint_yaw_deg.tolist(),
                                                   plan.waypoint_source_seq)],
            "yaw_times": plan.yaw.times_s.tolist(), "yaw_rad": plan.yaw.yaw_rad.tolist(),
            "items": [_item_json(i) for i in plan.items]}
    else:
        parts = dict(large)
    return {
        "format": PLAN_FORMAT, "version": PLAN_VERSION, "generator": f"mavplan {__version__}",
        "name": plan.name, "source": plan.source,
        "home": {"lat_deg": plan.home.lat_deg, "lon_deg": plan.home.lon_deg, "alt_m": plan.home.alt_m},
        "frame": "local_ned_m_from_home",
        "stream_rate_hz": plan.stream_rate_hz, "end_action": EndAction(plan.end_action).value,
        "autopilot": plan.autopilot,
        "limits": {name: getattr(plan.limits, name) for name in Limits.__dataclass_fields__},
        "weights": {name: _special(getattr(plan.weights, name)) for name in ("c1", "c2", "c3")},
        "trajectory": {"breakpoints_s": parts["breakpoints"],
                       "coefficients": parts["coefficients"]},
        "waypoints": parts["waypoints"],
        "yaw": {"times_s": parts["yaw_times"], "yaw_rad": parts["yaw_rad"]},
        "metrics": metrics,
        "items": parts["items"],
        "not_flown": [{"item": _item_json(n.item), "reason": n.reason} for n in plan.not_flown],
        "fence": [_item_json(i) for i in plan.fence],
        "rally": [_item_json(i) for i in plan.rally],
        "airspace": airspace_json(plan.airspace),
        "certificate": certificate_json(plan.certificate),
        "corridors": corridors_json(plan.corridors),
    }


def save_plan(plan: Plan, path: str | Path) -> Path:
    """Write `plan` to `path` atomically (temporary file + rename)."""
    from mavplan.fileio import write_atomic
    return write_atomic(path, plan_to_json(plan))


_YAW_RAD = R.Range(-1e9, 1e9, "rad")   # unwrapped: many turns, never absurd
_MAX_SOURCE_CHARACTERS = 4096
_COUNT = R.Range(0, R.MAX_PLAN_SEGMENTS)   # metrics.segment_count, waypoint_count
# Metrics a version-1 file does not have, and that are null for a plan without a certificate.
_CERTIFICATE_METRICS = {"min_fence_clearance_m", "max_corridor_deviation_m",
                        "max_corridor_vertical_deviation_m"}


class _Reader:
    """The plan file's fields, each checked against its range; InputError names the file
    and the field."""

    def __init__(self, path: str | Path) -> None:
        self.path = path

    def number(self, value: object, where: str, allowed: R.Range = R.ANY_FINITE, *,
               special: dict[str, float] | None = None) -> float:
        """A JSON number within `allowed`, or one of the `special` strings ("NaN", "inf")."""
        if special and isinstance(value, str) and value in special:
            return special[value]
        return R.number(value, allowed, self.path, where)

    def integer(self, value: object, where: str, allowed: R.Range) -> int:
        if isinstance(value, float):   # the plan file's integers are JSON integers
            raise InputError(self.path, f"expected an integer, got {value!r}", item=where)
        return R.integer(value, allowed, self.path, where)

    def array(self, value: object, shape: tuple[int | None, ...], where: str,
              allowed: R.Range = R.ANY_FINITE) -> NDArray[np.float64]:
        level = [value]
        for _ in shape:   # walk the nesting: numpy would turn true or "1.5" into numbers
            if not set(map(type, level)) <= {list}:
                raise InputError(self.path, f"expected a {len(shape)}-dimensional array of "
                                 "numbers", item=where)
            level = list(chain.from_iterable(level))
        if not set(map(type, level)) <= {int, float}:
            raise InputError(self.path, "expected an array of numbers", item=where)
        try:
            arr = np.array(value, dtype=float)
        except OverflowError:   # a Python int beyond any float
            raise InputError(self.path, f"a number outside {allowed}", item=where) from None
        except ValueError:      # ragged
            raise InputError(self.path, "expected an array of numbers", item=where) from None
        if arr.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, arr.shape)):
            raise InputError(self.path, f"expected shape {shape}, got {arr.shape}", item=where)
        if not np.all(np.isfinite(arr)):
            raise InputError(self.path, "not finite", item=where)
        return self.within(arr, allowed, where)

    def within(self, arr: NDArray[np.float64], allowed: R.Range, where: str) -> NDArray[np.float64]:
        """`arr` if all its values are within `allowed` (closed bounds), else InputError."""
        outside = (arr < allowed.low) | (arr > allowed.high)
        if outside.any():
            bad = arr.flat[int(np.flatnonzero(outside)[0])]
            raise InputError(self.path, f"must be within {allowed}, got {bad:g}", item=where)
        return arr

    def item(self, value: object, where: str) -> MissionItem:
        if not isinstance(value, dict) or set(value) != set(_ITEM_FIELDS):
            raise InputError(self.path, f"expected an item with fields {', '.join(_ITEM_FIELDS)}",
                             item=where)
        kwargs: dict[str, float | int] = {}
        for f in _ITEM_FIELDS:
            v = value[f]
            if f in _INT_ITEM_FIELDS:   # ranges: check_item
                kwargs[f] = v if type(v) is int else self.integer(v, f"{where}.{f}", _int_range(f))
            elif type(v) is float:      # ranges: check_item
                kwargs[f] = v
            else:
                kwargs[f] = self.number(v, f"{where}.{f}", R.FLOAT32, special=_SPECIAL)
        return R.check_item(MissionItem(**kwargs), self.path, where, ".")  # type: ignore[arg-type]

    def items(self, value: object, where: str) -> tuple[MissionItem, ...]:
        if not isinstance(value, list):
            raise InputError(self.path, "expected a list", item=where)
        R.check_count(len(value), f"{where} entries", self.path, where)
        return tuple(self.item(v, f"{where}[{i}]") for i, v in enumerate(value))


def _int_range(field: str) -> R.Range:
    return {"seq": R.SEQ, "frame": R.Range(0, 255), "command": R.COMMAND,
            "autocontinue": R.FLAG, "current": R.FLAG, "mission_type": R.MISSION_TYPE}[field]


def _plan_from_doc(doc: dict, path: str | Path) -> Plan:
    from mavplan.plan import Plan, PlanMetrics, YawSchedule
    r = _Reader(path)
    t = doc["trajectory"]
    breaks = r.array(t["breakpoints_s"], (None,), "trajectory.breakpoints_s", R.PLAN_TIME_S)
    R.check_count(breaks.size - 1, "trajectory segments", path, "trajectory", R.MAX_PLAN_SEGMENTS)
    coef = r.array(t["coefficients"], (6, breaks.size - 1, 3), "trajectory.coefficients")
    wps = doc["waypoints"]
    if not isinstance(wps, list) or not wps:
        raise ValueError("waypoints: expected a non-empty list")
    R.check_count(len(wps), "waypoints", path, "waypoints", R.MAX_PLAN_SEGMENTS)
    yaw_deg = [math.nan if w["yaw_deg"] is None else r.number(w["yaw_deg"], "waypoints.yaw_deg",
                                                              R.YAW_DEG)
               for w in wps]
    seqs = tuple(None if w["source_seq"] is None else
                 r.integer(w["source_seq"], "waypoints.source_seq", R.SOURCE_SEQ) for w in wps)
    metrics = doc["metrics"]
    fields = set(PlanMetrics.__dataclass_fields__)
    if not isinstance(metrics, dict) or not set(metrics) <= fields \
            or fields - set(metrics) - (_CERTIFICATE_METRICS if doc["version"] == 1 else set()):
        raise ValueError("metrics: unexpected or missing fields")
    limits = doc["limits"]
    if not isinstance(limits, dict) or set(limits) != set(R.LIMIT_RANGES):
        raise ValueError(f"limits: expected an object with {', '.join(R.LIMIT_RANGES)}")
    weights = doc["weights"]
    if not isinstance(weights, dict) or set(weights) != set(R.WEIGHT_RANGES):
        raise ValueError("weights: expected an object with c1, c2, c3")
    home = doc["home"]
    name, source = R.check_name(doc["name"], path, "name"), doc["source"]
    if not (source is None or isinstance(source, str) and len(source) <= _MAX_SOURCE_CHARACTERS):
        raise ValueError(f"source: expected a string of at most {_MAX_SOURCE_CHARACTERS} "
                         "characters or null")
    autopilot = (None if doc["autopilot"] is None
                 else r.integer(doc["autopilot"], "autopilot", R.MAV_AUTOPILOT))
    if doc["frame"] != "local_ned_m_from_home":
        raise ValueError(f"frame: unknown frame {doc['frame']!r:.40}")
    not_flown = []
    if not isinstance(doc["not_flown"], list):
        raise ValueError("not_flown: expected a list")
    R.check_count(len(doc["not_flown"]), "not_flown entries", path, "not_flown")
    for i, n in enumerate(doc["not_flown"]):
        if not isinstance(n.get("reason"), str):
            raise ValueError(f"not_flown[{i}].reason: expected a string")
        not_flown.append(NotFlown(r.item(n["item"], f"not_flown[{i}].item"), n["reason"]))
    rate = r.number(doc["stream_rate_hz"], "stream_rate_hz", R.STREAM_RATE_HZ)
    home_point = GeodeticPoint(*(r.number(home[k], f"home.{k}", allowed) for k, allowed in
                                 (("lat_deg", R.LAT_DEG), ("lon_deg", R.LON_DEG),
                                  ("alt_m", R.HOME_ALT_AMSL_M))))
    positions = r.array([w["position_ned_m"] for w in wps], (len(wps), 3),
                        "waypoints.position_ned_m")
    for axis, allowed in enumerate((R.OFFSET_FROM_HOME_M, R.OFFSET_FROM_HOME_M,
                                    R.HEIGHT_ABOVE_HOME_M)):
        r.within(positions[:, axis], allowed, "waypoints.position_ned_m")
    return Plan(
        home=home_point,
        trajectory=PiecewiseQuintic(breaks, coef),
        waypoints_ned_m=positions,
        waypoint_times_s=r.array([w["time_s"] for w in wps], (len(wps),), "waypoints.time_s",
                                 R.PLAN_TIME_S),
        waypoint_hold_s=r.array([w["hold_s"] for w in wps], (len(wps),), "waypoints.hold_s",
                                R.HOLD_S),
        waypoint_yaw_deg=np.array(yaw_deg),
        waypoint_source_seq=seqs,
        yaw=YawSchedule(r.array(doc["yaw"]["times_s"], (None,), "yaw.times_s", R.PLAN_TIME_S),
                        r.array(doc["yaw"]["yaw_rad"], (None,), "yaw.yaw_rad", _YAW_RAD)),
        limits=Limits(**{k: r.number(v, f"limits.{k}", R.LIMIT_RANGES[k]) for k, v in limits.items()}),
        weights=Weights(**{k: r.number(weights[k], f"weights.{k}", R.WEIGHT_RANGES[k],
                                       special=None if k == "c3" else _HARD_TERMINAL)
                           for k in ("c1", "c2", "c3")}),
        metrics=PlanMetrics(**{k: (r.integer(v, f"metrics.{k}", _COUNT) if k.endswith("_count")
                                   else None if v is None and k in _CERTIFICATE_METRICS
                                   else r.number(v, f"metrics.{k}"))
                               for k, v in metrics.items()}),
        stream_rate_hz=rate,
        end_action=EndAction(doc["end_action"]),
        name=name, source=source, autopilot=autopilot,
        items=r.items(doc["items"], "items"),
        not_flown=tuple(not_flown),
        fence=r.items(doc["fence"], "fence"),
        rally=r.items(doc["rally"], "rally"),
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
    from mavplan.fileio import check_json_values, loads_unique_keys, read_input
    try:
        text = read_input(path, R.MAX_PLAN_FILE_BYTES, "plan file").decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(path, "not a plan file (not UTF-8 text)") from None
    check_json_values(path, text, R.MAX_JSON_VALUES["plan"], "plan file")
    try:
        doc = loads_unique_keys(path, text)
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
    except ValueError:   # an integer literal beyond Python's int-from-string digit limit
        raise InputError(path, "not valid JSON: a number literal with too many digits",
                         item="file") from None
    return plan_from_document(doc, path)


def plan_from_document(doc: object, path: str | Path, item: str | None = None) -> Plan:
    """The Plan of a plan file's JSON object (`plan_document`), checked as `load_plan`
    checks a file; InputError naming `path` (and `item`, e.g. a fleet file's vehicle)."""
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
        plan = _plan_from_doc(doc, path)
        check_trajectory(plan)
        return plan
    except KeyError as error:
        raise InputError(path, f"bad plan file: missing field {error.args[0]!r}",
                         item=item) from None
    except (TypeError, ValueError, AttributeError) as error:
        raise InputError(path, f"bad plan file: {error}", item=item) from None

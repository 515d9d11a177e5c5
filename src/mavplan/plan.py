"""The Plan: a compiled mission, its evaluation, and its file format.

A Plan holds the quintic trajectory (local NED metres from `home`), the waypoint positions
and arrival times, a yaw schedule, the per-segment local frames and optimal-law gain
schedules (derived), the source mission's items, and summary metrics.

Plan file format, version 1
---------------------------
UTF-8 JSON (strict: no NaN/Infinity literals), one object, written atomically:

    {
      "format": "mavplan.plan",          exact string
      "version": 1,                       integer; other versions are refused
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
    }

Item parameters may be the strings "NaN", "inf", "-inf" (QGC leaves parameters unset as
NaN). Numbers are written with Python's shortest round-trip repr, so load(save(plan))
reproduces every float bit for bit. Frames, gain schedules and the acceleration profile
are derived from the stored data on load.
"""

from __future__ import annotations

import bisect
import json
import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

from mavplan.mission.model import EndAction, GeodeticPoint, Limits, MissionItem, NotFlown, Weights
from mavplan.trajectory.frames import SegmentFrames, segment_frames, wrap_angle_rad
from mavplan.trajectory.optimal_law import gains, gains_scalar, inverse_weights
from mavplan.trajectory.piecewise import Outside, PiecewiseQuintic

TimeToGo = Literal["schedule", "range"]


@dataclass(frozen=True, eq=False)
class YawSchedule:
    """Yaw keyframes `(M,)` times (s) and unwrapped yaw (rad, 0 = north, clockwise),
    joined by PCHIP (C1, no overshoot) and held constant outside the keyframes."""

    times_s: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, dtype=float).reshape(-1)
        y = np.asarray(self.yaw_rad, dtype=float).reshape(-1)
        if t.size == 0 or t.shape != y.shape or not np.all(np.diff(t) > 0):
            raise ValueError("yaw keyframes need M >= 1 strictly increasing times")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
            raise ValueError("yaw keyframes must be finite")
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "yaw_rad", y)

    @cached_property
    def _poly(self) -> tuple[list[float], list[tuple[float, float, float, float]]]:
        if self.times_s.size == 1:
            return [float(self.times_s[0])], [(0.0, 0.0, 0.0, float(self.yaw_rad[0]))]
        c = PchipInterpolator(self.times_s, self.yaw_rad).c  # (4, M-1), highest power first
        return self.times_s.tolist(), [tuple(col) for col in c.T.tolist()]

    def evaluate(self, t_s: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Unwrapped yaw (rad) and yaw rate (rad/s) at times `t_s` (any shape)."""
        t = np.asarray(t_s, dtype=float)
        knots, polys = self._poly
        c = np.array(polys).T  # (4, M-1)
        clamped = np.clip(t, knots[0], knots[-1])
        k = np.clip(np.searchsorted(self.times_s, clamped, side="right") - 1, 0, c.shape[1] - 1)
        s = clamped - self.times_s[k]
        yaw = ((c[0][k] * s + c[1][k]) * s + c[2][k]) * s + c[3][k]
        rate = (3.0 * c[0][k] * s + 2.0 * c[1][k]) * s + c[2][k]
        return yaw, np.where((t >= knots[0]) & (t <= knots[-1]), rate, 0.0)

    def at(self, t_s: float) -> tuple[float, float]:
        """Plain-float (yaw_rad, yaw_rate_rad_s) at one time; held outside the keyframes."""
        knots, polys = self._poly
        inside = knots[0] <= t_s <= knots[-1]
        t = t_s if inside else (knots[0] if t_s < knots[0] else knots[-1])
        k = bisect.bisect_right(knots, t) - 1
        k = 0 if k < 0 else (len(polys) - 1 if k >= len(polys) else k)
        a, b, c, d = polys[k]
        s = t - knots[k]
        return ((a * s + b) * s + c) * s + d, ((3.0 * a * s + 2.0 * b) * s + c) if inside else 0.0


@dataclass(frozen=True)
class PlanMetrics:
    """Summary of a plan; peaks are exact (polynomial extrema), not sampled.

    Units: s, m, m²/s³ (energy ∫‖a‖²dt), m/s, m/s², degrees. Vertical quantities are
    absolute values of the down component.
    """

    segment_count: int
    waypoint_count: int
    duration_s: float
    path_length_m: float
    energy_m2_s3: float
    peak_horizontal_speed_m_s: float
    peak_vertical_speed_m_s: float
    peak_horizontal_acceleration_m_s2: float
    peak_vertical_acceleration_m_s2: float
    peak_tilt_deg: float

    def margins(self, limits: Limits) -> dict[str, tuple[float, float, float]]:
        """{limit name: (peak, limit, margin = limit − peak)}; a margin is never negative
        for a compiled plan (up to floating-point rounding)."""
        pairs = {
            "horizontal_speed_m_s": (self.peak_horizontal_speed_m_s, limits.horizontal_speed_m_s),
            "vertical_speed_m_s": (self.peak_vertical_speed_m_s, limits.vertical_speed_m_s),
            "horizontal_acceleration_m_s2": (self.peak_horizontal_acceleration_m_s2,
                                             limits.effective_horizontal_acceleration_m_s2),
            "vertical_acceleration_m_s2": (self.peak_vertical_acceleration_m_s2,
                                           limits.vertical_acceleration_m_s2),
            "tilt_deg": (self.peak_tilt_deg, limits.tilt_max_deg),
        }
        return {name: (peak, limit, limit - peak) for name, (peak, limit) in pairs.items()}


class PlanSetpoint(NamedTuple):
    """One setpoint in plain floats: NED metres, m/s, m/s²; yaw in [-π, π), rate rad/s."""

    time_s: float
    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    acceleration_ned_m_s2: tuple[float, float, float]
    yaw_rad: float
    yaw_rate_rad_s: float


class PlanSamples(NamedTuple):
    """Plan sampled at `time_s` `(M,)`: `(M, 3)` NED arrays and `(M,)` wrapped yaw (rad)."""

    time_s: NDArray[np.float64]
    position_ned_m: NDArray[np.float64]
    velocity_ned_m_s: NDArray[np.float64]
    acceleration_ned_m_s2: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]


class GainSchedule(NamedTuple):
    """Optimal-law gains sampled at `time_s` `(M,)`: segment index, time-to-go to the
    segment's end (s), A_v (1/s) and A_z (1/s²)."""

    time_s: NDArray[np.float64]
    segment: NDArray[np.intp]
    time_to_go_s: NDArray[np.float64]
    a_v: NDArray[np.float64]
    a_z: NDArray[np.float64]


def sample_times(duration_s: float, rate_hz: float) -> NDArray[np.float64]:
    """0, 1/rate, 2/rate, … up to the duration, plus the end time itself."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate must be positive, not {rate_hz!r}")
    n = int(math.floor(duration_s * rate_hz + 1e-9)) + 1
    t = np.minimum(np.arange(n) / rate_hz, duration_s)
    if duration_s - t[-1] > 1e-9:
        t = np.append(t, duration_s)
    else:  # a tick within a nanosecond of the end is the end
        t[-1] = duration_s
    return t


@dataclass(frozen=True, eq=False, repr=False)
class Plan:
    """A compiled mission. `trajectory` is local NED metres from `home`, time from 0.

    waypoints_ned_m `(N, 3)`, waypoint_times_s `(N,)` arrival times, waypoint_hold_s `(N,)`,
    waypoint_yaw_deg `(N,)` (NaN = face the direction of travel), waypoint_source_seq.
    """

    home: GeodeticPoint
    trajectory: PiecewiseQuintic
    waypoints_ned_m: NDArray[np.float64]
    waypoint_times_s: NDArray[np.float64]
    waypoint_hold_s: NDArray[np.float64]
    waypoint_yaw_deg: NDArray[np.float64]
    waypoint_source_seq: tuple[int | None, ...]
    yaw: YawSchedule
    limits: Limits
    weights: Weights
    metrics: PlanMetrics
    stream_rate_hz: float = 50.0
    end_action: EndAction = EndAction.HOLD
    name: str = "mission"
    source: str | None = None
    autopilot: int | None = None
    items: tuple[MissionItem, ...] = ()
    not_flown: tuple[NotFlown, ...] = ()
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()

    def __repr__(self) -> str:
        return (f"Plan(name={self.name!r}, segments={self.segment_count}, "
                f"waypoints={len(self.waypoints_ned_m)}, duration_s={self.duration_s:.3f})")

    @property
    def duration_s(self) -> float:
        return self.trajectory.duration_s

    @property
    def segment_count(self) -> int:
        return self.trajectory.segment_count

    # --- vectorised evaluation ------------------------------------------------------------
    def evaluate(self, t_s: ArrayLike, derivative: int = 0, outside: Outside = "raise") -> NDArray[np.float64]:
        """Position (0), velocity (1), acceleration (2) or jerk (3), shape `t.shape + (3,)`.

        Outside [0, duration] raise ValueError or hold the end state (derivatives zero).
        """
        if not 0 <= derivative <= 3:
            raise ValueError("derivative must be 0..3")
        return self.trajectory.evaluate(t_s, derivative, outside)

    def yaw_at(self, t_s: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Wrapped yaw in [-π, π) and yaw rate (rad/s) at times `t_s`."""
        yaw, rate = self.yaw.evaluate(t_s)
        return wrap_angle_rad(yaw), rate

    def sample(self, rate_hz: float | None = None) -> PlanSamples:
        """The plan at `rate_hz` (default: the stream rate), including the end time."""
        t = sample_times(self.duration_s, rate_hz or self.stream_rate_hz)
        return PlanSamples(t, self.evaluate(t, 0), self.evaluate(t, 1), self.evaluate(t, 2),
                           self.yaw_at(t)[0])

    @cached_property
    def frames(self) -> SegmentFrames:
        """Per-segment local frames (see mavplan.trajectory.frames)."""
        b = self.trajectory.breakpoints_s
        return segment_frames(self.evaluate(b[:-1]), self.evaluate(b[1:]))

    def tracking_error_local(self, t_s: ArrayLike, position_ned_m: ArrayLike) -> NDArray[np.float64]:
        """Position error (actual − reference) `(..., 3)` in the local frame of the segment
        flown at each time: X along track (horizontal), Y up, Z lateral (right of travel), m."""
        t = np.asarray(t_s, dtype=float)
        error = np.asarray(position_ned_m, dtype=float) - self.evaluate(t, 0, outside="hold")
        return self.frames.vectors_to_local(self.trajectory.segment_index(t), error)

    @cached_property
    def acceleration_profile(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The optimal acceleration at the stream rate, `(M,)` times and `(M, 3)` NED m/s²:
        on the reference the error is zero, so the law's output is the reference's."""
        t = sample_times(self.duration_s, self.stream_rate_hz)
        return t, self.evaluate(t, 2)

    @cached_property
    def gain_schedule(self) -> GainSchedule:
        """A_v, A_z at the stream rate, time-to-go measured to each segment's end."""
        t = sample_times(self.duration_s, self.stream_rate_hz)
        k = self.trajectory.segment_index(t)
        tau = self.trajectory.breakpoints_s[k + 1] - t
        w = self.weights
        g = gains(tau, w.c1, w.c2, w.c3, min_time_to_go_s=self.min_time_to_go_s)
        return GainSchedule(t, k, tau, g.a_v, g.a_z)

    @property
    def min_time_to_go_s(self) -> float:
        """Floor on time-to-go for the law: one stream period (hard-constraint gains grow
        as 1/τ²)."""
        return 1.0 / self.stream_rate_hz

    # --- fast scalar path (streamer, 50 Hz) --------------------------------------------------
    @cached_property
    def _scalar(self) -> tuple[list[float], list[list[list[float]]], list[tuple[float, float, float]]]:
        """Breakpoints, per-segment [axis][6] coefficients, segment end points (plain floats)."""
        c = self.trajectory.coefficients
        ends = self.evaluate(self.trajectory.breakpoints_s[1:])
        return (self.trajectory.breakpoints_s.tolist(), np.transpose(c, (1, 2, 0)).tolist(),
                [tuple(p) for p in ends.tolist()])

    def _state(self, t_s: float, outside: Outside) -> tuple[int, float, list[float], list[float],
                                                            list[float], bool]:
        breaks, coef, _ = self._scalar
        start, end = breaks[0], breaks[-1]
        held = False
        if not start <= t_s <= end:  # also catches NaN
            if outside == "raise" or t_s != t_s:
                raise ValueError(f"time {t_s!r} outside the plan [{start:g}, {end:g}] s")
            if outside != "hold":
                raise ValueError(f"outside must be 'raise' or 'hold', not {outside!r}")
            held = True
            t_s = start if t_s < start else end
        k = bisect.bisect_right(breaks, t_s) - 1
        k = 0 if k < 0 else (len(coef) - 1 if k >= len(coef) else k)
        s = t_s - breaks[k]
        pos, vel, acc = [], [], []
        for c0, c1, c2, c3, c4, c5 in coef[k]:
            pos.append(((((c0 * s + c1) * s + c2) * s + c3) * s + c4) * s + c5)
            if held:
                vel.append(0.0)
                acc.append(0.0)
            else:
                vel.append((((5.0 * c0 * s + 4.0 * c1) * s + 3.0 * c2) * s + 2.0 * c3) * s + c4)
                acc.append(((20.0 * c0 * s + 12.0 * c1) * s + 6.0 * c2) * s + 2.0 * c3)
        return k, t_s, pos, vel, acc, held

    def setpoint_at(self, t_s: float, outside: Outside = "raise") -> PlanSetpoint:
        """Position, velocity, acceleration (NED) and yaw at one time, in plain floats
        (bisect + Horner, no numpy): the streamer's per-tick call."""
        _, t_eval, pos, vel, acc, held = self._state(t_s, outside)
        yaw, rate = self.yaw.at(t_eval)
        yaw = (yaw + math.pi) % (2.0 * math.pi) - math.pi
        return PlanSetpoint(t_s, (pos[0], pos[1], pos[2]), (vel[0], vel[1], vel[2]),
                            (acc[0], acc[1], acc[2]), yaw, 0.0 if held else rate)

    def guidance_acceleration(self, t_s: float, position_ned_m: tuple[float, float, float],
                              velocity_ned_m_s: tuple[float, float, float], *,
                              time_to_go: TimeToGo = "schedule",
                              outside: Outside = "hold") -> tuple[float, float, float]:
        """Reference acceleration plus the optimal-law correction, NED m/s², plain floats:
        a = a_ref − A_v·(v − v_ref) − A_z·(p − p_ref), gains from the plan's weights.

        `time_to_go`: "schedule" uses t_f − t of the current segment (exact); "range" uses
        eq (32), range to the segment's end point over the closing speed, falling back to
        the schedule when not closing. Time-to-go is floored at `min_time_to_go_s`.
        """
        k, t_eval, pos, vel, acc, _ = self._state(t_s, outside)
        breaks, _, ends = self._scalar
        tau = breaks[k + 1] - t_eval
        if time_to_go == "range":
            rel = [ends[k][i] - position_ned_m[i] for i in range(3)]
            rng = math.sqrt(rel[0] ** 2 + rel[1] ** 2 + rel[2] ** 2)
            closing = (rel[0] * velocity_ned_m_s[0] + rel[1] * velocity_ned_m_s[1]
                       + rel[2] * velocity_ned_m_s[2])
            if rng > 0.0 and closing > 1e-3 * rng:
                tau = rng * rng / closing
        elif time_to_go != "schedule":
            raise ValueError(f"time_to_go must be 'schedule' or 'range', not {time_to_go!r}")
        w1, w2 = self._inverse_weights
        a_v, a_z = gains_scalar(tau, w1, w2, self.min_time_to_go_s)
        return tuple(acc[i] - a_v * (velocity_ned_m_s[i] - vel[i]) - a_z * (position_ned_m[i] - pos[i])
                     for i in range(3))  # type: ignore[return-value]

    @cached_property
    def _inverse_weights(self) -> tuple[float, float]:
        return inverse_weights(self.weights.c1, self.weights.c2, self.weights.c3)


# --- file format -------------------------------------------------------------------------

PLAN_FORMAT = "mavplan.plan"
PLAN_VERSION = 1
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
    """The plan as version-1 JSON text (see the module docstring)."""
    from mavplan import __version__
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
    }
    return json.dumps(doc, allow_nan=False, separators=(",", ":")) + "\n"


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


MAX_PLAN_DURATION_S = 86_400.0     # a day: longer than any multicopter flight
_WAYPOINT_TOLERANCE_M = 1e-3
_SANE_POSITION_M = 1e6             # beyond any mission (missions stay within 100 km)
_SANE_DERIVATIVE = 1e4             # m/s, m/s²


def check_trajectory(plan: Plan) -> None:
    """ValueError unless the trajectory is the one its waypoints describe: it rests at
    every waypoint from its arrival time to the end of its hold, ends at the last one, and
    its positions, velocities and accelerations are finite and of a sane size.

    A plan file is JSON anyone can edit; without this a damaged coefficient or breakpoint
    would load and stream infinite or absurd setpoints (or a year-long sample table)."""
    duration = plan.duration_s
    times, holds = plan.waypoint_times_s, plan.waypoint_hold_s
    if not 0 < duration <= MAX_PLAN_DURATION_S:
        raise ValueError(f"trajectory: duration {duration:g} s outside (0, {MAX_PLAN_DURATION_S:g}]")
    if np.any(holds < 0) or np.any(np.diff(times) < 0):
        raise ValueError("waypoints: times must increase and holds be ≥ 0")
    if abs(times[-1] + holds[-1] - duration) > 1e-6 * max(1.0, duration):
        raise ValueError(f"trajectory: duration {duration:g} s does not end at the last "
                         f"waypoint's time plus hold ({times[-1] + holds[-1]:g} s)")
    probe = np.concatenate([times, times + holds, sample_times(duration, 1.0)])
    if np.any(probe < 0) or np.any(probe > duration * (1 + 1e-12)):
        raise ValueError("waypoints: time outside the trajectory")
    probe = np.clip(probe, 0.0, duration)
    with np.errstate(all="ignore"):
        values = [plan.evaluate(probe, k) for k in range(3)]
    for k, (what, bound) in enumerate((("position", _SANE_POSITION_M), ("velocity", _SANE_DERIVATIVE),
                                       ("acceleration", _SANE_DERIVATIVE))):
        if not np.all(np.abs(values[k]) <= bound):   # NaN fails too
            raise ValueError(f"trajectory: {what} not finite or beyond {bound:g}")
    _check_continuity(plan.trajectory)
    n = len(times)
    off = np.maximum(np.abs(values[0][:n] - plan.waypoints_ned_m).max(axis=1),
                     np.abs(values[0][n:2 * n] - plan.waypoints_ned_m).max(axis=1))
    worst = int(np.argmax(off))
    if off[worst] > _WAYPOINT_TOLERANCE_M:
        raise ValueError(f"trajectory: misses waypoint {worst} by {off[worst]:.3g} m "
                         "(coefficients do not match the waypoints)")


def _check_continuity(trajectory: PiecewiseQuintic) -> None:
    """ValueError unless position, velocity and acceleration are continuous at every
    junction and the end (C2, as compiled): each segment's end state, from its own
    coefficients, meets the next segment's start state."""
    c, h = trajectory.coefficients, np.diff(trajectory.breakpoints_s)[:, None]
    with np.errstate(all="ignore"):
        end = [sum(c[m] * h ** (5 - m) for m in range(6)),
               sum((5 - m) * c[m] * h ** (4 - m) for m in range(5)),
               sum((5 - m) * (4 - m) * c[m] * h ** (3 - m) for m in range(4))]
    start = [c[5], c[4], 2.0 * c[3]]
    for k, (what, tolerance) in enumerate((("position", 1e-3), ("velocity", 1e-3),
                                           ("acceleration", 1e-2))):
        jump = np.abs(end[k][:-1] - start[k][1:])
        if not np.all(jump <= tolerance * np.maximum(1.0, np.abs(start[k][1:]))):
            segment = int(np.argmax(np.nan_to_num(jump, nan=np.inf).max(axis=1)))
            raise ValueError(f"trajectory: {what} jumps between segments {segment} and "
                             f"{segment + 1} (coefficients do not join up)")
        if not np.all(np.isfinite(end[k])):
            raise ValueError(f"trajectory: {what} not finite at a segment end")


def _plan_from_doc(doc: dict) -> Plan:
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
    )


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
        cut = error.pos >= len(text.rstrip()) - 1 or error.msg.startswith("Unterminated string")
        what = "truncated" if cut else "not valid JSON"
        raise InputError(path, f"plan file {what} (line {error.lineno} column {error.colno}: "
                               f"{error.msg})") from None
    except RecursionError:
        raise InputError(path, "not a plan file (JSON nested too deeply)") from None
    if not isinstance(doc, dict) or doc.get("format") != PLAN_FORMAT:
        raise InputError(path, f'not a mavplan plan file (expected "format": "{PLAN_FORMAT}")')
    version = doc.get("version")
    if version != PLAN_VERSION or isinstance(version, bool):
        raise InputError(path, f"unsupported plan file version {version!r} "
                               f"(this mavplan reads version {PLAN_VERSION})")
    try:
        plan = _plan_from_doc(doc)
        check_trajectory(plan)
        return plan
    except KeyError as error:
        raise InputError(path, f"bad plan file: missing field {error.args[0]!r}") from None
    except (TypeError, ValueError, AttributeError) as error:
        raise InputError(path, f"bad plan file: {error}") from None

"""Planned against flown: time alignment, tracking error, waypoint miss distance, acceleration.

Alignment (where plan time 0 falls in the log):
- "setpoints": the log holds the SET_POSITION_TARGET_LOCAL_NED stream `mavplan fly` sent. Their
  `time_boot_ms` is the vehicle clock and their positions are the plan's reference plus the
  plan-home offset in the vehicle's local frame; the start time minimising the spread of
  (setpoint − plan(t − start)) gives both the start and the offset exactly. The flown track is
  then LOCAL_POSITION_NED on the same vehicle clock, as `fly`'s own summary measures it.
  `fly` may have re-timed the plan to fit its vehicle (uniformly slower, same path): the
  setpoints then trace the path α× slower. Plan time against the distance travelled along
  the path has slope 1/α (`_time_scale`); start and α are then refined together, and the
  flight is compared with the plan re-timed by α, as `fly` flew and measured it.
- "track fit" otherwise (e.g. a mission flown in AUTO): the flown GLOBAL_POSITION_INT track,
  in NED metres from the plan's home (heights above the vehicle's home), is slid along time to
  minimise the mean squared distance to the plan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize, minimize_scalar

# The same measures `mavplan fly` reports at the end of a flight, so the two agree.
from mavplan.report.measures import rms, tracking_errors, waypoint_misses
from mavplan.mission.geodesy import geodetic_to_ned
from mavplan.plan import sample_times
from mavplan.plan_retime import retime_plan
from mavplan.report.flight import Flight

POSITION_IGNORED = 0b111  # type_mask bits: x, y, z ignored


@dataclass(frozen=True)
class PlanComparison:
    """Arrays over the flown samples inside the plan's time span (k,):
    plan_t_s, flown_ned_m (k, 3) in the plan's frame, error_m; accel_* over all samples."""

    name: str
    duration_s: float
    alignment: str
    t0_s: float                    # report time (s since the log's start) of plan time 0
    plan_t_s: np.ndarray
    flown_ned_m: np.ndarray
    error_m: np.ndarray
    waypoint_miss_m: tuple[float, ...]
    accel_t_s: np.ndarray          # plan time
    accel_flown_m_s2: np.ndarray   # (m, 3) from differentiated velocity
    time_scale: float = 1.0        # the plan was flown this many times slower (fly's re-time)
    fences: tuple[dict[str, Any], ...] = ()  # per fence: flown and certified clearance

    def summary(self) -> dict[str, Any]:
        e = self.error_m
        return {"fences": list(self.fences),"name": self.name, "duration_s": self.duration_s, "alignment": self.alignment,
                "t0_s": self.t0_s, "time_scale": self.time_scale, "samples": int(e.size),
                "rms_tracking_error_m": rms(e),
                "max_tracking_error_m": float(e.max()) if e.size else math.nan,
                "waypoint_miss_m": list(self.waypoint_miss_m),
                "max_waypoint_miss_m": max((m for m in self.waypoint_miss_m
                                            if math.isfinite(m)), default=math.nan)}


def _best_start(cost: Any, lo: float, hi: float, step: float, coarse: Any = None) -> float:
    """Minimise cost(start) over [lo, hi]: grid search (with the cheaper `coarse` cost if
    given), then a bounded scalar refinement around the best grid point."""
    grid = np.arange(lo, hi + step, step)
    values = np.array([(coarse or cost)(s) for s in grid])
    k = int(np.argmin(values))
    result = minimize_scalar(cost, bounds=(grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]),
                             method="bounded", options={"xatol": 1e-4})
    return float(result.x) if result.fun <= cost(float(grid[k])) else float(grid[k])


def _setpoint_alignment(flight: Flight, plan: Any) -> tuple[float, np.ndarray, float] | None:
    """(start on the vehicle clock s, plan-home offset in the vehicle's local NED, time scale
    α ≥ 1) or None."""
    sp = flight.setpoints
    if sp is None:
        return None
    t = sp[:, 0]
    pos = sp[:, 1:4]
    duration = plan.duration_s
    every = max(1, t.size // 500)

    def spread(start: float, scale: float = 1.0, every: int = 1) -> float:
        residual = pos[::every] - plan.evaluate((t[::every] - start) / scale, 0, outside="hold")
        return float(np.mean(np.sum((residual - np.median(residual, axis=0)) ** 2, axis=1)))

    scale = _time_scale(t, pos, plan)
    if scale is None:
        span = max(duration, t[-1] - t[0])
        start = _best_start(spread, t[0] - span, t[-1], max(span / 400, 0.02),
                            coarse=lambda s: spread(s, 1.0, every))
        scale = 1.0
    else:
        start, scale = scale
        result = minimize(lambda x: spread(x[0], x[1]), [start, scale], method="Nelder-Mead",
                          options={"xatol": 1e-7, "fatol": 1e-12, "maxiter": 400})
        if result.fun <= spread(start, scale):
            start, scale = float(result.x[0]), float(result.x[1])
    offset = np.median(pos - plan.evaluate((t - start) / scale, 0, outside="hold"), axis=0)
    return start, offset, scale


def _time_scale(t: np.ndarray, pos: np.ndarray, plan: Any,
                min_speed_m_s: float = 0.5) -> tuple[float, float] | None:
    """(start, α) from the setpoints when they trace the plan's path α× slower than planned
    (α > 1.001), else None: where the setpoints move (≥ `min_speed_m_s`), the plan time at
    their distance along the path is (t − start)/α, a straight-line fit."""
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(step)])
    dt = np.diff(t)
    # Speed over the step into each sample (0 where two setpoints share a time stamp).
    speed = np.concatenate([[0.0], np.divide(step, dt, out=np.zeros_like(step), where=dt > 0)])
    tau = sample_times(plan.duration_s, 50.0)
    along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(plan.evaluate(tau, 0),
                                                                       axis=0), axis=1))])
    rising = np.concatenate([[True], np.diff(along) > 0])   # holds: one point stands for them
    moving = (speed >= min_speed_m_s) & (travelled < along[-1])
    if np.count_nonzero(moving) < 10:
        return None
    plan_t = np.interp(travelled[moving], along[rising], tau[rising])
    slope, intercept = np.polyfit(t[moving], plan_t, 1)
    if not (slope > 0 and 1.0 / slope > 1.001):
        return None
    return -intercept / slope, 1.0 / slope


def _flown_in_plan_frame(flight: Flight, plan: Any) -> tuple[np.ndarray, np.ndarray]:
    """(t_s log time, (k, 3) NED from the plan's home, down = −height above vehicle home)."""
    track = flight.track
    if track.geodetic is None:
        return track.t_s, track.position_ned_m
    n, e, _ = geodetic_to_ned(track.geodetic[:, 0], track.geodetic[:, 1], track.geodetic[:, 2],
                              plan.home)
    return track.t_s, np.stack([n, e, -track.altitude_rel_m], axis=1)


def _interp(t_query: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t_query, t, values[:, i]) for i in range(values.shape[1])], axis=1)


def compare_with_plan(flight: Flight, plan: Any) -> PlanComparison:
    aligned = _setpoint_alignment(flight, plan)
    scale = 1.0
    if aligned is not None and flight.local is not None:
        start, offset, scale = aligned
        plan = retime_plan(plan, scale)
        vt, vpos, vvel = flight.local
        plan_t = vt - start
        flown = vpos - offset
        velocity = vvel
        t0 = flight.vehicle_to_report_s(start)
        how = "setpoints (vehicle clock)" + (f", plan re-timed ×{scale:.3f}" if scale > 1 else "")
    else:
        t, flown = _flown_in_plan_frame(flight, plan)
        velocity = flight.track.velocity_ned_m_s
        if t.size < 2:
            raise_empty = np.zeros(0)
            return PlanComparison(plan.name, plan.duration_s, "none (no track)", math.nan,
                                  raise_empty, np.zeros((0, 3)), raise_empty,
                                  tuple(math.inf for _ in plan.waypoint_times_s), raise_empty,
                                  np.zeros((0, 3)))
        tau = np.linspace(0.0, plan.duration_s, max(int(plan.duration_s * 5), 50))
        ref = plan.evaluate(tau, 0)

        def cost(start: float) -> float:
            return float(np.mean(np.sum((_interp(start + tau, t, flown) - ref) ** 2, axis=1)))

        t0 = _best_start(cost, t[0] - plan.duration_s, t[-1], 0.5)
        plan_t = t - t0
        how = "track fit"
    inside = (plan_t >= 0) & (plan_t <= plan.duration_s)
    errors = tracking_errors(plan_t[inside], flown[inside], lambda ts: plan.evaluate(ts, 0))
    mission = plan.mission_waypoint_index   # the pilot's waypoints, not the knots
    misses = waypoint_misses(plan_t, flown, plan.waypoints_ned_m[mission],
                             plan.waypoint_times_s[mission])
    accel = (np.gradient(velocity, plan_t, axis=0) if plan_t.size > 2
             else np.zeros((plan_t.size, 3)))
    return PlanComparison(plan.name, plan.duration_s, how, t0, plan_t[inside], flown[inside],
                          errors, misses, plan_t, accel, scale, flown_fences(plan, plan_t, flown))


def flown_fences(plan: Any, plan_t: np.ndarray, flown_ned_m: np.ndarray) -> tuple[dict, ...]:
    """How close the whole flown track (take-off and landing included) came to each of the
    plan's fences, beside what the plan was certified to keep: one dict per fence."""
    from mavplan.certify import track_clearances

    flown = track_clearances(plan.airspace, plan_t, flown_ned_m)
    certified = {(f.kind, f.label): f.clearance_m for f in
                 (plan.certificate.fences if plan.certificate is not None else ())}
    return tuple({"fence": f.label, "kind": f.kind, "inclusion": f.inclusion,
                  "flown_clearance_m": f.clearance_m, "at_plan_time_s": f.time_s,
                  "certified_clearance_m": certified.get((f.kind, f.label), math.nan),
                  "required_m": f.required_m} for f in flown)


def plan_plots(flight: Flight, plan: Any, comparison: PlanComparison) -> dict[str, bytes]:
    """PNGs: plan_track, tracking_error, waypoint_miss, acceleration (against the plan as
    flown: re-timed by `comparison.time_scale`)."""
    from matplotlib.figure import Figure

    from mavplan.report.plots import png_bytes

    plan = retime_plan(plan, comparison.time_scale)

    samples = plan.sample(10.0)
    out: dict[str, bytes] = {}
    fig = Figure(figsize=(7, 6))
    ax = fig.add_subplot()
    ax.plot(samples.position_ned_m[:, 1], samples.position_ned_m[:, 0], "--", color="tab:orange",
            label="planned")
    ax.plot(plan.waypoints_ned_m[:, 1], plan.waypoints_ned_m[:, 0], "s", mfc="none",
            color="tab:orange", label="waypoints")
    f = comparison.flown_ned_m
    ax.plot(f[:, 1], f[:, 0], color="tab:blue", label="flown")
    ax.set_xlabel("east of plan home [m]")
    ax.set_ylabel("north of plan home [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Planned against flown ({comparison.alignment})")
    out["plan_track"] = png_bytes(fig, (0.12, 0.97, 0.93, 0.09))

    fig = Figure(figsize=(9, 4))
    ax = fig.add_subplot()
    ax.plot(comparison.plan_t_s, comparison.error_m, color="tab:red")
    for t in plan.waypoint_times_s:
        ax.axvline(t, color="k", lw=0.4, alpha=0.4)
    ax.set_xlabel("plan time [s] (thin lines: waypoint times)")
    ax.set_ylabel("tracking error [m]")
    ax.grid(True, alpha=0.3)
    ax.set_title("Distance from the planned position at the same plan time")
    out["tracking_error"] = png_bytes(fig, (0.08, 0.98, 0.9, 0.13))

    fig = Figure(figsize=(9, 4))
    ax = fig.add_subplot()
    miss = np.array([m if math.isfinite(m) else np.nan for m in comparison.waypoint_miss_m])
    ax.bar(np.arange(miss.size), np.nan_to_num(miss), color="tab:purple")
    ax.set_xticks(np.arange(miss.size))
    ax.set_xlabel("waypoint")
    ax.set_ylabel("closest approach [m]")
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_title("Miss distance at each waypoint (missing bar: not reached)")
    out["waypoint_miss"] = png_bytes(fig, (0.08, 0.98, 0.9, 0.13))

    fig = Figure(figsize=(9, 5))
    ax_h, ax_v = fig.subplots(2, 1, sharex=True)
    pt, pa = plan.acceleration_profile
    keep = (comparison.accel_t_s >= 0) & (comparison.accel_t_s <= plan.duration_s)
    fa = comparison.accel_flown_m_s2[keep]
    ft = comparison.accel_t_s[keep]
    ax_h.plot(pt, np.hypot(pa[:, 0], pa[:, 1]), color="tab:orange", label="plan")
    ax_h.plot(ft, np.hypot(fa[:, 0], fa[:, 1]), color="tab:blue", lw=0.8, label="flown")
    ax_h.set_ylabel("horizontal |a| [m/s²]")
    ax_h.legend(fontsize=8)
    ax_v.plot(pt, -pa[:, 2], color="tab:orange")
    ax_v.plot(ft, -fa[:, 2], color="tab:blue", lw=0.8)
    ax_v.set_ylabel("vertical a (up) [m/s²]")
    ax_v.set_xlabel("plan time [s]")
    for ax in (ax_h, ax_v):
        ax.grid(True, alpha=0.3)
    ax_h.set_title("Acceleration: plan's optimal profile against flown (differentiated velocity)")
    out["acceleration"] = png_bytes(fig, (0.09, 0.98, 0.93, 0.1))
    return out

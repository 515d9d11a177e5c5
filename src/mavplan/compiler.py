"""Mission → Plan: the trajectory through the mission's waypoints, its yaw schedule and metrics.

`compile_mission` hands the waypoints, fixed speeds (as velocities along the path's
bisector), holds, limits and weights to `mavplan.trajectory.build.build_trajectory`,
then adds what the Plan needs beyond the trajectory:

Limits: `build_trajectory` returns only a trajectory that passed its exact check (polynomial
extrema of the final coefficients, `extrema.segment_maxima`), and its report carries those
exact peaks. That report is the single source of truth: `compile_mission` checks the
report's peaks against the mission's limits (cheap, `verify_limits(peaks=...)`) rather than
solving the extrema a second time. `verify_limits` without `peaks` is the independent exact
check for trajectories from elsewhere (e.g. `plan_from_trajectory`).

Yaw schedule: `mavplan.plan_yaw.yaw_schedule` (the direction of travel, given yaws held).

Metrics (`plan_metrics`): energy ∫‖a‖²dt exactly from the coefficients (the build report's,
when given); peaks exactly from polynomial extrema (`mavplan.trajectory.extrema`); path
length ∫‖v‖dt by Gauss–Legendre quadrature (4 × 16 nodes per segment). Sampling works on
the normalised-time coefficients of whole blocks of segments (one small matrix product
each), not through per-time segment lookups.
"""

from __future__ import annotations

import math
from dataclasses import replace
from itertools import chain
from pathlib import Path
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from mavplan.certify import Certificate, Corridors
from mavplan.errors import InfeasibleError, InputError
from mavplan.mission.model import Limits, Mission, Waypoint, waypoint_names
from mavplan.plan import MAX_PLAN_DURATION_S, Plan, PlanMetrics
from mavplan.plan_check import check_trajectory
from mavplan.plan_yaw import yaw_schedule
from mavplan.trajectory.extrema import QUANTITIES, limit_vector, segment_maxima
from mavplan.trajectory.piecewise import PiecewiseQuintic
from mavplan.trajectory.roots import poly_mul
from mavplan.trajectory.quintic import (acceleration_energy, local_to_tau, small_matmul,
                                        tau_energies)

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(16)
# Gauss–Legendre on 4 sub-intervals of τ ∈ [0, 1]: (64,) nodes, weights summing to 1.
_GL_TAU = (np.arange(4)[:, None] + 0.5 * (_GL_NODES[None, :] + 1.0)).ravel() / 4.0
_GL_TAU_WEIGHTS = np.tile(_GL_WEIGHTS, 4)[None, :] / 8.0
_GL_POWERS = _GL_TAU[:, None] ** np.arange(9)  # (64, 9) monomials at the nodes
_BLOCK = 4096  # segments per sampling block: working arrays stay in cache
Peaks = dict[str, tuple[float, int]]  # quantity name → (exact peak, trajectory segment)


def _waypoint_arrays(wps: Sequence[Waypoint]) -> NDArray[np.float64]:
    """`(N, 6)`: north, east, down (m), speed (m/s, NaN = free), hold (s), yaw (deg, NaN)."""
    nan = math.nan
    rows = ((w.position.north_m, w.position.east_m, w.position.down_m,
             nan if w.speed_m_s is None else w.speed_m_s, w.hold_s,
             nan if w.yaw_deg is None else w.yaw_deg) for w in wps)
    # One flat float buffer: cheaper than a list of tuples for np.array to walk.
    return np.fromiter(chain.from_iterable(rows), float, 6 * len(wps)).reshape(-1, 6)


SNAP_M = 1e-9   # waypoint coordinates closer to 0 than this are 0


def compile_mission(mission: Mission, *, max_duration_s: float = MAX_PLAN_DURATION_S) -> Plan:
    """Compile `mission` into a Plan whose every limit holds and whose airspace certificate
    (fences, corridors: `mavplan.certify`) holds, repaired where needed (`mavplan.repair`).

    Raises InfeasibleError naming the segment (with the waypoints' source items) and the
    limit, or the leg and the fence or corridor no repair can meet; InputError for a mission
    with nothing to fly, a waypoint or straight leg that itself violates a fence, or a flight
    longer than `max_duration_s` (default: the longest plan a plan file holds; benchmarks of
    very long synthetic missions pass math.inf).
    """
    from mavplan.repair import fit_to_airspace

    source = mission.source_path
    wps = mission.waypoints
    if not wps:
        raise InputError(source, "no waypoints to fly", item="mission")
    table = _waypoint_arrays(wps)
    positions, holds = table[:, :3], table[:, 4]
    if not np.all(np.isfinite(positions)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(positions), axis=1))[0])
        raise InputError(source, "waypoint position is not finite", item=waypoint_names(wps)[bad])
    if len(wps) == 1 and holds[0] <= 0:
        raise InputError(source, "the mission has only its take-off point: no path to fly",
                         item=waypoint_names(wps)[0])
    least_s = _least_duration_s(positions, holds, mission.limits)
    if least_s > max_duration_s:   # before the expensive work, which could only confirm it
        raise InputError(source, _too_long(least_s, float(holds.sum()), len(wps), max_duration_s,
                                           at_least=True), item="mission")
    built: dict[str, object] = {}

    def build(waypoints: Sequence[Waypoint], leg_of_motion: NDArray[np.intp]):
        trajectory, report, peaks, work_table = _build(mission, waypoints, leg_of_motion)
        built.update(peaks=peaks, table=work_table)
        return trajectory, report

    try:
        fitted = fit_to_airspace(mission, build, source)
    except InfeasibleError as error:
        if error.limit == "airspace":
            raise
        raise _located(error, mission) from None
    except ValueError as error:  # malformed arrays: a mission the model should not allow
        raise InputError(source, str(error), item="mission") from None
    trajectory, report = fitted.trajectory, fitted.report
    if trajectory.duration_s > max_duration_s:   # load_plan would refuse the file
        raise InputError(source, _too_long(trajectory.duration_s, float(holds.sum()), len(wps),
                                           max_duration_s), item="mission")
    plan = _plan(mission, trajectory, report.waypoint_times_s, built["table"], built["peaks"],
                 report.energy_m2_s3, waypoints=fitted.waypoints, tau=fitted.tau_coefficients,
                 certificate=fitted.certificate, corridors=fitted.corridors)
    # The checks load_plan makes (C2 joins, waypoints met, sane values), so nothing is written
    # that fly would refuse; a plan longer than a plan file holds (max_duration_s beyond it,
    # for benchmarks) cannot be written anyway.
    if plan.duration_s <= MAX_PLAN_DURATION_S:
        try:
            check_trajectory(plan)
        except ValueError as error:
            raise InfeasibleError(f"compiled plan failed its own check: {error}") from None
    return plan


def _build(mission: Mission, wps: Sequence[Waypoint], leg_of_motion: NDArray[np.intp]):
    """build_trajectory through `wps` (the mission's waypoints, perhaps with knots) and the
    exact check of its limits; limit errors name the mission's leg (`leg_of_motion`)."""
    from mavplan.trajectory.junctions import bisector_velocities
    from mavplan.trajectory.build import build_trajectory

    table = _waypoint_arrays(wps)
    positions, speeds, holds = table[:, :3], table[:, 3], table[:, 4]
    # Sub-nanometre offsets are the same mission as exact zeros, but their squares (~1e-300)
    # underflow into noise that the exact-extrema root isolation splits without end.
    positions[np.abs(positions) < SNAP_M] = 0.0
    try:
        # No fixed speed: nothing to orient (build_trajectory takes None as all free).
        velocities = bisector_velocities(positions, speeds) if np.isfinite(speeds).any() else None
        trajectory, report = build_trajectory(positions, velocities, holds, mission.limits,
                                              c3=mission.weights.c3)
        # The report's peaks are the exact extrema of this very trajectory (module docstring).
        peaks = verify_limits(trajectory, mission.limits, report.motion_segment_index,
                              peaks={name: (p.value, p.segment) for name, p in report.peaks.items()})
    except InfeasibleError as error:
        seg = error.segment
        if seg is not None and 0 <= seg < leg_of_motion.size:
            seg = int(leg_of_motion[seg])
        raise InfeasibleError(str(error), segment=seg, limit=error.limit) from None
    return trajectory, report, peaks, table


def _least_duration_s(positions: NDArray[np.float64], holds: NDArray[np.float64],
                      limits: Limits) -> float:
    """A lower bound of any plan's duration: the holds, plus the straight horizontal and
    vertical distances between the waypoints `(N, 3)` at the speed limits (each is a bound
    the plan keeps everywhere, and no path is shorter than the straight legs)."""
    legs = np.diff(positions, axis=0)
    horizontal_s = float(np.hypot(legs[:, 0], legs[:, 1]).sum()) / limits.horizontal_speed_m_s
    vertical_s = float(np.abs(legs[:, 2]).sum()) / limits.vertical_speed_m_s
    return max(horizontal_s, vertical_s) + float(holds.sum())


def _too_long(duration_s: float, holds_s: float, waypoint_count: int, max_duration_s: float,
              at_least: bool = False) -> str:
    """Why a flight is longer than a plan may be, naming what makes it long."""
    moving_s = duration_s - holds_s
    last = f"at least {duration_s:.6g} s" if at_least else f"{duration_s:.6g} s"
    what = (f"the flight would last {last}, more than a day ({max_duration_s:.0f} s)"
            if max_duration_s == MAX_PLAN_DURATION_S else
            f"the flight would last {last}, more than {max_duration_s:.6g} s")
    if holds_s > moving_s:
        return f"{what}: its holds add up to {holds_s:.6g} s; shorten them"
    held = f" and holds of {holds_s:.6g} s" if holds_s > 0 else ""
    return (f"{what}: flying its {waypoint_count} waypoints takes {'at least ' * at_least}"
            f"{moving_s:.6g} s at these limits{held}; split the mission or raise the speed limits")


def plan_from_trajectory(mission: Mission, trajectory: PiecewiseQuintic,
                         waypoint_times_s: NDArray[np.float64], peaks: Peaks | None = None) -> Plan:
    """The Plan of `trajectory` flying `mission`'s waypoints, arriving at `waypoint_times_s`
    `(N,)`: yaw schedule, metrics (peaks solved exactly unless given), and the mission's
    metadata and items."""
    return _plan(mission, trajectory, waypoint_times_s, _waypoint_arrays(mission.waypoints), peaks)


def _plan(mission: Mission, trajectory: PiecewiseQuintic, waypoint_times_s: NDArray[np.float64],
          table: NDArray[np.float64], peaks: Peaks | None, energy_m2_s3: float | None = None, *,
          waypoints: Sequence[Waypoint] | None = None, tau: NDArray[np.float64] | None = None,
          certificate: Certificate | None = None, corridors: Corridors | None = None) -> Plan:
    wps = mission.waypoints if waypoints is None else waypoints
    positions, holds, yaw_deg = table[:, :3].copy(), table[:, 4].copy(), table[:, 5].copy()
    times = np.asarray(waypoint_times_s, dtype=float)
    source = mission.source_path
    # Path length and yaw both sample the normalised-time coefficients: convert once.
    if tau is None:
        tau = local_to_tau(trajectory.coefficients, trajectory.durations_s)
    metrics = plan_metrics(trajectory, len(wps), mission.limits, peaks, energy_m2_s3, tau)
    if certificate is not None:
        metrics = replace(metrics, **certificate_metrics(certificate))
    return Plan(home=mission.home, trajectory=trajectory, waypoints_ned_m=positions,
                waypoint_times_s=times, waypoint_hold_s=holds, waypoint_yaw_deg=yaw_deg,
                waypoint_source_seq=tuple(w.source_seq for w in wps),
                yaw=yaw_schedule(trajectory, times, holds, yaw_deg, tau_coefficients=tau),
                limits=mission.limits,
                weights=mission.weights, metrics=metrics,
                stream_rate_hz=float(mission.stream_rate_hz), end_action=mission.end_action,
                name=mission.name, source=None if source is None else str(source),
                autopilot=mission.autopilot, items=mission.items, not_flown=mission.not_flown,
                fence=mission.fence, rally=mission.rally, airspace=mission.airspace,
                certificate=certificate, corridors=corridors)


def _located(error: InfeasibleError, mission: Mission) -> InfeasibleError:
    """The same error with the mission file and the segment's source items named."""
    problem = str(error)
    prefix = ": ".join(p for p in ([f"segment {error.segment}"] if error.segment is not None else [])
                       + ([f"limit {error.limit}"] if error.limit is not None else []))
    if prefix and problem.startswith(prefix):
        problem = problem[len(prefix):].lstrip(": ")
    seg = error.segment
    if seg is not None and 0 <= seg < len(mission.waypoints) - 1:
        names = waypoint_names(mission.waypoints)
        problem = f"{problem} (from {names[seg]} to {names[seg + 1]})"
    return InfeasibleError(problem, segment=seg, limit=error.limit, source=mission.source_path)


def path_length_m(trajectory: PiecewiseQuintic,
                  tau_coefficients: NDArray[np.float64] | None = None) -> float:
    """∫‖v‖dt over the trajectory by Gauss–Legendre (4 sub-intervals × 16 nodes per segment).

    In normalised time ‖v‖dt = ‖dx/dτ‖dτ, so the durations drop out; ‖dx/dτ‖² is one degree-8
    polynomial per segment, evaluated at the 64 nodes by one small matrix product.
    `tau_coefficients`: `local_to_tau` of the trajectory, when the caller has it.
    """
    dur = trajectory.durations_s
    total = 0.0
    for lo in range(0, dur.size, _BLOCK):
        c = (local_to_tau(trajectory.coefficients[:, lo:lo + _BLOCK], dur[lo:lo + _BLOCK])
             if tau_coefficients is None else tau_coefficients[:, lo:lo + _BLOCK])
        v = c[1:] * np.arange(1.0, 6.0)[:, None, None]  # (5, k, 3) ascending dx/dτ
        squared = sum(poly_mul(v[..., a], v[..., a]) for a in range(3))  # (9, k)
        speed = small_matmul(_GL_POWERS, squared)  # (64, k) ‖dx/dτ‖² at the nodes
        np.sqrt(np.maximum(speed, 0.0, out=speed), out=speed)  # in place: rounding can dip < 0
        total += float(small_matmul(_GL_TAU_WEIGHTS, speed).sum())
    return total


def limit_peaks(trajectory: PiecewiseQuintic, limits: Limits,
                tau_coefficients: NDArray[np.float64] | None = None) -> Peaks:
    """Exact global peak of every limited quantity and the trajectory segment holding it.

    Segments whose Bernstein-hull bound is below both the limit and a lower bound of the
    global peak are not solved exactly; the global peak stays exact (extrema.segment_maxima).
    `tau_coefficients` as in `path_length_m`.
    """
    if tau_coefficients is None:
        maxima = segment_maxima(trajectory.coefficients, trajectory.durations_s,
                                limit_vector(limits))
    else:
        maxima = segment_maxima(tau_coefficients, trajectory.durations_s, limit_vector(limits),
                                tau=True)
    out: Peaks = {}
    for q, name in enumerate(QUANTITIES):
        value, segment, _ = maxima.peak(q)
        out[name] = (float(value), int(segment))
    return out


def plan_metrics(trajectory: PiecewiseQuintic, waypoint_count: int, limits: Limits,
                 peaks: Peaks | None = None, energy_m2_s3: float | None = None,
                 tau_coefficients: NDArray[np.float64] | None = None) -> PlanMetrics:
    """Duration, path length, energy and exact peaks of `trajectory` (peaks and energy are
    computed unless given, e.g. from `build_trajectory`'s report; `tau_coefficients` as in
    `path_length_m`)."""
    peaks = peaks or limit_peaks(trajectory, limits, tau_coefficients)
    peak = {name: value for name, (value, _) in peaks.items()}
    if energy_m2_s3 is None:
        energy_m2_s3 = float(
            acceleration_energy(trajectory.coefficients, trajectory.durations_s).sum()
            if tau_coefficients is None
            else tau_energies(tau_coefficients, trajectory.durations_s)[0].sum())
    return PlanMetrics(
        segment_count=int(trajectory.segment_count), waypoint_count=int(waypoint_count),
        duration_s=float(trajectory.duration_s),
        path_length_m=path_length_m(trajectory, tau_coefficients),
        energy_m2_s3=float(energy_m2_s3),
        peak_horizontal_speed_m_s=peak["horizontal_speed_m_s"],
        peak_vertical_speed_m_s=peak["vertical_speed_m_s"],
        peak_horizontal_acceleration_m_s2=peak["horizontal_acceleration_m_s2"],
        peak_vertical_acceleration_m_s2=peak["vertical_acceleration_m_s2"],
        peak_tilt_deg=peak["tilt_deg"])


def verify_limits(trajectory: PiecewiseQuintic, limits: Limits,
                  motion_segment_index: NDArray[np.intp] | None = None,
                  source: str | Path | None = None, rel_tol: float = 1e-9,
                  peaks: Peaks | None = None) -> Peaks:
    """Check every limit against the exact peaks; InfeasibleError naming the segment (motion
    segment, i.e. waypoint k → k+1, when `motion_segment_index` maps them) and the limit.

    Without `peaks` the peaks are solved exactly here (an independent check); with them
    (e.g. `build_trajectory`'s report, exact for this trajectory) only compared. Returns the peaks.
    """
    peaks = peaks or limit_peaks(trajectory, limits)
    thresholds = limit_vector(limits)
    for q, name in enumerate(QUANTITIES):
        limit = float(thresholds[q])
        value, seg = peaks[name]
        if value > limit * (1.0 + rel_tol):
            if motion_segment_index is not None:
                hits = np.flatnonzero(np.asarray(motion_segment_index) == seg)
                seg = int(hits[0]) if hits.size else seg
            raise InfeasibleError(f"the trajectory reaches {value:.4f}, above the limit "
                                  f"{limit:.4f}", segment=seg, limit=name, source=source)
    return peaks


_PEAK_LABELS = {
    "horizontal_speed_m_s": "horizontal speed (m/s)",
    "vertical_speed_m_s": "vertical speed (m/s)",
    "horizontal_acceleration_m_s2": "horizontal acceleration (m/s²)",
    "vertical_acceleration_m_s2": "vertical acceleration (m/s²)",
    "tilt_deg": "tilt (deg)",
}


def plan_report(plan: Plan) -> str:
    """The short text report `mavplan compile` prints (several lines, no trailing newline)."""
    m = plan.metrics
    holds = int(np.count_nonzero(plan.waypoint_hold_s > 0))
    lines = [
        f"mission   {plan.name}" + (f"  ({plan.source})" if plan.source else ""),
        f"segments  {m.segment_count} ({m.waypoint_count} waypoints, {holds} "
        f"hold{'s' if holds != 1 else ''})",
        f"duration  {m.duration_s:.2f} s",
        f"distance  {m.path_length_m:.1f} m",
        f"energy    {m.energy_m2_s3:.4g} m²/s³ (∫‖a‖²dt)",
        f"end       {plan.end_action.value}",
        f"{'peak':<32}{'value':>9}{'limit':>9}{'margin':>9}",
    ]
    for name, (peak, limit, margin) in m.margins(plan.limits).items():
        lines.append(f"  {_PEAK_LABELS[name]:<30}{peak:>9.3f}{limit:>9.3f}{margin:>9.3f}")
    lines += certificate_report(plan)
    if plan.not_flown:
        lines.append(f"items kept but not flown: {len(plan.not_flown)}")
        lines += [f"  item {n.item.seq}: {n.reason}" for n in plan.not_flown]
    else:
        lines.append("items kept but not flown: none")
    return "\n".join(lines)


def plan_report_json(plan: Plan) -> dict:
    """The compile report as JSON-ready data (`mavplan compile --json`): the same figures as
    `plan_report`, unrounded, in SI units; the certificate as the plan file has it
    (`certificate_json`: every fence's clearance, the worst legs, the repairs) plus the
    worst horizontal and vertical corridor deviations the text names. A non-finite number
    is null."""
    from mavplan.certificate_json import certificate_json

    m = plan.metrics
    cert = plan.certificate

    def leg(entry) -> dict | None:
        return None if entry is None else {
            "leg": entry.leg, "leg_name": entry.leg_name, "horizontal_m": entry.horizontal_m,
            "allowed_horizontal_m": entry.allowed_horizontal_m, "vertical_m": entry.vertical_m,
            "allowed_vertical_m": entry.allowed_vertical_m}

    data = {
        "mission": plan.name, "source": plan.source,
        "segments": m.segment_count, "waypoints": m.waypoint_count,
        "holds": int(np.count_nonzero(plan.waypoint_hold_s > 0)),
        "duration_s": m.duration_s, "distance_m": m.path_length_m,
        "energy_m2_s3": m.energy_m2_s3, "end_action": plan.end_action.value,
        "peaks": {name: {"label": _PEAK_LABELS[name], "value": peak, "limit": limit,
                         "margin": margin}
                  for name, (peak, limit, margin) in m.margins(plan.limits).items()},
        "certified": cert is not None,
        "certificate": certificate_json(cert),
        "worst_horizontal": leg(cert.worst_horizontal) if cert is not None else None,
        "worst_vertical": leg(cert.worst_vertical) if cert is not None else None,
        "not_flown": [{"item": n.item.seq, "command": n.item.command, "reason": n.reason}
                      for n in plan.not_flown],
    }
    return _finite_or_null(data)


def _finite_or_null(value):
    """`value` with every non-finite float replaced by None (strict JSON has no NaN)."""
    if isinstance(value, dict):
        return {k: _finite_or_null(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_null(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def certificate_metrics(certificate: Certificate) -> dict[str, float | None]:
    """The PlanMetrics fields a certificate fills: the smallest fence clearance (None without
    fences) and the largest horizontal and vertical corridor deviation (None without legs)."""
    legs = certificate.worst_legs
    return {
        "min_fence_clearance_m": min((f.clearance_m for f in certificate.fences), default=None),
        "max_corridor_deviation_m": max((e.horizontal_m for e in legs), default=None),
        "max_corridor_vertical_deviation_m": max((e.vertical_m for e in legs), default=None),
    }


REPAIRS_SHOWN = 12  # repair lines the report prints; the plan file keeps them all


def certificate_report(plan: Plan) -> list[str]:
    """The certificate's lines of the compile report: each fence's certified clearance,
    the worst corridor deviations, and what the compiler repaired."""
    cert = plan.certificate
    if cert is None:
        return ["airspace  not certified (trajectory not compiled from a mission)"]
    lines = []
    if cert.fences:
        lines.append(f"{'fence':<44}{'clearance':>10}{'needed':>8}  closest on")
        for f in cert.fences:
            kind = f.kind if f.kind == "ceiling" else (
                f"{'inclusion' if f.inclusion else 'exclusion'} {f.kind}")
            name = f.label if f.kind == "ceiling" else f"{kind} {f.label}"
            lines.append(f"  {name[:42]:<42}{f.clearance_m:>9.2f}m{f.required_m:>7.2f}m  "
                         f"{f.leg_name}")
    else:
        lines.append("fences    none")
    h, v = cert.worst_horizontal, cert.worst_vertical
    if h is not None and v is not None:
        lines += [f"corridor  {cert.legs_checked} legs, each within its corridor",
                  f"  worst horizontal {h.horizontal_m:8.2f} m of {h.allowed_horizontal_m:g} m "
                  f"({h.leg_name})",
                  f"  worst vertical   {v.vertical_m:8.2f} m of {v.allowed_vertical_m:g} m "
                  f"({v.leg_name})"]
    lines += [f"warning: {w}" for w in cert.warnings]
    if cert.repairs:
        lines.append(f"repairs   {len(cert.repairs)}")
        lines += [f"  {r}" for r in cert.repairs[:REPAIRS_SHOWN]]
        if len(cert.repairs) > REPAIRS_SHOWN:
            lines.append(f"  … and {len(cert.repairs) - REPAIRS_SHOWN} more (in the plan file)")
    return lines

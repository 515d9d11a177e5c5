"""`build_trajectory`: waypoints + fixed velocities + holds + limits → feasible PiecewiseQuintic.

The one entry point the compiler uses. Stable signature:

    build_trajectory(waypoints_ned_m (N, 3), fixed_velocity_ned_m_s (N, 3) | None,
                     hold_s (N,) | None, limits, c3=1.0, jerk_weight_s2=DEFAULT_JERK_WEIGHT_S2)
        -> (PiecewiseQuintic, TrajectoryReport)

Segment numbering: *motion segment* k joins waypoint k to k+1 (InfeasibleError.segment uses it).
A hold at waypoint i inserts a stationary segment there, so PiecewiseQuintic segment indices
differ from motion-segment indices; `TrajectoryReport` maps between them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavplan.errors import InfeasibleError
from mavplan.mission.model import Limits
from mavplan.trajectory.extrema import QUANTITIES, limit_vector
from mavplan.trajectory.piecewise import PiecewiseQuintic
from mavplan.trajectory.quintic import stationary_coefficients, tau_energies
from mavplan.trajectory.timing import enforce_limits, initial_durations

FloatArray = NDArray[np.float64]

# Jerk weight w (s²) beside c3 = 1: cost ∫ c3‖a‖² + w‖j‖² dt. Pure ∫‖a‖² gives a cubic spline
# whose jerk jumps at every junction. Measured on the example missions at equal durations:
# w = 0.1 s² costs ≤ 0.04 % energy and cuts the largest jerk jump by up to 20 % (∫‖j‖² by up
# to 4 %); w = 1 s² costs ≤ 1.2 % energy and cuts the jumps 1.5–4×. The paper's cost is the
# energy, so the default stays small.
DEFAULT_JERK_WEIGHT_S2 = 0.1
ZERO_LENGTH_M = 1e-6  # shorter legs are zero-length
ZERO_LENGTH_STOP_S = 0.1  # duration of a zero-length leg between two stops (a short rest)


@dataclass(frozen=True)
class LimitPeak:
    """Largest value of one limited quantity over the plan, where it occurs, and the margin."""

    value: float
    limit: float
    margin: float  # limit − value, same unit (≥ 0 for a feasible plan)
    segment: int  # PiecewiseQuintic segment index
    time_s: float  # plan time of the peak


@dataclass(frozen=True)
class TrajectoryReport:
    """What `build_trajectory` decided and measured.

    durations_s `(K,)` of every PiecewiseQuintic segment (holds included);
    motion_segment_index `(N-1,)` PiecewiseQuintic index of motion segment k (waypoint k → k+1);
    waypoint_breakpoint_index `(N,)` breakpoint at which each waypoint is reached (a hold starts
    there); waypoint_times_s `(N,)` the matching times; junction velocities/accelerations
    `(N, 3)` at the waypoints; peaks keyed by extrema.QUANTITIES names; energy ∫‖a‖²dt in m²/s³,
    per segment `(K,)` and total; rounds: junction solves (each with a sampled check, the
    last with the exact check); uniformly_scaled: the uniform time-scaling fallback was needed;
    rest_overrides: waypoints whose fixed non-zero velocity gave way to a stop (the two ends,
    which are at rest, and holds).
    """

    durations_s: FloatArray
    motion_segment_index: NDArray[np.intp]
    waypoint_breakpoint_index: NDArray[np.intp]
    waypoint_times_s: FloatArray
    junction_velocity_ned_m_s: FloatArray
    junction_acceleration_ned_m_s2: FloatArray
    peaks: dict[str, LimitPeak]
    segment_energy_m2_s3: FloatArray
    energy_m2_s3: float
    jerk_energy_m2_s5: float
    rounds: int
    uniformly_scaled: bool
    rest_overrides: tuple[int, ...] = ()


    @property
    def duration_s(self) -> float:
        return float(self.durations_s.sum())


def _validate(waypoints: ArrayLike, fixed: ArrayLike | None, hold: ArrayLike | None
              ) -> tuple[FloatArray, FloatArray, FloatArray]:
    p = np.asarray(waypoints, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 1:
        raise ValueError(f"waypoints must be (N, 3) with N >= 1, got {p.shape}")
    n = p.shape[0]
    if not np.all(np.isfinite(p)):
        raise ValueError(f"waypoint {int(np.flatnonzero(~np.isfinite(p).all(1))[0])} is not finite")
    v = np.full((n, 3), np.nan) if fixed is None else np.array(fixed, dtype=float)
    h = np.zeros(n) if hold is None else np.array(hold, dtype=float)
    if v.shape != (n, 3) or h.shape != (n,):
        raise ValueError(f"fixed velocities must be ({n}, 3) and holds ({n},)")
    if np.any(np.isinf(v)) or not np.all(np.isfinite(h)) or np.any(h < 0):
        raise ValueError("fixed velocities must be finite or NaN, holds finite and >= 0")
    return p, v, h


def _check_fixed(v: FloatArray, limits: Limits) -> None:
    """Refuse fixed velocities no duration can honour: above a speed limit."""
    horizontal = np.hypot(np.nan_to_num(v[:, 0]), np.nan_to_num(v[:, 1]))
    vertical = np.abs(np.nan_to_num(v[:, 2]))
    for values, limit, name in ((horizontal, limits.horizontal_speed_m_s, QUANTITIES[0]),
                                (vertical, limits.vertical_speed_m_s, QUANTITIES[1])):
        over = np.flatnonzero(values > limit)
        if over.size:
            i = int(over[0])
            raise InfeasibleError(f"waypoint {i} fixed speed {values[i]:.3f} m/s exceeds "
                                  f"the limit {limit:.3f} m/s", segment=i - 1, limit=name)


def build_trajectory(waypoints_ned_m: ArrayLike, fixed_velocity_ned_m_s: ArrayLike | None = None,
                     hold_s: ArrayLike | None = None, limits: Limits | None = None,
                     c3: float = 1.0, jerk_weight_s2: float = DEFAULT_JERK_WEIGHT_S2
                     ) -> tuple[PiecewiseQuintic, TrajectoryReport]:
    """Feasible C2 piecewise quintic through every waypoint, from rest to rest.

    waypoints_ned_m `(N, 3)` local NED metres. fixed_velocity_ned_m_s `(N, 3)`: NaN = free
    (per component); an all-zero row is a stop (v = a = 0); use
    `junctions.bisector_velocities` to turn fixed speeds into velocities. hold_s `(N,)` ≥ 0:
    a positive hold stops at the waypoint and rests there that long (a stationary segment).
    The trajectory starts and ends at rest; there and at holds a fixed velocity gives way to
    the stop (listed in `TrajectoryReport.rest_overrides`).
    Junction velocities and accelerations minimise Σ∫ c3‖a‖² + jerk_weight_s2·‖jerk‖² dt;
    durations are stretched until every limit holds at the exact maxima.
    Raises InfeasibleError (segment = motion segment, limit = quantity name) for limits that
    cannot be met or degenerate geometry, ValueError for malformed arrays.
    """
    limits = limits or Limits()
    if not (c3 >= 0 and jerk_weight_s2 >= 0 and c3 + jerk_weight_s2 > 0):
        raise ValueError(f"weights must be >= 0 and not both zero (c3={c3}, "
                         f"jerk_weight_s2={jerk_weight_s2})")
    thr = limit_vector(limits)
    if not (np.all(np.isfinite(thr)) and np.all(thr > 0) and limits.tilt_max_deg < 90):
        raise ValueError(f"limits must be positive and finite, tilt below 90 deg: {limits}")
    p, fixed, hold = _validate(waypoints_ned_m, fixed_velocity_ned_m_s, hold_s)
    n = p.shape[0]
    stop = (hold > 0) | np.all(fixed == 0, axis=1)
    stop[[0, -1]] = True
    # Rest wins over a fixed speed at the two ends and at holds; the report lists where.
    overridden = np.flatnonzero(stop & np.any(np.nan_to_num(fixed) != 0, axis=1))
    fixed = np.where(stop[:, None], np.nan, fixed)  # stops are imposed through `stop`
    _check_fixed(fixed, limits)
    if n == 1:
        if hold[0] <= 0:
            raise InfeasibleError("a single waypoint without a hold has no trajectory", segment=0,
                                  limit="geometry")
        motion_c, motion_t, rounds, scaled = np.zeros((6, 0, 3)), np.zeros(0), 0, False
        motion_tau, peaks_src = motion_c, None
    else:
        length = np.linalg.norm(np.diff(p, axis=0), axis=1)
        zero = length < ZERO_LENGTH_M
        bad = zero & ~(stop[:-1] & stop[1:])
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise InfeasibleError(f"waypoints {k} and {k + 1} coincide ({length[k]:.2e} m apart) "
                                  "without a stop at both", segment=k, limit="geometry")
        t0 = np.where(zero, ZERO_LENGTH_STOP_S, np.maximum(initial_durations(p, stop, limits), 1e-3))
        timed = enforce_limits(p, t0, fixed, stop, limits, c3, jerk_weight_s2)
        motion_c, motion_tau, motion_t = timed.coefficients, timed.tau_coefficients, timed.durations_s
        rounds, scaled, peaks_src = timed.rounds, timed.uniformly_scaled, timed.maxima
    trajectory, report = _assemble(p, hold, motion_c, motion_tau, motion_t, limits, peaks_src,
                                   rounds, scaled)
    return trajectory, replace(report, rest_overrides=tuple(int(i) for i in overridden))


def _assemble(p: FloatArray, hold: FloatArray, motion_c: FloatArray, motion_tau: FloatArray,
              motion_t: FloatArray, limits: Limits, maxima, rounds: int, scaled: bool
              ) -> tuple[PiecewiseQuintic, TrajectoryReport]:
    n = p.shape[0]
    has_hold = (hold > 0).astype(np.intp)
    pieces = has_hold + np.r_[np.ones(n - 1, np.intp), 0]
    start = np.r_[0, np.cumsum(pieces)[:-1]]  # first piece (= arrival breakpoint) per waypoint
    total = int(pieces.sum())
    motion_index = start[:-1] + has_hold[:-1]
    held = np.flatnonzero(has_hold)
    if held.size:
        coefficients = np.zeros((6, total, 3))
        durations = np.zeros(total)
        coefficients[:, motion_index] = motion_c
        durations[motion_index] = motion_t
        coefficients[:, start[held]] = stationary_coefficients(p[held])
        durations[start[held]] = hold[held]
    else:  # no holds: the motion segments are the trajectory (one copy, no scatter)
        coefficients = np.ascontiguousarray(motion_c)
        durations = np.array(motion_t, dtype=float)
    breakpoints = np.r_[0.0, np.cumsum(durations)]
    trajectory = PiecewiseQuintic(breakpoints, coefficients)

    # Junction states: start of each motion segment, and the end of the last one.
    vel = np.zeros((n, 3))
    acc = np.zeros((n, 3))
    if n > 1:
        vel[:-1] = motion_c[4]
        acc[:-1] = 2.0 * motion_c[3]
    thr = limit_vector(limits)
    peaks: dict[str, LimitPeak] = {}
    for q, name in enumerate(QUANTITIES):
        if maxima is None:
            value, seg, local = 0.0, 0, 0.0
        else:
            value, k, local = maxima.peak(q)
            seg = int(motion_index[k])
        peaks[name] = LimitPeak(value, float(thr[q]), float(thr[q] - value), seg,
                                float(breakpoints[seg] + local))
    seg_energy, seg_jerk = np.zeros(total), np.zeros(total)  # holds are stationary: zero
    seg_energy[motion_index], seg_jerk[motion_index] = tau_energies(motion_tau, motion_t)
    return trajectory, TrajectoryReport(
        durations_s=durations, motion_segment_index=motion_index,
        waypoint_breakpoint_index=start, waypoint_times_s=breakpoints[start],
        junction_velocity_ned_m_s=vel, junction_acceleration_ned_m_s2=acc, peaks=peaks,
        segment_energy_m2_s3=seg_energy, energy_m2_s3=float(seg_energy.sum()),
        jerk_energy_m2_s5=float(seg_jerk.sum()),
        rounds=rounds, uniformly_scaled=scaled)

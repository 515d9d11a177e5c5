"""Time allocation: initial segment durations from distance and limits, then limit enforcement.

Each round re-solves the junctions for the current durations and estimates every segment's
peaks from 17 samples (`extrema.sampled_maxima`, cheap). A violating segment k asks for the
factor λ_k that would clear it (speed scales as 1/λ, acceleration as 1/λ²); it is stretched
by λ_k^STRETCH_GAIN and its neighbours d ≤ STRETCH_WINDOW away by that to the power 2^-d.
Stretching only the violator diverges, because a segment's peak speed is set by the junction
velocities its neighbours impose; the window moves those too. When the samples pass — or
exceed by at most UNIFORM_TOLERANCE, which a uniform slow-down of that size clears (another
round would re-solve everything for a few stragglers; the more segments, the likelier one
is) — the trajectory is scaled uniformly to the binding limit (exact scaling) and checked
exactly (`extrema.segment_maxima`, polynomial roots); a last hair of excess is removed by
exact uniform scaling. After MAX_ROUNDS the last trajectory is scaled uniformly in time,
which always clears every limit — unless a waypoint's velocity is fixed and non-zero (it
would not scale), in which case the mission is refused naming the segment and the limit.

The rounds keep normalised-time (τ) coefficients: they describe the same path at any
duration, so a uniform time scaling changes only the durations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mavplan.errors import InfeasibleError
from mavplan.mission.model import GRAVITY_M_S2, Limits
from mavplan.trajectory.extrema import (QUANTITIES, SegmentMaxima, limit_vector, sampled_maxima,
                                        segment_maxima)
from mavplan.trajectory.junctions import solve_quintics
from mavplan.trajectory.quintic import tau_to_local

FloatArray = NDArray[np.float64]
STRETCH_WINDOW = 2  # segments stretched on each side of a violator
STRETCH_OVERSHOOT = 1.02  # aim slightly past the limit so one round usually clears it
# λ^1.25 on the violator: its neighbours are stretched less, so its own peak falls by less
# than λ; over-correcting converges in ~2 rounds (λ^1 takes ~4, for ~5 % shorter plans).
STRETCH_GAIN = 1.25
PERSISTENT_STRETCH = 1.25
MAX_ROUNDS = 12
# Samples under-read a peak by up to ~0.5 %; speeding up to 0.3 % short of the sampled binding
# limit lets the exact check pass first time (else an exact rescale and a tilt recheck follow).
SAMPLED_MARGIN = 1.003
# Sampled excess (need factor) small enough to clear by slowing the whole plan uniformly rather
# than by another stretching round: costs the plan at most ~0.5 % in duration. Not with fixed
# non-zero velocities, which do not scale.
UNIFORM_TOLERANCE = 1.005
_FEASIBLE = 1.0 + 1e-9  # uniform scaling lands this far inside the binding limit


def _rest_to_rest_s(distance_m: FloatArray, speed_m_s: float, accel_m_s2: float) -> FloatArray:
    """Bang-coast-bang time over `distance_m` from rest to rest."""
    reach = speed_m_s**2 / accel_m_s2  # distance to reach cruise speed and brake again
    return np.where(distance_m >= reach, distance_m / speed_m_s + speed_m_s / accel_m_s2,
                    2.0 * np.sqrt(distance_m / accel_m_s2))


def initial_durations(waypoints_ned_m: FloatArray, stop: NDArray[np.bool_],
                      limits: Limits) -> FloatArray:
    """`(N-1,)` first-guess durations in s: cruise time, plus the bang-bang share at stops.

    A segment between two stops gets the rest-to-rest trapezoid time; a pass-through segment
    gets its cruise time d/v (with a floor from the acceleration limit); one stop end splits
    the difference. Horizontal and vertical motions are timed separately; the slower wins.
    """
    legs = np.diff(waypoints_ned_m, axis=0)
    dh = np.hypot(legs[:, 0], legs[:, 1])
    dz = np.abs(legs[:, 2])
    ah = limits.effective_horizontal_acceleration_m_s2
    vh, vz, az = limits.horizontal_speed_m_s, limits.vertical_speed_m_s, limits.vertical_acceleration_m_s2
    stops_at_ends = stop[:-1].astype(float) + stop[1:].astype(float)  # 0, 1 or 2
    times = []
    for d, v, a in ((dh, vh, ah), (dz, vz, az)):
        through = np.maximum(d / v, np.sqrt(d / a))
        rest = _rest_to_rest_s(d, v, a)
        times.append(through + 0.5 * stops_at_ends * (rest - through))
    return np.maximum(times[0], times[1])


def stretch_factors(maxima: SegmentMaxima, thresholds: FloatArray) -> FloatArray:
    """`(K,)` time-scale factor λ that would bring each segment's peaks within the limits.

    Speeds scale by 1/λ, accelerations by 1/λ², tan(tilt) roughly by 1/λ² (exact when the
    vertical acceleration is small beside g). Values ≤ 1 mean the segment is within limits.
    """
    v = maxima.value
    speed = np.maximum(v[0] / thresholds[0], v[1] / thresholds[1])
    accel = np.sqrt(np.maximum(v[2] / thresholds[2], v[3] / thresholds[3]))
    tan_ratio = np.tan(np.radians(np.minimum(v[4], 89.9))) / np.tan(np.radians(thresholds[4]))
    tilt = np.sqrt(tan_ratio)
    # Thrust turned sideways or down (a_d near g): stretch until a_d is at most g/2.
    tilt = np.where(v[4] >= 89.9, np.maximum(2.0, np.sqrt(2.0 * v[3] / GRAVITY_M_S2)), tilt)
    return np.maximum.reduce([speed, accel, tilt])


def within_limits(maxima: SegmentMaxima, thresholds: FloatArray) -> bool:
    """Every segment maximum (exact, or a bound) at or below its limit."""
    return bool(np.all(maxima.value <= thresholds[:, None]))


def worst_violation(maxima: SegmentMaxima, thresholds: FloatArray) -> tuple[int, str, float, float]:
    """(segment, quantity name, value, limit) of the largest relative excess."""
    ratio = maxima.value / thresholds[:, None]
    q, k = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    return int(k), QUANTITIES[q], float(maxima.value[q, k]), float(thresholds[q])


def window_factors(need: FloatArray, persistence: NDArray[np.intp]) -> FloatArray:
    """`(K,)` duration multipliers: each violator with factor λ > 1 is stretched by
    λ^STRETCH_GAIN·STRETCH_OVERSHOOT and the segments d ≤ STRETCH_WINDOW away by that to the
    power 2^-d; the largest claim on a segment wins.

    persistence `(K,)`: consecutive rounds each segment has violated. From the second, a
    violator is stretched at least PERSISTENT_STRETCH^(rounds − 1): beside a fixed velocity the
    excess shrinks more slowly than 1/λ (only the overshoot above the fixed speed scales), so
    the 1/λ model alone would crawl.
    """
    excess = STRETCH_GAIN * np.log(np.maximum(need, 1.0)) + np.where(
        need > 1.0, np.log(STRETCH_OVERSHOOT), 0.0)
    floor = np.log(PERSISTENT_STRETCH) * np.maximum(persistence - 1, 0)
    excess = np.where(need > 1.0, np.maximum(excess, floor), excess)
    spread = excess.copy()
    for d in range(1, STRETCH_WINDOW + 1):
        share = excess * 0.5**d
        spread[d:] = np.maximum(spread[d:], share[:-d])
        spread[:-d] = np.maximum(spread[:-d], share[d:])
    return np.exp(spread)


@dataclass(frozen=True)
class TimedTrajectory:
    """Result of `enforce_limits` over the motion segments between consecutive waypoints."""

    coefficients: FloatArray  # (6, N-1, 3) PiecewiseQuintic layout
    tau_coefficients: FloatArray  # (6, N-1, 3) the same segments, ascending τ-coefficients
    durations_s: FloatArray  # (N-1,)
    maxima: SegmentMaxima
    rounds: int  # junction solves (plus uniform rescales in the fallback)
    uniformly_scaled: bool  # the uniform time-scaling fallback was used


def _timed(tau_c: FloatArray, t: FloatArray, maxima: SegmentMaxima, rounds: int,
           scaled: bool) -> TimedTrajectory:
    return TimedTrajectory(tau_to_local(tau_c, t), tau_c, t, maxima, rounds, scaled)


def _rescaled(tau_c: FloatArray, t: FloatArray, maxima: SegmentMaxima, factor: float,
              thr: FloatArray) -> tuple[FloatArray, SegmentMaxima]:
    """Durations `factor`× longer with their maxima. The τ-coefficients `tau_c` describe the
    same path at any duration, so only t changes; speeds and accelerations rescale exactly
    (same places, v/λ and a/λ²); tilt does not (g does not scale) and is recomputed exactly."""
    t2 = t * factor
    tilt = segment_maxima(tau_c, t2, thr, quantities=(4,), tau=True)
    value = maxima.value / np.array([factor, factor, factor**2, factor**2, 1.0])[:, None]
    value[4] = tilt.value[4]
    time = maxima.time_s * factor
    time[4] = tilt.time_s[4]
    exact = maxima.exact.copy()
    exact[4] = tilt.exact[4]
    return t2, SegmentMaxima(value, time, exact)


def enforce_limits(waypoints_ned_m: FloatArray, durations_s: FloatArray,
                   fixed_velocity_ned_m_s: FloatArray, stop: NDArray[np.bool_], limits: Limits,
                   c3: float, jerk_weight_s2: float, max_rounds: int = MAX_ROUNDS) -> TimedTrajectory:
    """Stretch durations until every limit holds at the exact segment maxima.

    waypoints_ned_m `(N, 3)`, durations_s `(N-1,)` first guess, fixed_velocity_ned_m_s `(N, 3)`
    (NaN = free), stop `(N,)`. Raises InfeasibleError when fixed velocities keep a limit
    violated after `max_rounds` rounds.
    """
    thr = limit_vector(limits)
    t = np.asarray(durations_s, dtype=float).copy()
    moving_fixed = bool(np.any(np.nan_to_num(fixed_velocity_ned_m_s) != 0))
    rounds = 0
    persistence = np.zeros(t.size, np.intp)
    for rounds in range(1, max_rounds + 1):
        c = solve_quintics(waypoints_ned_m, t, fixed_velocity_ned_m_s, stop, c3, jerk_weight_s2,
                           tau=True)
        # Sampled peaks steer the stretching; only a trajectory they pass is checked exactly.
        sampled = sampled_maxima(c, t, tau=True)
        need = stretch_factors(sampled, thr)
        if need.max() <= 1.0 or (not moving_fixed and need.max() <= UNIFORM_TOLERANCE):
            reached = sampled.value.max(axis=1)
            if not moving_fixed and need.max() > 0:  # speed up to the (estimated) binding limit
                factor = float(need.max()) * SAMPLED_MARGIN
                t = t * factor
                # Samples rescale exactly; tilt only grows when speeding up (factor ≤ 1), so its
                # samples stay lower bounds only then.
                reached = reached / np.array([factor, factor, factor**2, factor**2, 1.0])
                if factor > 1.0:
                    reached[4] = 0.0
            maxima = segment_maxima(c, t, thr, lower_bounds=reached, tau=True)
            if within_limits(maxima, thr):
                return _timed(c, t, maxima, rounds, False)
            need = stretch_factors(maxima, thr)
            if not moving_fixed:  # the estimate was a hair low: exact uniform correction
                t2, maxima2 = _rescaled(c, t, maxima, float(need.max()) * _FEASIBLE, thr)
                if within_limits(maxima2, thr):
                    return _timed(c, t2, maxima2, rounds, False)
        persistence = np.where(need > 1.0, persistence + 1, 0)
        t = t * window_factors(need, persistence)
    # The last stretch changed the durations unevenly: solve again for them (coefficients of
    # other durations would not join C2 at the waypoints), then check exactly.
    c = solve_quintics(waypoints_ned_m, t, fixed_velocity_ned_m_s, stop, c3, jerk_weight_s2,
                       tau=True)
    maxima = segment_maxima(c, t, thr, tau=True)
    if within_limits(maxima, thr):
        return _timed(c, t, maxima, rounds, False)
    need = stretch_factors(maxima, thr)
    if moving_fixed:
        k, name, value, limit = worst_violation(maxima, thr)
        fixed_here = [i for i in (k, k + 1)
                      if np.any(np.nan_to_num(fixed_velocity_ned_m_s[i]) != 0)]
        where = (f"the fixed velocity at waypoint {' and '.join(map(str, fixed_here))}"
                 if fixed_here else "fixed waypoint velocities")
        raise InfeasibleError(f"{name} {value:.3f} exceeds {limit:.3f} after {max_rounds} "
                              f"stretching rounds: {where} leaves no room under the limit "
                              "(a fixed speed at or near a limit cannot be met on a curve)",
                              segment=k, limit=name)
    # Uniform scaling of the last solve: exact for speeds and accelerations; tilt is checked
    # again because g does not scale.
    for _ in range(20):
        t, maxima = _rescaled(c, t, maxima, max(float(need.max()), 1.0) * _FEASIBLE, thr)
        rounds += 1
        if within_limits(maxima, thr):
            return _timed(c, t, maxima, rounds, True)
        need = np.maximum(stretch_factors(maxima, thr), 1.01)
    k, name, value, limit = worst_violation(maxima, thr)
    raise InfeasibleError(f"{name} {value:.3f} exceeds {limit:.3f} after uniform time scaling",
                          segment=k, limit=name)

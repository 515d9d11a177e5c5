"""Pure measures of a flight against its plan: tracking error, closest approach to each
waypoint, energy of the commanded acceleration, RMS.

Arrays are plan time in seconds and positions in the plan's home-relative NED metres, so
`mavplan fly`, `mavplan report` and the tests compute the same figures from any track.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def tracking_errors(time_s: ArrayLike, position_ned_m: ArrayLike,
                    reference: Callable[[FloatArray], FloatArray]) -> FloatArray:
    """`(N,)` distance (m) between flown positions `(N, 3)` and `reference(time_s)` `(N, 3)`."""
    t = np.asarray(time_s, dtype=float)
    p = np.asarray(position_ned_m, dtype=float).reshape(-1, 3)
    if len(t) == 0:
        return np.zeros(0)
    return np.linalg.norm(p - reference(t), axis=1)


def closest_approach_m(track_ned_m: ArrayLike, point_ned_m: ArrayLike) -> float:
    """Distance (m) from `point` `(3,)` to the polyline through `track` `(N, 3)` (inf if empty).

    Uses the segments between samples, so a track sampled at 50 Hz passing through the
    point at speed is not penalised by the sample spacing."""
    p = np.asarray(track_ned_m, dtype=float).reshape(-1, 3)
    q = np.asarray(point_ned_m, dtype=float)
    if len(p) == 0:
        return math.inf
    if len(p) == 1:
        return float(np.linalg.norm(p[0] - q))
    a, b = p[:-1], p[1:]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(length2 > 0, np.einsum("ij,ij->i", q - a, ab) / length2, 0.0)
    closest = a + np.clip(s, 0.0, 1.0)[:, None] * ab
    return float(np.min(np.linalg.norm(closest - q, axis=1)))


def waypoint_misses(time_s: ArrayLike, position_ned_m: ArrayLike, waypoints_ned_m: ArrayLike,
                    waypoint_times_s: ArrayLike) -> tuple[float, ...]:
    """Closest approach (m) to each waypoint `(W, 3)` within its window of the track.

    Waypoint i's window runs from halfway to the previous waypoint's time to halfway to the
    next one's (so a path crossing itself is not credited with a later pass). Waypoints whose
    window holds no sample give inf ("not reached")."""
    t = np.asarray(time_s, dtype=float)
    p = np.asarray(position_ned_m, dtype=float).reshape(-1, 3)
    w = np.asarray(waypoints_ned_m, dtype=float).reshape(-1, 3)
    tw = np.asarray(waypoint_times_s, dtype=float)
    edges = np.concatenate([[-np.inf], 0.5 * (tw[1:] + tw[:-1]), [np.inf]])
    out = []
    for i in range(len(w)):
        inside = np.flatnonzero((t >= edges[i]) & (t <= edges[i + 1]))
        if len(inside) == 0:
            out.append(math.inf)
            continue
        lo, hi = max(inside[0] - 1, 0), min(inside[-1] + 2, len(t))  # keep the bridging segments
        out.append(closest_approach_m(p[lo:hi], w[i]))
    return tuple(out)


def acceleration_energy(time_s: ArrayLike, acceleration_ned_m_s2: ArrayLike) -> float:
    """∫‖a‖² dt (m²/s³) of commanded accelerations `(N, 3)` at times `(N,)`, trapezoidal."""
    t = np.asarray(time_s, dtype=float)
    a = np.asarray(acceleration_ned_m_s2, dtype=float).reshape(-1, 3)
    if len(t) < 2:
        return 0.0
    return float(np.trapezoid(np.einsum("ij,ij->i", a, a), t))


def rms(values: ArrayLike) -> float:
    v = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(v * v))) if v.size else math.nan

"""Junction velocities and accelerations minimising Σ ∫ c3‖a‖² + w‖jerk‖² dt for fixed durations.

Each axis is independent. The cost of segment k is a quadratic form in its end states
(`quintic.segment_cost_matrices`), so the Hessian in the junction unknowns
z = [v_0, a_0, v_1, a_1, …] is block-tridiagonal with 2×2 blocks: one banded solve
(bandwidth 3, `scipy.linalg.solve_banded`), O(N) time and memory. Fixed unknowns
(ends at rest, stops, user-fixed velocities) replace their row by the identity.

Pure c3‖a‖² with free v, a gives the clamped cubic spline (jerk jumps at every junction); a
small jerk weight w (s²) spreads those jumps and costs little energy; w alone gives the
clamped quintic spline (`scipy.interpolate.make_interp_spline(k=5)`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_banded

from mavplan.errors import InfeasibleError
from mavplan.trajectory.quintic import quintic_coefficients, segment_cost_matrices

FloatArray = NDArray[np.float64]
_BAND = 3  # lower = upper bandwidth of the 2N×2N junction system
_LOCAL = (1, 2, 4, 5)  # v0, a0, v1, a1 within y = [p0, v0, a0, p1, v1, a1]


def bisector_velocities(waypoints_ned_m: ArrayLike, speed_m_s: ArrayLike) -> FloatArray:
    """`(N, 3)` velocities of the given speeds along the bisector of the path at each waypoint.

    speed_m_s `(N,)`: NaN = free (row of NaN returned), 0 = stop (zero vector). The direction is
    (u_in + u_out)/‖u_in + u_out‖ with unit vectors of the incoming and outgoing legs (only one
    leg at the ends). A non-zero speed where the path reverses (u_in = −u_out) or at a
    zero-length leg has no direction: InfeasibleError naming the outgoing segment.
    """
    p = np.asarray(waypoints_ned_m, dtype=float)
    s = np.asarray(speed_m_s, dtype=float)
    n = p.shape[0]
    legs = np.diff(p, axis=0)
    length = np.linalg.norm(legs, axis=1)
    unit = np.divide(legs, length[:, None], out=np.zeros_like(legs), where=length[:, None] > 0)
    direction = np.zeros_like(p)
    direction[:-1] += unit
    direction[1:] += unit
    norm = np.linalg.norm(direction, axis=1)
    moving = np.isfinite(s) & (s != 0)
    bad = moving & (norm < 1e-9)
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise InfeasibleError(f"waypoint {i}: a speed of {s[i]:g} m/s has no direction "
                              "(the path reverses or a leg has zero length)",
                              segment=min(i, n - 2), limit="speed direction")
    out = np.full_like(p, np.nan)
    out[s == 0] = 0.0
    safe = np.where(norm > 0, norm, 1.0)
    out[moving] = direction[moving] / safe[moving, None] * s[moving, None]
    return out


def _banded_hessian(q: FloatArray, n: int) -> FloatArray:
    """Banded storage `(7, 2N)` of H = Σ_k blocks of Q_k over junction unknowns (v_i, a_i)."""
    k = q.shape[0]
    ab = np.zeros((2 * _BAND + 1, 2 * n))
    for a, la in enumerate(_LOCAL):
        for b, lb in enumerate(_LOCAL):
            # row 2k+a, column 2k+b: columns are distinct across k (stride 2), so slices add.
            ab[_BAND + a - b, b:b + 2 * k:2] += q[:, la, lb]
    return ab


def junction_states(waypoints_ned_m: ArrayLike, durations_s: ArrayLike,
                    fixed_velocity_ned_m_s: ArrayLike | None = None,
                    stop: ArrayLike | None = None, c3: float = 1.0,
                    jerk_weight_s2: float = 0.0) -> tuple[FloatArray, FloatArray]:
    """Optimal junction velocities and accelerations, each `(N, 3)`.

    waypoints_ned_m `(N, 3)`; durations_s `(N-1,)` of the segments between them;
    fixed_velocity_ned_m_s `(N, 3)`, NaN = free (per component); stop `(N,)` bool: v = a = 0.
    The first and last waypoints are always at rest. Minimises Σ_k ∫ c3‖a‖² + w‖j‖² dt.
    """
    p = np.asarray(waypoints_ned_m, dtype=float)
    t = np.asarray(durations_s, dtype=float)
    n = p.shape[0]
    fixed_v = np.full((n, 3), np.nan) if fixed_velocity_ned_m_s is None else np.array(
        fixed_velocity_ned_m_s, dtype=float)
    stops = np.zeros(n, bool) if stop is None else np.asarray(stop, bool).copy()
    stops[[0, -1]] = True
    q = segment_cost_matrices(t, c3, jerk_weight_s2)
    ab = _banded_hessian(q, n)
    # Right-hand side −∂/∂z of the cross terms with the known positions, per axis.
    rhs = np.zeros((2 * n, 3))
    for a, la in enumerate(_LOCAL):
        rhs[a:a + 2 * (n - 1):2] -= q[:, la, 0, None] * p[:-1] + q[:, la, 3, None] * p[1:]
    # Jacobi scaling: v and a unknowns differ by powers of T in magnitude.
    scale = 1.0 / np.sqrt(ab[_BAND])
    m = 2 * n
    for o in range(-_BAND, _BAND + 1):  # ab[BAND + o, j] holds H[j + o, j]
        lo, hi = max(0, -o), min(m, m - o)
        ab[_BAND + o, lo:hi] *= scale[lo + o:hi + o] * scale[lo:hi]
    rhs *= scale[:, None]

    values = np.full((2 * n, 3), np.nan)  # fixed unknowns; NaN = solved
    values[0::2] = fixed_v
    values[0::2][stops] = 0.0
    values[1::2][stops] = 0.0
    fixed = ~np.isnan(values)
    solution = np.empty((2 * n, 3))
    masks = [fixed[:, 0]] if np.all(fixed == fixed[:, :1]) else [fixed[:, a] for a in range(3)]
    for axis, mask in enumerate(masks):
        cols = slice(None) if len(masks) == 1 else slice(axis, axis + 1)
        abm = ab.copy()
        rows = np.flatnonzero(mask)
        for o in range(-_BAND, _BAND + 1):  # clear row i: entries H[i, i - o] at ab[BAND + o, i - o]
            j = rows - o
            ok = (j >= 0) & (j < 2 * n)
            abm[_BAND + o, j[ok]] = 0.0
        abm[_BAND, rows] = 1.0
        b = rhs[:, cols].copy()
        b[rows] = values[rows][:, cols] / scale[rows, None]
        solution[:, cols] = solve_banded((_BAND, _BAND), abm, b, overwrite_ab=True,
                                         overwrite_b=True, check_finite=False)
    solution *= scale[:, None]
    return solution[0::2], solution[1::2]


def solve_quintics(waypoints_ned_m: ArrayLike, durations_s: ArrayLike,
                   fixed_velocity_ned_m_s: ArrayLike | None = None, stop: ArrayLike | None = None,
                   c3: float = 1.0, jerk_weight_s2: float = 0.0) -> FloatArray:
    """PiecewiseQuintic coefficients `(6, N-1, 3)` through the waypoints with optimal junctions.

    Arguments as in `junction_states`; C2 at every junction by construction.
    """
    p = np.asarray(waypoints_ned_m, dtype=float)
    v, a = junction_states(p, durations_s, fixed_velocity_ned_m_s, stop, c3, jerk_weight_s2)
    return quintic_coefficients(p[:-1], v[:-1], a[:-1], p[1:], v[1:], a[1:], durations_s)

"""Junction velocities and accelerations minimising Σ ∫ c3‖a‖² + w‖jerk‖² dt for fixed durations.

Each axis is independent. The cost of segment k is a quadratic form in its end states
(`quintic.segment_cost_matrices`; the solve uses its junction rows), so the Hessian in the junction unknowns
z = [v_0, a_0, v_1, a_1, …] is block-tridiagonal with 2×2 blocks: one banded solve
(bandwidth 3, LAPACK gbsv as in `scipy.linalg.solve_banded`, called directly so the band is
built in place), O(N) time and memory. Fixed unknowns
(ends at rest, stops, user-fixed velocities) replace their row by the identity.

Pure c3‖a‖² with free v, a approaches the cubic spline away from the ends (a jerk jump at every
junction; the quintic terms come from a = 0 at the ends and decay along the path). A small jerk
weight w (s²) evens those jumps for little energy (`build.DEFAULT_JERK_WEIGHT_S2`); w alone gives
the clamped quintic spline, the same curve as `scipy.interpolate.make_interp_spline(k=5)` with
v = a = 0 at both ends (a test oracle).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import get_lapack_funcs

from mavplan.errors import InfeasibleError
from mavplan.trajectory.quintic import (junction_cost_rows, quintic_coefficients,
                                        quintic_tau_coefficients)

FloatArray = NDArray[np.float64]
_BAND = 3  # lower = upper bandwidth of the 2N×2N junction system
_LOCAL = (1, 2, 4, 5)  # v0, a0, v1, a1 within y = [p0, v0, a0, p1, v1, a1]
_gbsv = get_lapack_funcs("gbsv", (np.zeros(1),))  # banded LU solve (what solve_banded calls)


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
    """LAPACK gbsv storage `(10, 2N)` (Fortran order) of H = Σ_k Q_k over the unknowns (v_i, a_i).

    q: `(K, 4, 6)` cost rows v0, a0, v1, a1 of each segment (`junction_cost_rows`). Rows 3…9
    hold the band (H[i, j] at row 6 + i − j, column j); rows 0…2 are gbsv's room for the
    LU fill-in, so the solve needs no copy.
    """
    k = q.shape[0]
    ab = np.zeros((3 * _BAND + 1, 2 * n), order="F")
    for a in range(4):
        for b, lb in enumerate(_LOCAL):
            # row 2k+a, column 2k+b: columns are distinct across k (stride 2), so slices add.
            ab[2 * _BAND + a - b, b:b + 2 * k:2] += q[:, a, lb]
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
    m = 2 * n
    q = junction_cost_rows(t, c3, jerk_weight_s2)
    ab = _banded_hessian(q, n)
    band = ab[_BAND:]  # band[BAND + o, j] holds H[j + o, j]
    # Right-hand side −∂/∂z of the cross terms with the known positions, per axis.
    # (K, 4, 3) = q[k, r, p0]·p[k] + q[k, r, p1]·p[k+1], as broadcast outer products (exact).
    cross = q[:, :, 0, None] * p[:-1, None, :]
    cross += q[:, :, 3, None] * p[1:, None, :]
    rhs = np.zeros((n, 2, 3))
    rhs[:-1] -= cross[:, :2]
    rhs[1:] -= cross[:, 2:]
    rhs = rhs.reshape(m, 3)
    # Jacobi scaling: v and a unknowns differ by powers of T in magnitude.
    scale = 1.0 / np.sqrt(band[_BAND])
    for o in range(-_BAND, _BAND + 1):
        lo, hi = max(0, -o), min(m, m - o)
        band[_BAND + o, lo:hi] *= scale[lo + o:hi + o] * scale[lo:hi]
    rhs *= scale[:, None]

    values = np.full((n, 2, 3), np.nan)  # fixed unknowns; NaN = solved
    if fixed_velocity_ned_m_s is not None:
        values[:, 0] = fixed_velocity_ned_m_s
    stops = np.zeros(n, bool) if stop is None else np.asarray(stop, bool).copy()
    stops[[0, -1]] = True
    values[stops] = 0.0
    values = values.reshape(m, 3)
    fixed = ~np.isnan(values)
    solution = np.empty((m, 3), order="F")
    same = bool(np.all(fixed == fixed[:, :1]))
    for axis in ([slice(None)] if same else [slice(a, a + 1) for a in range(3)]):
        abm = ab if same else ab.copy(order="F")
        rows = np.flatnonzero(fixed[:, axis][:, 0])
        for o in range(-_BAND, _BAND + 1):  # clear row i: H[i, i − o] sits at band[BAND + o, i − o]
            j = rows - o
            ok = (j >= 0) & (j < m)
            abm[2 * _BAND + o, j[ok]] = 0.0
        abm[2 * _BAND, rows] = 1.0
        b = np.asfortranarray(rhs[:, axis])
        b[rows] = values[rows][:, axis] / scale[rows, None]
        lu, piv, x, info = _gbsv(_BAND, _BAND, abm, b, overwrite_ab=True, overwrite_b=True)
        if info != 0:
            raise ValueError(f"junction system is singular (LAPACK gbsv info {info})")
        solution[:, axis] = x
    solution *= scale[:, None]
    return solution[0::2], solution[1::2]


def solve_quintics(waypoints_ned_m: ArrayLike, durations_s: ArrayLike,
                   fixed_velocity_ned_m_s: ArrayLike | None = None, stop: ArrayLike | None = None,
                   c3: float = 1.0, jerk_weight_s2: float = 0.0, tau: bool = False) -> FloatArray:
    """PiecewiseQuintic coefficients `(6, N-1, 3)` through the waypoints with optimal junctions.

    Arguments as in `junction_states`; C2 at every junction by construction. `tau=True`
    returns ascending τ-coefficients instead (`quintic.quintic_tau_coefficients`).
    """
    p = np.asarray(waypoints_ned_m, dtype=float)
    v, a = junction_states(p, durations_s, fixed_velocity_ned_m_s, stop, c3, jerk_weight_s2)
    make = quintic_tau_coefficients if tau else quintic_coefficients
    return make(p[:-1], v[:-1], a[:-1], p[1:], v[1:], a[1:], durations_s)

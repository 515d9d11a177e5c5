"""Closed-form quintic segments with position, velocity and acceleration fixed at both ends.

Every function is vectorised over segments. Each segment is solved in normalised time
τ = s/T ∈ [0, 1] (s local time, T duration), where the boundary-to-coefficient map is one
constant 6×6 matrix, so conditioning does not depend on T. Results come out in the
`PiecewiseQuintic` layout: `(6, K, 3)`, highest power first, local time s in seconds.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


_MATMUL_BLOCK = 1024  # columns (or rows) per BLAS call


def small_matmul(a: FloatArray, b: FloatArray) -> FloatArray:
    """a @ b for a thin product: a small constant matrix and a wide one, either way round
    (`(m, j) @ (j, K)` or `(K, j) @ (j, n)`, with m, j, n ≤ 64 and K large).

    BLAS in blocks of _MATMUL_BLOCK along the wide side: a product that small stays on one
    thread (measured CPU = wall clock), where whole 10 000-segment products make OpenBLAS
    start threads that only cost CPU on shared cores (2× slower), and it is ~4× faster than
    einsum's loop.
    """
    wide_rows = a.shape[0] > b.shape[1]
    size = a.shape[0] if wide_rows else b.shape[1]
    if size <= _MATMUL_BLOCK:
        return a @ b
    out = np.empty((a.shape[0], b.shape[1]))
    for lo in range(0, size, _MATMUL_BLOCK):
        block = slice(lo, lo + _MATMUL_BLOCK)
        if wide_rows:
            np.matmul(a[block], b, out=out[block])
        else:
            np.matmul(a, b[:, block], out=out[:, block])
    return out


def _boundary_matrix() -> FloatArray:
    """B with [x(0), x'(0), x''(0), x(1), x'(1), x''(1)] = B @ c, c ascending powers of τ."""
    b = np.zeros((6, 6))
    for j in range(6):
        b[0, j] = 1.0 if j == 0 else 0.0
        b[1, j] = 1.0 if j == 1 else 0.0
        b[2, j] = 2.0 if j == 2 else 0.0
        b[3, j] = 1.0
        b[4, j] = j
        b[5, j] = j * (j - 1)
    return b


# Boundary values in τ units, Y = [p0, v0·T, a0·T², p1, v1·T, a1·T²] → ascending τ coefficients.
BOUNDARY_TO_COEFFICIENTS: FloatArray = np.linalg.inv(_boundary_matrix())
BOUNDARY_TO_COEFFICIENTS[np.abs(BOUNDARY_TO_COEFFICIENTS) < 1e-12] = 0.0


def _gram(order: int) -> FloatArray:
    """G[i, j] = ∫₀¹ (dⁿτ^i/dτⁿ)(dⁿτ^j/dτⁿ) dτ for n = order, i, j = 0..5 (ascending)."""
    g = np.zeros((6, 6))
    for i in range(order, 6):
        fi = np.prod(np.arange(i - order + 1, i + 1))
        for j in range(order, 6):
            fj = np.prod(np.arange(j - order + 1, j + 1))
            g[i, j] = fi * fj / (i + j - 2 * order + 1)
    return g


ACCELERATION_GRAM: FloatArray = _gram(2)
JERK_GRAM: FloatArray = _gram(3)
_ENERGY_GRAMS = np.vstack([ACCELERATION_GRAM, JERK_GRAM])  # (12, 6)
_BLOCK = 4096  # segments per block in the energy sums


def quintic_tau_coefficients(p0: ArrayLike, v0: ArrayLike, a0: ArrayLike, p1: ArrayLike,
                             v1: ArrayLike, a1: ArrayLike, durations_s: ArrayLike) -> FloatArray:
    """Ascending τ-coefficients `(6, K, 3)` of the quintics meeting the end states.

    p*, v*, a*: `(K, 3)` positions (m), velocities (m/s), accelerations (m/s²) at the start (0)
    and end (1) of each segment; durations_s `(K,)`. x(τ) = Σ_j c_j τ^j with τ = s/T.
    """
    t = np.asarray(durations_s, dtype=float)[:, None]
    y = np.stack([np.asarray(p0, float), np.asarray(v0, float) * t, np.asarray(a0, float) * t * t,
                  np.asarray(p1, float), np.asarray(v1, float) * t, np.asarray(a1, float) * t * t])
    return small_matmul(BOUNDARY_TO_COEFFICIENTS, y.reshape(6, -1)).reshape(y.shape)


def _powers(base: FloatArray) -> FloatArray:
    """`(6, K)` base^0 … base^5 by repeated products (cheaper than pow)."""
    out = np.empty((6, base.size))
    out[0] = 1.0
    for j in range(1, 6):
        np.multiply(out[j - 1], base, out=out[j])
    return out


def tau_to_local(tau_coefficients: FloatArray, durations_s: ArrayLike) -> FloatArray:
    """Ascending τ-coefficients `(6, K, 3)` → PiecewiseQuintic layout (highest power first, s)."""
    t = np.asarray(durations_s, dtype=float)
    return (tau_coefficients * _powers(1.0 / t)[:, :, None])[::-1]  # c_j / T^j


def local_to_tau(coefficients: FloatArray, durations_s: ArrayLike) -> FloatArray:
    """PiecewiseQuintic coefficients `(6, K, 3)` → ascending τ-coefficients (inverse of tau_to_local)."""
    t = np.asarray(durations_s, dtype=float)
    return np.asarray(coefficients, dtype=float)[::-1] * _powers(t)[:, :, None]


def tau_derivative_basis(tau: ArrayLike, order: int) -> FloatArray:
    """`(P, 6)` matrix B with B @ c = the `order`-th τ-derivative at the points `tau` `(P,)`
    of ascending τ-coefficients c `(6, M)` (divide by T^order for the physical derivative)."""
    x = np.asarray(tau, dtype=float)[:, None]
    j = np.arange(6)
    falling = np.ones(6)
    for i in range(order):  # j (j-1) … (j-order+1)
        falling = falling * (j - i)
    return np.where(j >= order, falling * x ** np.maximum(j - order, 0), 0.0)


def tau_samples(tau_coefficients: FloatArray, basis: FloatArray) -> FloatArray:
    """`(P, K, A)` = basis `(P, 6)` applied to ascending τ-coefficients `(6, K, A)`."""
    shape = (basis.shape[0],) + tau_coefficients.shape[1:]
    return small_matmul(basis, tau_coefficients.reshape(6, -1)).reshape(shape)


def quintic_coefficients(p0: ArrayLike, v0: ArrayLike, a0: ArrayLike, p1: ArrayLike,
                         v1: ArrayLike, a1: ArrayLike, durations_s: ArrayLike) -> FloatArray:
    """PiecewiseQuintic coefficients `(6, K, 3)` (highest power first, local time in s).

    Inputs as in `quintic_tau_coefficients`: `(K, 3)` end states, `(K,)` durations in s.
    """
    tau = quintic_tau_coefficients(p0, v0, a0, p1, v1, a1, durations_s)
    return tau_to_local(tau, durations_s)


def energies(coefficients: FloatArray, durations_s: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """`(K,)` exact ∫‖a‖²dt (m²/s³) and ∫‖jerk‖²dt (m²/s⁵) per segment, in one pass."""
    t = np.asarray(durations_s, dtype=float)
    return tau_energies(local_to_tau(coefficients, t), t)


def tau_energies(tau_coefficients: FloatArray, durations_s: ArrayLike
                 ) -> tuple[FloatArray, FloatArray]:
    """`energies` from ascending τ-coefficients `(6, K, 3)` (blocks of segments stay in cache)."""
    t = np.asarray(durations_s, dtype=float)
    acc, jerk = np.empty(t.size), np.empty(t.size)
    for lo in range(0, t.size, _BLOCK):
        hi = min(lo + _BLOCK, t.size)
        c = np.ascontiguousarray(tau_coefficients[:, lo:hi]).reshape(6, -1)
        both = small_matmul(_ENERGY_GRAMS, c)  # (12, 3k): G_a c over G_j c
        acc[lo:hi] = (c * both[:6]).sum(axis=0).reshape(-1, 3).sum(axis=1)  # cᵀGc per column
        jerk[lo:hi] = (c * both[6:]).sum(axis=0).reshape(-1, 3).sum(axis=1)
    return acc / t**3, jerk / t**5


def acceleration_energy(coefficients: FloatArray, durations_s: ArrayLike) -> FloatArray:
    """`(K,)` exact ∫₀ᵀ ‖a‖² dt per segment in m²/s³, from PiecewiseQuintic coefficients."""
    return energies(coefficients, durations_s)[0]


def jerk_energy(coefficients: FloatArray, durations_s: ArrayLike) -> FloatArray:
    """`(K,)` exact ∫₀ᵀ ‖jerk‖² dt per segment in m²/s⁵, from PiecewiseQuintic coefficients."""
    return energies(coefficients, durations_s)[1]


def stationary_coefficients(positions_ned_m: ArrayLike) -> FloatArray:
    """`(6, K, 3)` coefficients of segments resting at `(K, 3)` positions (holds)."""
    p = np.asarray(positions_ned_m, dtype=float)
    c = np.zeros((6,) + p.shape)
    c[5] = p
    return c


def segment_cost_matrices(durations_s: ArrayLike, c3: float, jerk_weight: float) -> FloatArray:
    """`(K, 6, 6)` Q with c3·∫‖a‖² + w·∫‖j‖² = yᵀ Q y per axis, y = [p0, v0, a0, p1, v1, a1].

    Physical boundary values (m, m/s, m/s²); durations_s `(K,)`; jerk_weight w in s².
    Entry (i, j) is c3·G_a[i, j]·T^(e_i+e_j−3) + w·G_j[i, j]·T^(e_i+e_j−5) with e = (0,1,2,0,1,2):
    one (K, 7) × (7, 36) product over the powers T^-5 … T^1.
    """
    t = np.asarray(durations_s, dtype=float)
    powers = np.empty((t.size, 7))
    powers[:, 6] = t
    powers[:, 5] = 1.0
    powers[:, 4] = 1.0 / t
    for col in range(3, -1, -1):  # T^-2 … T^-5 by products: cheaper than pow
        powers[:, col] = powers[:, col + 1] * powers[:, 4]
    return small_matmul(powers, _cost_table(c3, jerk_weight)).reshape(-1, 6, 6)


def junction_cost_rows(durations_s: ArrayLike, c3: float, jerk_weight: float) -> FloatArray:
    """`(K, 4, 6)` rows v0, a0, v1, a1 of `segment_cost_matrices` (all the junction solve uses)."""
    t = np.asarray(durations_s, dtype=float)
    powers = np.empty((t.size, 7))
    powers[:, 6] = t
    powers[:, 5] = 1.0
    powers[:, 4] = 1.0 / t
    for col in range(3, -1, -1):
        powers[:, col] = powers[:, col + 1] * powers[:, 4]
    table = _cost_table(c3, jerk_weight).reshape(7, 6, 6)[:, [1, 2, 4, 5], :].reshape(7, 24)
    return small_matmul(powers, table).reshape(-1, 4, 6)


def _cost_table(c3: float, jerk_weight: float) -> FloatArray:
    m = BOUNDARY_TO_COEFFICIENTS
    ga = m.T @ ACCELERATION_GRAM @ m
    gj = m.T @ JERK_GRAM @ m
    e = np.array([0, 1, 2, 0, 1, 2])
    exponent = e[:, None] + e[None, :]
    table = np.zeros((7, 6, 6))
    for m_exp in range(-5, 2):  # row m_exp + 5 multiplies T^m_exp
        table[m_exp + 5] += np.where(exponent - 3 == m_exp, c3 * ga, 0.0)
        table[m_exp + 5] += np.where(exponent - 5 == m_exp, jerk_weight * gj, 0.0)
    return table.reshape(7, 36)


Vec3 = tuple[float, float, float]


def quintic_state(axes: "list[list[float]]", s: float) -> tuple[Vec3, Vec3, Vec3]:
    """Position, velocity and acceleration of one quintic at local time `s` (s), plain
    floats (per tick, no numpy): `axes` holds per axis its 6 coefficients, highest power
    first (units m/s^j). Horner's scheme; the one scalar evaluator of a quintic."""
    pos, vel, acc = [], [], []
    for c0, c1, c2, c3, c4, c5 in axes:
        pos.append(((((c0 * s + c1) * s + c2) * s + c3) * s + c4) * s + c5)
        vel.append((((5.0 * c0 * s + 4.0 * c1) * s + 3.0 * c2) * s + 2.0 * c3) * s + c4)
        acc.append(((20.0 * c0 * s + 12.0 * c1) * s + 6.0 * c2) * s + 2.0 * c3)
    return (pos[0], pos[1], pos[2]), (vel[0], vel[1], vel[2]), (acc[0], acc[1], acc[2])

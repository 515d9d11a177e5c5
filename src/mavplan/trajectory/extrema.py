"""Exact per-segment maxima of speed, acceleration and tilt, from polynomial extrema.

Per segment (normalised time τ ∈ [0, 1]) the five quantities are
  0 horizontal speed ‖(v_n, v_e)‖     f = ‖x_h'‖²            stationary where f' = 0 (deg 7)
  1 vertical speed |v_d|               f = x_d'²              stationary where x_d'' = 0 (deg 3)
  2 horizontal acceleration ‖(a_n, a_e)‖  f = ‖x_h''‖²        deg 5
  3 vertical acceleration |a_d|        f = x_d''²             stationary where x_d''' = 0 (deg 2)
  4 tilt of the thrust (a_n, a_e, a_d − g) from the vertical: f = atan2(‖x_h''‖, u) in degrees,
    u = gT² − x_d''; stationary where h'u + 2h·x_d''' = 0 (deg 8), h = ‖x_h''‖², for either sign
    of u, so a thrust turned downward (a_d ≥ g, tilt > 90°) is still exact
The maximum is the largest f over τ = 0, τ = 1 and the real roots of the stationarity
polynomial R in (0, 1) (`roots.real_roots`: Bernstein subdivision and bracketed refinement).
A Bernstein-hull upper bound (after one de Casteljau split, which tightens it about 4×: at
10 000 segments near their speed limit it leaves 9 of 2 032 to the root search) first clears
segments that can neither exceed the threshold nor hold the global peak.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavplan.mission.model import GRAVITY_M_S2, Limits
from mavplan.trajectory.quintic import local_to_tau, small_matmul, tau_derivative_basis
from mavplan.trajectory.roots import (BERN3, DEG, deriv, horner, pad, poly_mul, real_roots,
                                     split_hull)

FloatArray = NDArray[np.float64]
QUANTITIES = ("horizontal_speed_m_s", "vertical_speed_m_s", "horizontal_acceleration_m_s2",
              "vertical_acceleration_m_s2", "tilt_deg")
_CHUNK = 4096  # segments per block: working arrays stay in cache and memory is reused
_TIE = 1e-12  # relative rounding allowance when a hull bound meets a known value


def limit_vector(limits: Limits) -> FloatArray:
    """`(5,)` thresholds in QUANTITIES order; horizontal acceleration is the effective one."""
    return np.array([limits.horizontal_speed_m_s, limits.vertical_speed_m_s,
                     limits.effective_horizontal_acceleration_m_s2,
                     limits.vertical_acceleration_m_s2, limits.tilt_max_deg])


@dataclass(frozen=True)
class SegmentMaxima:
    """Per-quantity, per-segment maxima, shapes `(5, K)` in QUANTITIES order.

    value: the exact maximum where `exact`, else a Bernstein-hull upper bound (the segment can
    neither exceed the threshold nor hold the global peak). time_s: local time of the maximum
    (NaN where not exact).
    """

    value: FloatArray
    time_s: FloatArray
    exact: NDArray[np.bool_]

    def peak(self, quantity: int) -> tuple[float, int, float]:
        """(value, segment, local time s) of the largest exact maximum of one quantity."""
        v = np.where(self.exact[quantity], self.value[quantity], -np.inf)
        k = int(np.argmax(v))
        return float(self.value[quantity, k]), k, float(self.time_s[quantity, k])


def _quantities(tau_c: FloatArray, durations_s: FloatArray, wanted: tuple[int, ...]
                ) -> tuple[dict[int, FloatArray], FloatArray, FloatArray, FloatArray]:
    """Numerators f of the `wanted` quantities, tilt denominator u, and the vertical
    acceleration and jerk in τ units (x_d'', x_d''').

    tau_c: `(6, K, 3)` ascending τ-coefficients; every output is coefficient-major `(d+1, K)`,
    f padded to degree DEG.
    """
    c = tau_c
    vel = c[1:] * np.arange(1, 6)[:, None, None]
    acc = vel[1:] * np.arange(1, 5)[:, None, None]
    jd = acc[1:, :, 2] * np.arange(1, 4)[:, None]
    vn, ve, vd = vel[..., 0], vel[..., 1], vel[..., 2]
    an, ae, ad = acc[..., 0], acc[..., 1], acc[..., 2]
    u = -ad
    u[0] += GRAVITY_M_S2 * durations_s**2
    numer = {}
    size = DEG + 1
    if 0 in wanted:
        numer[0] = poly_mul(vn, vn, size) + poly_mul(ve, ve, size)
    if 1 in wanted:
        numer[1] = poly_mul(vd, vd, size)
    if 2 in wanted or 4 in wanted:
        ha = poly_mul(an, an, size) + poly_mul(ae, ae, size)
        for q in (2, 4):
            if q in wanted:
                numer[q] = ha
    if 3 in wanted:
        numer[3] = poly_mul(ad, ad, size)
    return numer, u, ad, jd


def _stationarity(q: int, f: FloatArray, u: FloatArray, ad: FloatArray, jd: FloatArray
                  ) -> FloatArray:
    """`(DEG+1, M)` polynomial R whose roots in (0, 1) hold the interior extrema of quantity q
    (module docstring), for the M columns given: numerator f, u, x_d'' and x_d''' of them."""
    if q in (0, 2):
        return pad(deriv(f))
    if q == 1:
        return pad(ad)
    if q == 3:
        return pad(jd)
    dha = deriv(f)[:6]  # ‖x_h''‖² has degree 6
    return poly_mul(dha, u, DEG + 1) + 2.0 * poly_mul(f[:7], jd, DEG + 1)


def _tilt_deg(h: FloatArray, u: FloatArray) -> FloatArray:
    """Tilt in degrees from h = ‖x_h''‖² and u = gT² − x_d'' (τ units; the T² cancels)."""
    return np.degrees(np.arctan2(np.sqrt(np.maximum(h, 0.0)), u))


def _to_physical(q: int, f: FloatArray, t: FloatArray) -> FloatArray:
    """Internal value f of quantity q on segments of duration t → physical unit."""
    if q == 4:
        return f
    root = np.sqrt(np.maximum(f, 0.0))
    return root / t if q <= 1 else root / t**2


def _to_f(q: int, value: FloatArray, t: FloatArray) -> FloatArray:
    """Physical value → internal f (inverse of _to_physical)."""
    if q == 4:
        return value + 0.0 * t
    return (value * t) ** 2 if q <= 1 else (value * t * t) ** 2


def segment_maxima(coefficients: FloatArray, durations_s: ArrayLike,
                   thresholds: ArrayLike | None = None, prefilter: bool = True,
                   global_peak: bool = True,
                   quantities: tuple[int, ...] = (0, 1, 2, 3, 4),
                   lower_bounds: ArrayLike | None = None, tau: bool = False) -> SegmentMaxima:
    """Maxima of the five QUANTITIES on every segment of a PiecewiseQuintic.

    coefficients `(6, K, 3)` (highest power first, local time s); durations_s `(K,)`;
    thresholds `(5,)` physical (e.g. `limit_vector(limits)`), None = no limit. With
    `prefilter`, segments whose hull bound is at most the threshold (and, with `global_peak`,
    at most a lower bound of the global peak, so `SegmentMaxima.peak` stays exact) keep the
    bound instead of the exact value; `prefilter=False` computes every segment exactly.
    `quantities` restricts the work to those rows (indices into QUANTITIES); the others are NaN.
    `lower_bounds` `(5,)`: values each quantity is known to reach somewhere (e.g. the largest
    samples of `sampled_maxima`); they tighten the global-peak filter. `tau=True`: the
    coefficients are already ascending τ-coefficients (`quintic.local_to_tau`).
    """
    t = np.asarray(durations_s, dtype=float)
    k = t.size
    value = np.full((5, k), np.nan)
    time = np.full((5, k), np.nan)
    exact = np.zeros((5, k), bool)
    thr = np.full(5, np.inf) if thresholds is None else np.asarray(thresholds, float)
    lower = None if lower_bounds is None else np.asarray(lower_bounds, float)
    pending: list[tuple[int, NDArray[np.intp], FloatArray, FloatArray, FloatArray]] = []
    # Blocks that stay in cache; each block's peak is exact, so the max is too. The few
    # segments left to the root search are collected over all blocks and solved in one call.
    for lo in range(0, k, _CHUNK):
        hi = min(lo + _CHUNK, k)
        c = coefficients[:, lo:hi]
        _filter_block(c if tau else local_to_tau(c, t[lo:hi]), t[lo:hi], lo, thr, prefilter,
                      global_peak, tuple(quantities), lower, value, time, exact, pending)
    if not pending:
        return SegmentMaxima(value, time, exact)
    qid = np.concatenate([np.full(item[1].size, item[0]) for item in pending])
    seg = np.concatenate([item[1] for item in pending])
    f_all, u_all, r_all = (np.concatenate([item[i] for item in pending], axis=1) for i in (2, 3, 4))
    best, best_tau = _exact_best(f_all, u_all, qid == 4, r_all)
    for q in quantities:
        sel = qid == q
        rows = seg[sel]
        value[q, rows] = best[sel] if q == 4 else _to_physical(q, best[sel], t[rows])
        time[q, rows] = best_tau[sel] * t[rows]
        exact[q, rows] = True
    return SegmentMaxima(value, time, exact)


def _filter_block(tau_c: FloatArray, t: FloatArray, offset: int, thr: FloatArray,
                  prefilter: bool, global_peak: bool, quantities: tuple[int, ...],
                  lower_bounds: FloatArray | None, value: FloatArray, time: FloatArray,
                  exact: NDArray[np.bool_], pending: list) -> None:
    """Hull bounds (exact values where a bound is tight) of one block of segments, written into
    value/time/exact from column `offset`; the segments still needing the root search are
    appended to `pending` as (quantity, global columns, f, u, R)."""
    k = t.size
    cols = slice(offset, offset + k)
    numer, u, ad, jd = _quantities(tau_c, t, quantities)
    u_min = small_matmul(BERN3, u).min(axis=0)
    half = np.full(k, 0.5)
    hulls: dict[int, FloatArray] = {}  # tilt shares ‖x_h''‖²'s bound with quantity 2
    for q in quantities:
        f = numer[q]
        hull = split_hull(f) if q != 4 or 2 not in hulls else hulls[2]
        hulls[q] = hull
        f0, f1, fm = f[0], f.sum(axis=0), horner(f, half)
        if q == 4:  # tilt grows with ‖a_h‖ and shrinks with u: bound by (max ‖a_h‖, min u)
            hull = _tilt_deg(hull, u_min)
            f0, f1 = _tilt_deg(f0, u[0]), _tilt_deg(f1, u.sum(axis=0))
            fm = _tilt_deg(fm, horner(u, half))
        # Values reached at τ = 0, ½, 1: where the split hull can be tight.
        known = np.maximum.reduce([f0, fm, f1])
        value[q, cols] = _to_physical(q, hull, t)
        need = np.ones(k, bool)
        if prefilter:
            level = _to_f(q, np.full(k, thr[q]), t)
            if global_peak:
                reached = _to_physical(q, known, t).max(initial=0.0)
                if lower_bounds is not None:
                    reached = max(reached, float(lower_bounds[q]))
                level = np.minimum(level, _to_f(q, np.full(k, reached), t) * (1.0 + _TIE))
            need = hull > level
        # A cleared segment whose bound is met at τ = 0, ½ or 1 has its exact maximum there (this
        # keeps the global peak exact when it sits on a junction or on the split point).
        tight = np.flatnonzero(~need & (hull <= known * (1.0 + _TIE)))
        exact[q, offset + tight] = True
        value[q, offset + tight] = _to_physical(q, known[tight], t[tight])
        f0, f1, fm = f0[tight], f1[tight], fm[tight]
        where = np.where(f1 >= np.maximum(f0, fm), 1.0, np.where(fm >= f0, 0.5, 0.0))
        time[q, offset + tight] = where * t[tight]
        rows = np.flatnonzero(need)
        if rows.size:
            fr, ur = f[:, rows], u[:, rows]
            pending.append((q, offset + rows, fr, ur,
                            _stationarity(q, fr, ur, ad[:, rows], jd[:, rows])))


def vertical_speed_peaks(coefficients: FloatArray, durations_s: ArrayLike, tau: bool = False
                         ) -> tuple[float, float]:
    """(peak climb, peak descent) in m/s over the whole trajectory: the largest −v_d and the
    largest v_d (0 where it never climbs or never descends), exact.

    QUANTITIES' vertical speed is |v_d|; a vehicle limits climb and descent separately, so
    the sign matters here. Per segment v_d is a quartic in τ: its extrema lie at τ = 0, τ = 1
    or a real root in (0, 1) of the cubic x_d'' (`roots.real_roots`). Arguments as in
    `segment_maxima`."""
    t = np.asarray(durations_s, dtype=float)
    climb = descent = 0.0
    for lo in range(0, t.size, _CHUNK):
        hi = min(lo + _CHUNK, t.size)
        c = coefficients[:, lo:hi] if tau else local_to_tau(coefficients[:, lo:hi], t[lo:hi])
        vd = c[1:, :, 2] * np.arange(1, 6)[:, None]   # (5, k) ascending dx_d/dτ
        root_col, root_tau = real_roots(pad(deriv(vd)))
        n = hi - lo
        cols = np.concatenate([np.arange(n), np.arange(n), root_col])
        taus = np.concatenate([np.zeros(n), np.ones(n), root_tau])
        v = horner(vd[:, cols], taus) / t[lo:hi][cols]   # m/s, down positive
        climb, descent = max(climb, float(-v.min())), max(descent, float(v.max()))
    return climb, descent


_SAMPLE_TAU = np.linspace(0.0, 1.0, 17)
# d/dτ and d²/dτ² of the monomials τ^j at the sample points: (17, 6) each.
_VEL_BASIS = tau_derivative_basis(_SAMPLE_TAU, 1)
_ACC_BASIS = tau_derivative_basis(_SAMPLE_TAU, 2)
# Without their all-zero columns (τ^0 for velocity, τ^0 and τ^1 for acceleration): the same
# sums of products, fewer of them.
_VEL_BASIS_1 = np.ascontiguousarray(_VEL_BASIS[:, 1:])
_ACC_BASIS_2 = np.ascontiguousarray(_ACC_BASIS[:, 2:])


def sampled_maxima(coefficients: FloatArray, durations_s: ArrayLike, tau: bool = False
                   ) -> SegmentMaxima:
    """Largest of 17 evenly spaced samples per segment of each quantity (an under-estimate).

    Cheap stretch factors for time allocation (two small matrix products, no roots); never a
    verification: every value is marked not exact, times are NaN. `tau=True`: ascending
    τ-coefficients, as in `segment_maxima`.
    """
    t = np.asarray(durations_s, dtype=float)
    if t.size > _CHUNK:
        parts = [sampled_maxima(coefficients[:, i:i + _CHUNK], t[i:i + _CHUNK], tau)
                 for i in range(0, t.size, _CHUNK)]
        return SegmentMaxima(*(np.concatenate([getattr(p, name) for p in parts], axis=1)
                               for name in ("value", "time_s", "exact")))
    c = coefficients if tau else local_to_tau(coefficients, t)
    axes = [np.ascontiguousarray(c[1:, :, a]) for a in range(3)]  # (5, K) per axis, τ¹…τ⁵
    vn, ve, vd = (small_matmul(_VEL_BASIS_1, x) for x in axes)  # (17, K), τ units
    an, ae, ad = (small_matmul(_ACC_BASIS_2, x[1:]) for x in axes)
    hacc = an * an
    hacc += ae * ae
    np.sqrt(hacc, out=hacc)  # ≥ +0
    # The tilt is largest where cot = u/‖a_h‖ is smallest (u = gT² − a_d in τ units). Where
    # ‖a_h‖ = 0, u/+0 is ±∞ by the sign of u, and 0/0 (u = +0) counts as +∞.
    u = GRAVITY_M_S2 * t * t - ad
    with np.errstate(divide="ignore", invalid="ignore"):
        cot = u / hacc
    cot[np.isnan(cot)] = np.inf
    speed2 = vn * vn
    speed2 += ve * ve
    value = np.stack([np.sqrt(speed2.max(axis=0)) / t, np.abs(vd).max(axis=0) / t,
                      hacc.max(axis=0) / (t * t), np.abs(ad).max(axis=0) / (t * t),
                      np.degrees(np.arctan2(1.0, cot.min(axis=0)))])
    return SegmentMaxima(value, np.full_like(value, np.nan), np.zeros_like(value, dtype=bool))


def _exact_best(f: FloatArray, u: FloatArray, tilt: NDArray[np.bool_], r: FloatArray
                ) -> tuple[FloatArray, FloatArray]:
    """Exact maximum of f (tilt in degrees where `tilt`) per column: ends and roots of r."""
    n = f.shape[1]
    root_col, root_tau = real_roots(r)
    cand_col = np.concatenate([np.arange(n), np.arange(n), root_col])
    cand_tau = np.concatenate([np.zeros(n), np.ones(n), root_tau])
    cand_f = horner(f[:, cand_col], cand_tau)
    is_tilt = tilt[cand_col]
    if np.any(is_tilt):  # tilt in degrees; atan2 stays exact where a_d ≥ g turns the thrust down
        uc = horner(u[:, cand_col[is_tilt]], cand_tau[is_tilt])
        cand_f[is_tilt] = _tilt_deg(cand_f[is_tilt], uc)
    best = np.full(n, -np.inf)
    np.maximum.at(best, cand_col, cand_f)
    hit = np.flatnonzero(cand_f >= best[cand_col])
    best_tau = np.empty(n)
    best_tau[cand_col[hit]] = cand_tau[hit]
    return best, best_tau

"""Polynomial helpers for exact extrema: products, Bernstein form, real-root isolation.

Polynomials are stored coefficient-major: `(d+1, M)` ascending powers of τ ∈ [0, 1], one
column per polynomial, so every step is a contiguous vector operation over the M columns.

`real_roots` isolates the real roots in (0, 1) by Bernstein subdivision — Descartes' rule of
signs on the Bernstein coefficients is exact for 0 or 1 sign change — and refines each in its
bracket by Illinois false position evaluated in the sub-interval's Bernstein basis (stable
where the monomial form cancels, e.g. beside a root at a segment end). The Bernstein basis
needs no leading coefficient, so a near-zero leading coefficient (a degenerate degree) is
harmless. Any degree n ≥ 1 works (the row count of the input gives it); the Bernstein and
halving matrices of each degree are built once and cached.
"""

from __future__ import annotations

from functools import lru_cache
from math import comb

import numpy as np
from numpy.typing import NDArray

from mavplan.trajectory.quintic import small_matmul

FloatArray = NDArray[np.float64]
DEG = 8  # common degree of the polynomials of the limit checks (extrema.py)
_MAX_DEPTH = 40
_ILLINOIS_STEPS = 18
_NEWTON_MAX_STEPS = 80  # bisection alone would need ~60 to reach rounding level
_NEWTON_FREE_STEPS = 3
_LAST_STEP = 1e-9  # in τ
_ROUNDING_FACTOR = 4.0  # |p| ≤ this·(n+1)·eps·Σ|c_j||x|^j is rounding noise (Horner's bound)
_FLAT = 1e-13  # a sub-interval where |R| ≤ _FLAT·max|R| is flat: its midpoint stands for it
_TINY = 1e-280  # |R| below this everywhere is flat too (_FLAT·max|R| would underflow)
# A polynomial of degree n has at most n real roots, so a column with more live sub-intervals
# than _LIVE_PER_DEGREE·n is sign noise (values near underflow): its midpoints stand for them,
# which bounds the work per column instead of letting it double at every level.
_LIVE_PER_DEGREE = 4


def poly_mul(p: FloatArray, q: FloatArray, size: int | None = None) -> FloatArray:
    """Product of ascending polynomials `(m+1, M)`, `(n+1, M)` → `(m+n+1, M)`, or zero-padded
    to `size` rows."""
    m, n = p.shape[0], q.shape[0]
    out = np.zeros((max(m + n - 1, size or 0), p.shape[1]))
    for i in range(m):  # m ≤ 9 powers: a short loop, vectorised over the M polynomials
        out[i:i + n] += p[i] * q
    return out


def deriv(p: FloatArray) -> FloatArray:
    """Derivative `(d, M)` of ascending polynomials `(d+1, M)`."""
    return p[1:] * np.arange(1, p.shape[0])[:, None]


def pad(p: FloatArray, size: int = DEG + 1) -> FloatArray:
    """The same polynomials with zero high-order coefficients up to `size` rows."""
    out = np.zeros((size, p.shape[1]))
    out[:p.shape[0]] = p
    return out


def bernstein_matrix(n: int) -> FloatArray:
    """M with bernstein = M.T @ monomial (coefficient-major) for degree n on [0, 1]."""
    m = np.zeros((n + 1, n + 1))
    for k in range(n + 1):
        for j in range(k + 1):
            m[j, k] = comb(k, j) / comb(n, j)
    return m


def _halving_matrices(n: int) -> tuple[FloatArray, FloatArray]:
    """Bernstein coefficients on [0, ½] and [½, 1]: left.T @ b, right.T @ b (de Casteljau)."""
    left = np.zeros((n + 1, n + 1))
    right = np.zeros((n + 1, n + 1))
    for r in range(n + 1):
        for i in range(r + 1):
            left[i, r] = comb(r, i) / 2.0**r
        for i in range(r, n + 1):
            right[i, r] = comb(n - r, i - r) / 2.0 ** (n - r)
    return left, right


@lru_cache(maxsize=None)
def bernstein_transform(n: int) -> FloatArray:
    """`(n+1, n+1)` matrix T with T @ p = Bernstein coefficients on [0, 1] of ascending
    polynomials p `(n+1, M)` (cached per degree; do not modify)."""
    return np.ascontiguousarray(bernstein_matrix(n).T)


@lru_cache(maxsize=None)
def halving_transforms(n: int) -> tuple[FloatArray, FloatArray]:
    """(left, right) with left @ b, right @ b the Bernstein coefficients on [0, ½] and [½, 1]
    of Bernstein coefficients b `(n+1, M)` on [0, 1] (cached per degree; do not modify)."""
    left, right = _halving_matrices(n)
    return np.ascontiguousarray(left.T), np.ascontiguousarray(right.T)


@lru_cache(maxsize=None)
def _binomials(n: int) -> FloatArray:
    """`(n+1, 1)` binomial coefficients C(n, k)."""
    return np.array([comb(n, k) for k in range(n + 1)], dtype=float)[:, None]


BERN = bernstein_transform(DEG)  # BERN @ p: Bernstein coefficients
BERN3 = bernstein_transform(3)
_LEFT, _RIGHT = halving_transforms(DEG)
_HULL_LEFT, _HULL_RIGHT = _LEFT @ BERN, _RIGHT @ BERN  # monomial → Bernstein on each half


def split_hull(p: FloatArray) -> FloatArray:
    """`(M,)` upper bound on [0, 1] of ascending polynomials `(DEG+1, M)`: the largest Bernstein
    coefficient over the two halves (one de Casteljau split; the bound's excess shrinks ~4×)."""
    return np.maximum(small_matmul(_HULL_LEFT, p).max(axis=0),
                      small_matmul(_HULL_RIGHT, p).max(axis=0))


def horner(coefficients: FloatArray, tau: FloatArray) -> FloatArray:
    """Values of ascending polynomials `(d+1, M)` at `(M,)` points."""
    out = coefficients[-1].copy()
    for j in range(coefficients.shape[0] - 2, -1, -1):
        out *= tau
        out += coefficients[j]
    return out


def real_roots(r: FloatArray, precise: bool = False, flat_floor: float = 0.0
               ) -> tuple[NDArray[np.intp], FloatArray]:
    """Real roots in (0, 1) of ascending polynomials `(n+1, M)`, any degree n ≥ 1:
    (column index, τ), flat.

    Default refinement: Illinois steps in the Bernstein basis, which leave a root off by up to
    ~1e-6 in τ in rare columns (harmless at an extremum, where the value is flat).
    precise=True: safeguarded Newton (`_newton`) to rounding level, for roots whose position
    matters (piece boundaries, crossings), and cheaper per root.
    flat_floor: a sub-interval where |r| ≤ flat_floor is flat too (its midpoint stands for
    it), so a polynomial that is rounding noise in absolute terms (a derivative of a motion
    that does not happen) costs one level, not the full depth.
    """
    n = r.shape[0] - 1
    if n < 1:
        raise ValueError(f"real_roots needs degree >= 1, got {r.shape[0]} coefficient rows")
    left_t, right_t = halving_transforms(n)
    max_live = _LIVE_PER_DEGREE * n
    b = small_matmul(bernstein_transform(n), r)
    m = r.shape[1]
    if m == 0:
        return np.zeros(0, np.intp), np.zeros(0)
    cols = np.arange(m)
    lo = np.zeros(m)
    width = np.ones(m)
    flat_level = np.maximum(_FLAT * np.abs(b).max(axis=0), max(_TINY, flat_floor))
    out_cols, out_tau = [], []
    lo_iso, w_iso, col_iso, b_iso = [], [], [], []
    for _ in range(_MAX_DEPTH):
        if cols.size == 0:
            break
        flat = np.abs(b).max(axis=0) <= flat_level[cols]
        changes = (b[:-1] * b[1:] <= 0).sum(axis=0)
        isolated = (changes == 1) & ~flat
        out_cols.append(cols[flat])
        out_tau.append(lo[flat] + 0.5 * width[flat])
        col_iso.append(cols[isolated])
        lo_iso.append(lo[isolated])
        w_iso.append(width[isolated])
        b_iso.append(b[:, isolated])
        split = (changes > 1) & ~flat
        crowded = split & (np.bincount(cols[split], minlength=m)[cols] > max_live)
        out_cols.append(cols[crowded])
        out_tau.append(lo[crowded] + 0.5 * width[crowded])
        split &= ~crowded
        bs, cols, lo, width = b[:, split], cols[split], lo[split], 0.5 * width[split]
        b = np.concatenate([small_matmul(left_t, bs), small_matmul(right_t, bs)], axis=1)
        cols = np.concatenate([cols, cols])
        lo = np.concatenate([lo, lo + width])
        width = np.concatenate([width, width])
    out_cols.append(cols)  # depth exhausted (clustered roots): midpoints stand for them
    out_tau.append(lo + 0.5 * width)
    ci = np.concatenate(col_iso)
    if ci.size:
        bi, li, wi = np.concatenate(b_iso, axis=1), np.concatenate(lo_iso), np.concatenate(w_iso)
        out_cols.append(ci)
        out_tau.append(_newton(r[:, ci], li, li + wi, bi[0], bi[-1]) if precise
                       else li + _illinois(bi) * wi)
    return np.concatenate(out_cols), np.concatenate(out_tau)


def _newton(p: FloatArray, a: FloatArray, c: FloatArray, fa: FloatArray, fc: FloatArray
            ) -> FloatArray:
    """The one root in [a, c] `(M,)` of each ascending polynomial p `(n+1, M)` (end values
    fa, fc of opposite signs or zero), to rounding level.

    Newton in the monomial form from the false-position point (kept off the bracket ends,
    where an end value may be rounding noise beside a multiple root of a segment at rest); a
    step that leaves the bracket is a bisection, and the bracket follows the sign of p, so
    every step makes progress. A column stops when its bracket or |p| is at rounding level.
    """
    width = c - a
    guess = (a * fc - c * fa) / np.where(fc != fa, fc - fa, 1.0)
    x = np.clip(guess, a + 0.1 * width, c - 0.1 * width)
    x = np.where(fa == 0, a, np.where(fc == 0, c, x))
    out = x.copy()
    live = np.flatnonzero((fa != 0) & (fc != 0))
    a, c, x, sa, p = a[live], c[live], x[live], np.sign(fa[live]), p[:, live]
    # Horner's rounding bound on [0, 1]: |p| below it is a root to within rounding.
    noise = _ROUNDING_FACTOR * p.shape[0] * np.finfo(float).eps * np.abs(p).sum(axis=0)
    tiny = 4 * np.finfo(float).eps  # in τ
    for step in range(_NEWTON_MAX_STEPS):
        if live.size == 0:
            break
        fx, slope = _value_and_slope(p, x)
        same = np.sign(fx) == sa
        a, c = np.where(same, x, a), np.where(same, c, x)
        nxt = x - fx / slope
        nxt = np.where((nxt >= a) & (nxt <= c), nxt, 0.5 * (a + c))  # also NaN (zero slope)
        if step < _NEWTON_FREE_STEPS:  # nearly no column converges sooner: skip the bookkeeping
            x = nxt
            continue
        # Done: bracket at rounding level (absolute: a root at 0 has no relative scale), or
        # |p| at rounding level (then one last Newton step, if it is a small one).
        done = np.abs(fx) <= noise
        x = np.where(done & (np.abs(nxt - x) > _LAST_STEP), x, nxt)
        done |= c - a <= tiny
        out[live[done]] = x[done]
        keep = ~done
        live, a, c, x, sa, p, noise = (live[keep], a[keep], c[keep], x[keep], sa[keep],
                                       p[:, keep], noise[keep])
    out[live] = x
    return out


def _value_and_slope(p: FloatArray, x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Values and derivatives of ascending polynomials `(n+1, M)` at `(M,)` points (Horner)."""
    value = p[-1].copy()
    slope = np.zeros_like(value)
    for j in range(p.shape[0] - 2, -1, -1):
        slope *= x
        slope += value
        value *= x
        value += p[j]
    return value, slope


def _bernstein_value(forward: FloatArray, backward: FloatArray, x: FloatArray) -> FloatArray:
    """Values at `(M,)` points x ∈ [0, 1] of Bernstein polynomials given as
    forward = b·C(n, k) and backward = (reversed b)·C(n, k), each `(n+1, M)`.

    Horner in s = x/(1−x) (or (1−x)/x with the reversed coefficients past ½), so s ≤ 1 and no
    cancellation beyond that of the coefficients themselves, unlike the monomial form.
    """
    n = forward.shape[0] - 1
    left = x <= 0.5
    s = np.where(left, x, 1.0 - x) / np.where(left, 1.0 - x, x)
    coeff = np.where(left, forward, backward)
    acc = coeff[n].copy()
    for k in range(n - 1, -1, -1):
        acc *= s
        acc += coeff[k]
    return acc * np.where(left, 1.0 - x, x) ** n


def _illinois(b: FloatArray) -> FloatArray:
    """Local position x ∈ [0, 1] of the one root of each Bernstein polynomial `(n+1, M)`.

    Illinois false position on the bracket [0, 1] (end values b[0], b[n]), every third step from
    the first a bisection, so a tiny end value (a root beside a segment end that is at rest)
    cannot stall it. A zero end value (a root on the sub-interval boundary) returns that end.
    """
    m = b.shape[1]
    a, c = np.zeros(m), np.ones(m)
    fa, fc = b[0].copy(), b[-1].copy()
    end_root = np.where(fa == 0, 0.0, 1.0)
    on_end = (fa == 0) | (fc == 0)
    last = np.zeros(m, np.int8)  # +1: a was moved last step, −1: c was
    binom = _binomials(b.shape[0] - 1)
    forward, backward = b * binom, b[::-1] * binom
    x = secant = 0.5 * (a + c)
    for step in range(_ILLINOIS_STEPS):
        if step % 3 == 0:
            x = 0.5 * (a + c)
        else:
            denom = fc - fa
            ok = denom != 0
            x = np.where(ok, (a * fc - c * fa) / np.where(ok, denom, 1.0), 0.5 * (a + c))
            x = secant = np.clip(x, a, c)
        fx = _bernstein_value(forward, backward, x)
        move_a = np.sign(fx) == np.sign(fa)
        fc = np.where(move_a & (last == 1), 0.5 * fc, fc)  # Illinois: halve the stale end
        fa = np.where(~move_a & (last == -1), 0.5 * fa, fa)
        a, fa = np.where(move_a, x, a), np.where(move_a, fx, fa)
        c, fc = np.where(move_a, c, x), np.where(move_a, fc, fx)
        last = np.where(move_a, 1, -1).astype(np.int8)
    return np.where(on_end, end_root, secant)  # the last false-position point, not a midpoint

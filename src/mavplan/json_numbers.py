"""JSON text of large float arrays at numpy speed, every number reading back as the same double.

Python's json module writes each float with `repr` (the shortest digits that read back, by
David Gay's dtoa): about a microsecond a number, and a 10 000-waypoint plan file holds half
a million numbers. Here all the digits of an array come from a few whole-array operations:

- every finite non-zero x is written as D·10^(E−16) with D the 17-digit integer nearest
  x·10^(16−E), found in long double (64-bit mantissa) arithmetic; trailing zeros of D are
  dropped, so 0.5 is `5e-1` and 20.0 is `2e1` (valid JSON numbers, read back as floats);
- why it reads back: a decimal closer to x than half the spacing of doubles next to it
  parses to x. That half spacing is at least 2^−54·x = 5.55e−17·x (below a power of two;
  subnormals have more). D·10^(E−16) is within 0.5 + ε units of 10^(E−16) ≤ 1e−16·x of x,
  ε the long double scaling's error (a few 2^−64 relative, under 0.02 units): at most
  5.2e−17·x, inside the half spacing, whichever way a near-tie was rounded. The tests read
  back hundreds of thousands of random bit patterns and every power of two;
- zeros are `0.0` and `-0.0` (the sign bit kept); NaN and infinities are refused, as
  `json.dumps(allow_nan=False)` refuses them.

Arrays of fewer than SMALL numbers are written by json itself (`repr` digits).
"""

from __future__ import annotations

import json

import numpy as np
from numpy.typing import ArrayLike

SMALL = 64
_DIGITS = 17
_POW_OFFSET = 400
# 10^k, k = -400 .. 400, in long double (its range holds them all).
_POW10 = np.power(np.longdouble(10), np.arange(-_POW_OFFSET, _POW_OFFSET + 1,
                                               dtype=np.longdouble))
_TEN = np.array([10 ** k for k in range(_DIGITS + 1)], dtype=np.uint64)
_CHAR = {c: ord(c) for c in "0-.e,[]"}


def _digits_and_exponents(ax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For (n,) positive finite doubles: (n,) uint64 D in [10^16, 10^17) and (n,) int64 E
    with D·10^(E−16) a 17-digit decimal that reads back as each double (module docstring)."""
    e = np.floor(np.log10(ax)).astype(np.int64)
    wide = ax.astype(np.longdouble)
    for _ in range(2):   # log10 may be one off next to a power of ten
        scaled = wide * _POW10[_POW_OFFSET + 16 - e]
        e = e + (scaled >= 1e17) - (scaled < 1e16)
    d = np.rint(wide * _POW10[_POW_OFFSET + 16 - e]).astype(np.uint64)
    up = d >= _TEN[_DIGITS]          # rounded up to 10^17: the same decimal as 10^16·10^(E+1)
    d[up] = _TEN[_DIGITS - 1]
    e[up] += 1
    return d, e


def _table(width: int) -> np.ndarray:
    """(10^width, width) uint8: the ASCII digits of 0 .. 10^width − 1, zero-padded."""
    return np.frombuffer("".join(f"{k:0{width}d}" for k in range(10 ** width)).encode(),
                         dtype=np.uint8).reshape(-1, width)


_TABLE3 = _table(3)
_TABLE2 = _table(2)
CHUNK = 1 << 18     # numbers per pass: bounded working memory (~40 bytes a number)


def _digit_matrix(d: np.ndarray) -> np.ndarray:
    """(n, 17) uint8 ASCII digits of (n,) D in [10^16, 10^17) (zeros give "0000...")."""
    groups = []
    rest = d.astype(np.int64)
    for _ in range(5):
        rest, group = np.divmod(rest, 1000)
        groups.append(_TABLE3[group])
    groups.append(_TABLE2[rest])
    return np.concatenate(groups[::-1], axis=1)


def _text(x: np.ndarray, closes: np.ndarray, last: bool, depth: int) -> bytes:
    """The characters of the numbers `x` (flat, finite), each followed by its separator:
    `closes[i]` "]", "," and as many "[" (none after the array's very last number)."""
    n = x.size
    negative = np.signbit(x)
    ax = np.abs(x)
    zero = ax == 0.0
    nonzero = ~zero
    d = np.zeros(n, dtype=np.uint64)
    e = np.zeros(n, dtype=np.int64)
    d[nonzero], e[nonzero] = _digits_and_exponents(ax[nonzero])
    digits = _digit_matrix(d)
    trailing = np.argmax(digits[:, ::-1] != _CHAR["0"], axis=1)
    kept = np.where(zero, 2, _DIGITS - trailing)          # "0.0": digits "0", "0"
    exponent = np.where(zero, 0, e)
    kept = np.where((kept == 1) & (exponent == 0), 2, kept)   # "3.0", never "3" (an int)
    exp_abs = np.abs(exponent)
    exp_width = np.where(exponent == 0, 0, 1 + (exp_abs >= 10) + (exp_abs >= 100))
    separator = np.ones(n, dtype=bool)
    if last:
        separator[-1] = False
    blocks: list[tuple[np.ndarray, np.ndarray]] = []

    def block(chars: np.ndarray | int, mask: np.ndarray) -> None:
        mask = mask.reshape(n, -1)
        blocks.append((np.broadcast_to(np.asarray(chars, dtype=np.uint8), mask.shape), mask))

    column = np.arange(_DIGITS)
    block(_CHAR["-"], negative)
    block(digits[:, :1], np.ones(n, dtype=bool))
    block(_CHAR["."], kept > 1)
    block(digits[:, 1:], column[1:] < kept[:, None])
    block(_CHAR["e"], exp_width > 0)
    block(_CHAR["-"], exponent < 0)
    exp_digits = _TABLE3[exp_abs]                         # right-aligned in 3
    block(exp_digits, np.arange(3) >= 3 - exp_width[:, None])
    if depth > 1:
        block(_CHAR["]"], (np.arange(depth - 1) < closes[:, None]) & separator[:, None])
    block(_CHAR[","], separator)
    if depth > 1:
        block(_CHAR["["], (np.arange(depth - 1) < closes[:, None]) & separator[:, None])
    chars = np.concatenate([np.broadcast_to(c, m.shape) for c, m in blocks], axis=1)
    mask = np.concatenate([m for _, m in blocks], axis=1)
    return chars[mask].tobytes()


def json_float_array(values: ArrayLike) -> str:
    """The JSON text of a float array of any shape (nested lists, as
    `json.dumps(values.tolist())`); ValueError for NaN or infinities."""
    a = np.asarray(values, dtype=np.float64)
    if a.size < SMALL or a.ndim == 0:
        return json.dumps(a.tolist(), allow_nan=False, separators=(",", ":"))
    x = a.ravel()
    if not np.isfinite(x).all():
        raise ValueError("Out of range float values are not JSON compliant")
    n = x.size
    # after number i, the trailing axes its successor starts anew close and reopen
    index = np.arange(1, n + 1)
    closes = np.zeros(n, dtype=np.int64)
    span = 1
    for size in a.shape[:0:-1]:
        span *= size
        closes += index % span == 0
    depth = a.ndim
    parts = [b"[" * depth]
    for lo in range(0, n, CHUNK):
        hi = min(lo + CHUNK, n)
        parts.append(_text(x[lo:hi], closes[lo:hi], hi == n, depth))
    parts.append(b"]" * depth)
    return b"".join(parts).decode("ascii")

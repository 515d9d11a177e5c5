"""JSON text of large float arrays, fast, every number reading back as the same double.

Python's json module writes each float with `repr` (the shortest digits that read back),
one call per number; a 10 000-waypoint plan file holds half a million numbers. Here a whole
array goes through one `%`-format of a template built for its shape, each number as
`%.17g`: 17 significant digits, correctly rounded by CPython's dtoa, which always read back
as the same double (17 digits suffice for every IEEE double), in one C loop, about twice
as fast as json. Whole numbers below 1e17 are written with "%.1f" ("20.0", "-0.0": exact),
so the file holds floats where it held floats. NaN and infinities are refused, as
`json.dumps(allow_nan=False)` refuses them. Arrays of fewer than SMALL numbers are written
by json itself (`repr` digits).
"""

from __future__ import annotations

import json

import numpy as np
from numpy.typing import ArrayLike

SMALL = 64
_EXACT_INTEGERS = 1e17   # below it "%.17g" writes an integral double as an integer


def _template(shape: tuple[int, ...], integral: np.ndarray) -> str:
    """The `%`-format template of nested JSON lists of `shape`: "%.17g" per number, "%.1f"
    where `integral` (so 20.0 is "20.0", never the integer "20")."""
    if not integral.any():
        text = "%.17g"
        for size in reversed(shape):
            text = "[" + ",".join([text] * size) + "]"
        return text
    n = integral.size
    index = np.arange(1, n + 1)
    closes = np.zeros(n, dtype=np.int64)
    span = 1
    for size in shape[:0:-1]:
        span *= size
        closes += index % span == 0
    depth = len(shape)
    separators = np.array([b"]" * j + b"," + b"[" * j for j in range(depth)])[closes]
    separators[-1] = b""
    codes = np.where(integral.ravel(), b"%.1f", b"%.17g")
    # fixed-width byte strings padded with NULs: one join and one replace in C
    cells = np.strings.add(codes, separators)
    return "[" * depth + cells.tobytes().replace(b"\0", b"").decode("ascii") + "]" * depth


def json_float_array(values: ArrayLike) -> str:
    """The JSON text of a float array of any shape (nested lists, as
    `json.dumps(values.tolist())`); ValueError for NaN or infinities."""
    a = np.asarray(values, dtype=np.float64)
    if a.size < SMALL or a.ndim == 0:
        return json.dumps(a.tolist(), allow_nan=False, separators=(",", ":"))
    if not np.isfinite(a).all():
        raise ValueError("Out of range float values are not JSON compliant")
    integral = (np.abs(a) < _EXACT_INTEGERS) & (a == np.trunc(a))
    return _template(a.shape, integral) % tuple(a.ravel().tolist())

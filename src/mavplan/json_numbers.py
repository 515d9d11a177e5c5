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

`json_objects` writes a list of flat objects (mission items, waypoints) the same way: one
template for the whole list, one `%`-format, the codes per cell from `number_codes`.
"""

from __future__ import annotations

import json

import numpy as np
from collections.abc import Sequence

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
    # fixed-width byte strings padded with NULs: one join and one deletion in C
    cells = np.strings.add(codes, separators)
    return "[" * depth + cells.tobytes().translate(None, b"\0").decode("ascii") + "]" * depth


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


# Codes for numbers JSON cannot hold: a literal, and "%.0s" to consume the cell's argument.
SPECIAL_STRINGS = {"nan": b'"NaN"%.0s', "inf": b'"inf"%.0s', "-inf": b'"-inf"%.0s'}
NAN_NULL = {**SPECIAL_STRINGS, "nan": b"null%.0s"}   # NaN meaning "not given"


def number_codes(values: ArrayLike, special: dict[str, bytes] = SPECIAL_STRINGS) -> np.ndarray:
    """The `%`-format code of each float of `values` (any shape) as `json_float_array`
    writes it: "%.1f" for whole numbers below 1e17, "%.17g" for other finite ones; NaN and
    infinities get `special`'s codes, each a literal that consumes its argument (the
    strings "NaN", "inf", "-inf" by default; `NAN_NULL`: NaN as null)."""
    a = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(a)
    integral = finite & (np.abs(a) < _EXACT_INTEGERS) & (a == np.trunc(a))
    codes = np.where(integral, b"%.1f", b"%.17g").astype("S16")
    if not finite.all():
        codes[np.isnan(a)] = special["nan"]
        codes[np.isposinf(a)] = special["inf"]
        codes[np.isneginf(a)] = special["-inf"]
    return codes


def json_objects(keys: Sequence[str], codes: np.ndarray, values: Sequence[object]) -> str:
    """The JSON text of a list of N flat objects with `keys` (C of them, plain identifiers):
    `codes` (N, C) holds each cell's `%`-format code ("%d", `number_codes`...) and `values`
    the N·C cell values, row by row, one per code."""
    return json_rows([("{" if k == 0 else ",") + f'"{key}":' for k, key in enumerate(keys)],
                     codes, values)


def json_rows(prefixes: Sequence[str], codes: np.ndarray, values: Sequence[object],
              row_end: str = "}") -> str:
    """"[" + the N rows, comma-separated + "]", row i being prefixes[0] + cell (i, 0) +
    prefixes[1] + cell (i, 1) ... + `row_end`, each cell written by its code in `codes`
    (N, C) from its value in `values` (N·C of them, row by row). The literal texts hold no
    "%". One template for the whole list, one `%`-format."""
    rows, columns = codes.shape
    if columns != len(prefixes) or len(values) != rows * columns:
        raise ValueError(f"{rows}x{len(prefixes)} cells, {len(values)} values")
    if any("%" in text for text in (*prefixes, row_end)):
        raise ValueError("a literal text holds '%'")
    if rows == 0:
        return "[]"
    before = np.array([text.encode("ascii") for text in prefixes], dtype="S")
    after = np.array([b""] * (columns - 1) + [row_end.encode("ascii") + b","], dtype="S")
    if (codes == codes[:1]).all():   # the usual case: every row alike
        template = b"".join(np.strings.add(np.strings.add(before, codes[0]), after)) * rows
    else:
        cells = np.strings.add(np.strings.add(before[None, :], codes), after[None, :])
        # fixed-width byte strings padded with NULs: one join and one deletion in C
        template = cells.tobytes().translate(None, b"\0")
    template = template.decode("ascii")
    return "[" + (template[:-1] % tuple(values)) + "]"

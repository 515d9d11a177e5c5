"""Ranged, finite numbers for command-line options: one argparse `type` for every number.

    parser.add_argument("--rate", type=Number(0, 10_000, low_open=True, unit="Hz"), ...)

Every numeric option of every `mavplan` command goes through `Number`, so the rules are the
same everywhere: the text is at most MAX_TEXT characters (no 400-digit integers), it is a
plain decimal or exponent number (`1e3`, `-0.5`; no `nan`, `inf`, `infinity`, `1_000`, hex),
the value is finite and within the option's documented range, and `integer=True` options
take whole numbers only. A refusal is an `argparse.ArgumentTypeError` naming the range, which
the command line prints as one line with exit status 2 (see `mavplan.cli.main`).
`Number.text` is the range as shown in `--help`.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Sequence

MAX_TEXT = 40   # characters: room for any float64 written out, not for a digit bomb

_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_UNSIGNED = r"(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?"

# What argparse must read as a value, not as an option, although it starts with "-": a
# negative number or a comma list of numbers whose first is negative (`--home -35.36,149.16,584`,
# `--wind -3,2`). argparse's own pattern takes only a single plain number (Python < 3.13).
NEGATIVE_NUMBERS = re.compile(rf"^-{_UNSIGNED}(,[+-]?{_UNSIGNED})*$")


def _format(value: float) -> str:
    return f"{value:g}" if value != int(value) or abs(value) >= 1e15 else f"{int(value)}"


class Number:
    """An argparse type: a finite float (or int) within [low, high] (ends open if asked)."""

    def __init__(self, low: float, high: float, *, low_open: bool = False,
                 high_open: bool = False, unit: str = "", integer: bool = False) -> None:
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ValueError(f"bad range [{low}, {high}]")
        self.low, self.high = low, high
        self.low_open, self.high_open = low_open, high_open
        self.unit = unit
        self.integer = integer
        # argparse names the type in its own messages ("invalid NAME value")
        self.__name__ = "integer" if integer else "number"

    @property
    def text(self) -> str:
        """The range as `--help` shows it, e.g. `(0, 3600] s` or `1..255`."""
        if self.integer:
            span = f"{_format(self.low)}..{_format(self.high)}"
        else:
            span = (("(" if self.low_open else "[") + f"{_format(self.low)}, "
                    f"{_format(self.high)}" + (")" if self.high_open else "]"))
        return f"{span} {self.unit}".rstrip()

    def contains(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return math.isfinite(value) and above and below

    def __call__(self, text: str) -> float | int:
        shown = text if len(text) <= MAX_TEXT else text[:MAX_TEXT] + "…"
        want = "a whole number" if self.integer else "a number"
        stripped = text.strip()
        if len(stripped) > MAX_TEXT or not _NUMBER.fullmatch(stripped):
            raise argparse.ArgumentTypeError(f"must be {want} in {self.text}, not {shown!r}")
        value = float(stripped)
        if self.integer:
            if not (math.isfinite(value) and value == int(value)):
                raise argparse.ArgumentTypeError(f"must be {want} in {self.text}, not {shown!r}")
            value = int(value)
        if not self.contains(value):
            raise argparse.ArgumentTypeError(f"must be {want} in {self.text}, not {shown!r}")
        return value


class NumberList:
    """An argparse type: `count` comma-separated finite numbers, each in its own range
    (the last ones may be left out when `defaults` gives them)."""

    def __init__(self, names: Sequence[str], ranges: Sequence[Number],
                 defaults: Sequence[float] = ()) -> None:
        self.names = tuple(names)
        self.ranges = tuple(ranges)
        self.defaults = tuple(defaults)
        self.__name__ = ",".join(self.names)

    @property
    def text(self) -> str:
        return "; ".join(f"{name} in {r.text}" for name, r in zip(self.names, self.ranges))

    def __call__(self, text: str) -> tuple[float, ...]:
        if len(text) > MAX_TEXT * len(self.names):
            raise argparse.ArgumentTypeError(f"expected {','.join(self.names)}, not a "
                                             f"{len(text)}-character text")
        parts = text.split(",")
        least = len(self.names) - len(self.defaults)
        if not least <= len(parts) <= len(self.names):
            raise argparse.ArgumentTypeError(f"expected {','.join(self.names)}, not {text!r}")
        values = []
        for name, kind, part in zip(self.names, self.ranges, parts):
            try:
                values.append(kind(part))
            except argparse.ArgumentTypeError as error:
                raise argparse.ArgumentTypeError(f"{name} {error}") from None
        values.extend(self.defaults[len(values) - len(self.names):] if len(values) <
                      len(self.names) else ())
        return tuple(values)

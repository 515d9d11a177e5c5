"""PiecewiseQuintic: the trajectory as per-axis fifth-order polynomial segments.

Layout follows `scipy.interpolate.PPoly` so PPoly is a free test oracle:
breakpoints `(K+1,)` seconds, strictly increasing; coefficients `(6, K, 3)`, highest power
first, in *local* time `s = t - breakpoints[k]` of segment k, for the three local-NED axes
(north, east, down) in metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavplan.trajectory.roots import horner

Outside = Literal["raise", "hold"]

# d^n/ds^n of sum_j c_j s^(5-j): multipliers per derivative order, highest power first.
_POWERS = np.arange(5, -1, -1)


def _derivative_coefficients(coefficients: NDArray[np.float64], order: int) -> NDArray[np.float64]:
    """Coefficients `(6-order, K, 3)` of the `order`-th derivative, highest power first."""
    c = coefficients
    powers = _POWERS.copy()
    for _ in range(order):
        c = c[:-1] * powers[:-1, None, None]
        powers = powers[:-1] - 1
    return c


@dataclass(frozen=True)
class PiecewiseQuintic:
    """C2 piecewise-quintic trajectory in local NED metres.

    breakpoints_s: `(K+1,)` segment boundaries in seconds from the plan start.
    coefficients: `(6, K, 3)` per-segment, per-axis coefficients, highest power first,
    in local time s = t − breakpoints_s[k].
    """

    breakpoints_s: NDArray[np.float64]
    coefficients: NDArray[np.float64]

    def __post_init__(self) -> None:
        b = np.asarray(self.breakpoints_s, dtype=float)
        c = np.asarray(self.coefficients, dtype=float)
        if b.ndim != 1 or b.size < 2:
            raise ValueError("breakpoints_s must be (K+1,) with K >= 1")
        if c.shape != (6, b.size - 1, 3):
            raise ValueError(f"coefficients must be (6, {b.size - 1}, 3), got {c.shape}")
        if not np.all(np.diff(b) > 0):
            raise ValueError("breakpoints_s must be strictly increasing")
        object.__setattr__(self, "breakpoints_s", b)
        object.__setattr__(self, "coefficients", c)

    @property
    def segment_count(self) -> int:
        return self.coefficients.shape[1]

    @property
    def durations_s(self) -> NDArray[np.float64]:
        """`(K,)` segment durations in seconds."""
        return np.diff(self.breakpoints_s)

    @property
    def duration_s(self) -> float:
        return float(self.breakpoints_s[-1] - self.breakpoints_s[0])

    def segment_index(self, t_s: ArrayLike) -> NDArray[np.intp]:
        """Index of the segment holding each time (the last segment owns the end point)."""
        t = np.asarray(t_s, dtype=float)
        k = np.searchsorted(self.breakpoints_s, t, side="right") - 1
        return np.clip(k, 0, self.segment_count - 1)

    def evaluate(self, t_s: ArrayLike, derivative: int = 0, outside: Outside = "raise") -> NDArray[np.float64]:
        """Position (0), velocity (1), acceleration (2) or jerk (3) at times `t_s`.

        Returns shape `t_s.shape + (3,)`. Times outside [start, end] raise ValueError
        (`outside="raise"`) or are clamped to the end state (`outside="hold"`: position
        held, derivatives zero), never silently zero-filled.
        """
        if not 0 <= derivative <= 5:
            raise ValueError("derivative must be 0..5")
        t = np.asarray(t_s, dtype=float)
        start, end = self.breakpoints_s[0], self.breakpoints_s[-1]
        before, after = t < start, t > end
        if outside == "raise":
            if np.any(before | after) or np.any(np.isnan(t)):
                raise ValueError(f"time outside the plan [{start:g}, {end:g}] s")
        elif outside != "hold":
            raise ValueError(f"outside must be 'raise' or 'hold', not {outside!r}")
        clamped = np.clip(t, start, end)
        k = self.segment_index(clamped)
        s = clamped - self.breakpoints_s[k]
        c = _derivative_coefficients(self.coefficients, derivative)
        # Ascending powers of each time's segment, (d+1, *t.shape, 3), at its local time.
        result = horner(c[::-1][:, k], s[..., None])
        if outside == "hold" and derivative > 0:
            result[before | after] = 0.0
        return result

    def time_scaled(self, factor: float) -> "PiecewiseQuintic":
        """The same path flown `factor`× slower: x̃(t) = x(t/α), α = `factor` > 0.

        Breakpoints × α; in local time the coefficient of s^j × α^−j, so velocity scales by
        1/α, acceleration by 1/α², jerk by 1/α³, and every position (hence every clearance
        and corridor deviation) is unchanged."""
        if not (math.isfinite(factor) and factor > 0):
            raise ValueError(f"time scale factor must be finite and positive, not {factor!r}")
        scale = float(factor) ** -_POWERS.astype(float)
        return PiecewiseQuintic(self.breakpoints_s * factor,
                                self.coefficients * scale[:, None, None])

"""YawSchedule: the plan's yaw keyframes joined by PCHIP (see `mavplan.compiler.yaw_schedule`)."""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator


@dataclass(frozen=True, eq=False)
class YawSchedule:
    """Yaw keyframes `(M,)` times (s) and unwrapped yaw (rad, 0 = north, clockwise),
    joined by PCHIP (C1, no overshoot) and held constant outside the keyframes."""

    times_s: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, dtype=float).reshape(-1)
        y = np.asarray(self.yaw_rad, dtype=float).reshape(-1)
        if t.size == 0 or t.shape != y.shape or not np.all(np.diff(t) > 0):
            raise ValueError("yaw keyframes need M >= 1 strictly increasing times")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
            raise ValueError("yaw keyframes must be finite")
        object.__setattr__(self, "times_s", t)
        object.__setattr__(self, "yaw_rad", y)

    @cached_property
    def _poly(self) -> tuple[list[float], list[tuple[float, float, float, float]]]:
        if self.times_s.size == 1:
            return [float(self.times_s[0])], [(0.0, 0.0, 0.0, float(self.yaw_rad[0]))]
        c = PchipInterpolator(self.times_s, self.yaw_rad).c  # (4, M-1), highest power first
        return self.times_s.tolist(), [tuple(col) for col in c.T.tolist()]

    def evaluate(self, t_s: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Unwrapped yaw (rad) and yaw rate (rad/s) at times `t_s` (any shape)."""
        t = np.asarray(t_s, dtype=float)
        knots, polys = self._poly
        c = np.array(polys).T  # (4, M-1)
        clamped = np.clip(t, knots[0], knots[-1])
        k = np.clip(np.searchsorted(self.times_s, clamped, side="right") - 1, 0, c.shape[1] - 1)
        s = clamped - self.times_s[k]
        yaw = ((c[0][k] * s + c[1][k]) * s + c[2][k]) * s + c[3][k]
        rate = (3.0 * c[0][k] * s + 2.0 * c[1][k]) * s + c[2][k]
        return yaw, np.where((t >= knots[0]) & (t <= knots[-1]), rate, 0.0)

    def at(self, t_s: float) -> tuple[float, float]:
        """Plain-float (yaw_rad, yaw_rate_rad_s) at one time; held outside the keyframes."""
        knots, polys = self._poly
        inside = knots[0] <= t_s <= knots[-1]
        t = t_s if inside else (knots[0] if t_s < knots[0] else knots[-1])
        k = bisect.bisect_right(knots, t) - 1
        k = 0 if k < 0 else (len(polys) - 1 if k >= len(polys) else k)
        a, b, c, d = polys[k]
        s = t - knots[k]
        return ((a * s + b) * s + c) * s + d, ((3.0 * a * s + 2.0 * b) * s + c) if inside else 0.0

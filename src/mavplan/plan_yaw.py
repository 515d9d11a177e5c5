"""The plan's yaw: `YawSchedule` (keyframes joined by PCHIP) and `yaw_schedule`, which makes it.

`yaw_schedule`: the vehicle faces its direction of travel (the heading of
the horizontal velocity, sampled at 8 points per segment and at the end wherever the
horizontal speed is at least `min_speed_m_s`); a waypoint with a given yaw is faced from the
middle of the incoming segment to the middle of the outgoing one (and during its hold).
Keyframes are unwrapped (the vehicle turns the short way, no jump at ±180°) and joined by
PCHIP, which is C1 and never overshoots; yaw is held before the first and after the last
keyframe. A mission without horizontal motion or given yaw faces north.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

from mavplan.trajectory.piecewise import PiecewiseQuintic
from mavplan.trajectory.quintic import local_to_tau, tau_derivative_basis, tau_samples

_YAW_SAMPLES = 8  # direction-of-travel keyframes per segment
_YAW_FRACTIONS = np.arange(_YAW_SAMPLES) / _YAW_SAMPLES  # τ = 0 … 7/8; the end is added once
_YAW_VELOCITY = tau_derivative_basis(_YAW_FRACTIONS, 1)
_BLOCK = 4096  # segments per sampling block: working arrays stay in cache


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


def _travel_headings(trajectory: PiecewiseQuintic, min_speed_m_s: float,
                     tau_coefficients: NDArray[np.float64] | None = None
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Times `(M,)` (strictly increasing) and headings (rad) of the horizontal velocity at
    τ = 0, 1/8 … 7/8 of every segment and at the end, where the speed is ≥ min_speed_m_s.
    `tau_coefficients`: the trajectory's `local_to_tau` coefficients, if already at hand."""
    b = trajectory.breakpoints_s
    dur = np.diff(b)
    t_parts, y_parts = [], []
    for lo in range(0, dur.size, _BLOCK):
        d = dur[lo:lo + _BLOCK]
        c = (local_to_tau(trajectory.coefficients[:, lo:lo + _BLOCK, :2], d)
             if tau_coefficients is None else tau_coefficients[:, lo:lo + _BLOCK, :2])
        v = tau_samples(c, _YAW_VELOCITY).transpose(1, 0, 2)  # (k, 8, 2), τ units (m)
        t = b[lo:lo + d.size, None] + d[:, None] * _YAW_FRACTIONS[None, :]
        moving = np.hypot(v[..., 0], v[..., 1]) >= min_speed_m_s * d[:, None]
        t_parts.append(t[moving])
        y_parts.append(np.arctan2(v[..., 1][moving], v[..., 0][moving]))
    last = PiecewiseQuintic(b[-2:], trajectory.coefficients[:, -1:])  # not every segment's
    end = last.evaluate(b[-1:], 1)[0]
    if math.hypot(end[0], end[1]) >= min_speed_m_s:
        t_parts.append(b[-1:])
        y_parts.append(np.array([math.atan2(end[1], end[0])]))
    return np.concatenate(t_parts), np.concatenate(y_parts)


def _unwrap(yaw_rad: NDArray[np.float64]) -> NDArray[np.float64]:
    """np.unwrap for angles in radians (steps above π become the short way round), by whole
    turns counted in integers: fewer passes over the many heading keyframes."""
    if yaw_rad.size < 2:
        return yaw_rad.copy()
    turns = np.zeros(yaw_rad.size)
    np.cumsum(np.round(np.diff(yaw_rad) / (2.0 * math.pi)), out=turns[1:])
    return yaw_rad - (2.0 * math.pi) * turns


def yaw_schedule(trajectory: PiecewiseQuintic, waypoint_times_s: NDArray[np.float64],
                 hold_s: NDArray[np.float64], yaw_deg: NDArray[np.float64], *,
                 min_speed_m_s: float = 0.5,
                 tau_coefficients: NDArray[np.float64] | None = None) -> YawSchedule:
    """Yaw keyframes for `trajectory` (see the module docstring).

    waypoint_times_s, hold_s, yaw_deg: `(N,)`; yaw_deg NaN = face the direction of travel.
    tau_coefficients `(6, K, 3)`: `quintic.local_to_tau` of the trajectory, when the caller
    has it (saves recomputing it; same values).
    """
    b = trajectory.breakpoints_s
    t_free, yaw_free = _travel_headings(trajectory, min_speed_m_s, tau_coefficients)
    arrive = np.asarray(waypoint_times_s, dtype=float)
    depart = arrive + np.asarray(hold_s, dtype=float)
    given = np.flatnonzero(np.isfinite(yaw_deg))
    # Each given yaw owns the window from the middle of its incoming segment to the middle
    # of its outgoing one; windows are sorted and do not overlap.
    lo = np.where(given > 0, 0.5 * (depart[given - 1] + arrive[given]), -np.inf)
    hi = np.where(given + 1 < arrive.size,
                  0.5 * (depart[given] + arrive[np.minimum(given + 1, arrive.size - 1)]), np.inf)
    if given.size:
        w = np.searchsorted(lo, t_free, side="right") - 1
        owned = (w >= 0) & (t_free <= hi[np.maximum(w, 0)])
        t_free, yaw_free = t_free[~owned], yaw_free[~owned]
    held = depart[given] > arrive[given]
    t_given = np.concatenate([arrive[given], depart[given][held]])
    yaw_given = np.radians(np.concatenate([yaw_deg[given], yaw_deg[given][held]]))
    if t_given.size == 0 and t_free.size == 0:
        return YawSchedule(np.array([0.0]), np.array([0.0]))
    if t_given.size or not np.all(np.diff(t_free) > 0):
        # Sort and merge; given keyframes come first, so they win ties.
        t_key, first = np.unique(np.concatenate([t_given, t_free]), return_index=True)
        y_key = _unwrap(np.concatenate([yaw_given, yaw_free])[first])
    else:  # travel headings alone are already strictly increasing in time
        t_key, y_key = t_free, _unwrap(yaw_free)
    start, end = b[0], b[-1]
    if t_key[0] > start:
        t_key, y_key = np.insert(t_key, 0, start), np.insert(y_key, 0, y_key[0])
    if t_key[-1] < end:
        t_key, y_key = np.append(t_key, end), np.append(y_key, y_key[-1])
    return YawSchedule(t_key, y_key)

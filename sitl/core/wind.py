"""Steady wind plus Dryden turbulence (MIL-F-8785C, low-altitude model), seeded.

Low altitude (h in feet, clamped to 10..1000 ft), W20 the wind speed at 20 ft:
  L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2
  σ_w = 0.1 W20,  σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4
Spectra (Taylor's frozen field at airspeed V): u first order, H_u = σ_u √(2L_u/πV)/(1 + L_u/V s);
v and w second order, H = σ √(L/πV)(1 + √3 L/V s)/(1 + L/V s)². Both are simulated exactly
for a step h: u as an Ornstein-Uhlenbeck process, v and w as the two-state realisation
x1' = -a x1 + noise, x2' = a (x1 - x2), y = √3 x1 + (1-√3) x2 (a = V/L) with the
exactly discretised noise covariance, scaled so that Var(y) = σ².
Axes: u along the horizontal steady-wind direction (north when there is none), v to its
right, w down. The airspeed used for the time scale is clamped below by ``min_airspeed_m_s``
because the model is undefined for a hovering vehicle in still air.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

_FT = 0.3048
_SQRT3 = math.sqrt(3.0)
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class WindParams:
    """Steady wind (m/s NED, the air's velocity) and turbulence intensity W20 (m/s at 6.1 m).

    MIL-F-8785C W20 for light / moderate / severe turbulence: 15 / 30 / 45 knots
    (7.7 / 15.4 / 23.2 m/s); 0 disables turbulence.
    """

    steady_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence_w20_m_s: float = 0.0
    update_rate_hz: float = 100.0
    min_airspeed_m_s: float = 1.0


def dryden_scales(altitude_m: float, w20_m_s: float) -> tuple[float, float, float, float]:
    """(L_u = L_v in m, L_w in m, σ_u = σ_v in m/s, σ_w in m/s) for an altitude above ground."""
    h = min(max(altitude_m / _FT, 10.0), 1000.0)
    k = 0.177 + 0.000823 * h
    l_uv = h / k**1.2 * _FT
    l_w = h * _FT
    s_w = 0.1 * w20_m_s
    s_uv = s_w / k**0.4
    return l_uv, l_w, s_uv, s_w


def _second_order_gains(a: float, h: float, sigma: float) -> tuple[float, float, float, float, float]:
    """Exact discretisation over a step h of x1' = -a x1 + noise, x2' = a (x1 - x2), the
    realisation of σ √(L/πV)(1 + √3 L/V s)/(1 + L/V s)²: (e^{-ah}, ah, and the Cholesky
    factor l11, l21, l22 of the step's noise covariance)."""
    e = math.exp(-a * h)
    e2 = e * e
    ah = a * h
    b2 = a * sigma * sigma  # stationary Var(x1) = b²/2a = σ²/2, so Var(y) = σ²
    q11 = b2 * (1.0 - e2) / (2.0 * a)
    q12 = b2 * (1.0 - e2 * (1.0 + 2.0 * ah)) / (4.0 * a)
    q22 = b2 * (2.0 - e2 * (2.0 + 4.0 * ah + 4.0 * ah * ah)) / (8.0 * a)
    l11 = math.sqrt(q11)
    l21 = q12 / l11 if l11 > 0.0 else 0.0
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    return e, ah, l11, l21, l22


class Wind:
    """Wind field seen by one vehicle; call :meth:`step` every 1/update_rate_hz seconds."""

    def __init__(self, params: WindParams | None = None, seed: int = 0) -> None:
        self.params = params or WindParams()
        self._seed = seed
        self.steady_ned_m_s = tuple(float(c) for c in self.params.steady_ned_m_s)
        self.reset()

    def reset(self) -> None:
        self._rng = random.Random(self._seed)
        self._spare_normal: float | None = None   # the second of a Box–Muller pair, unused yet
        # filter states: u (first order), v and w (two states each, see the module docstring)
        self._u = 0.0
        self._v1 = self._v2 = 0.0
        self._w1 = self._w2 = 0.0
        self.gust_ned_m_s = (0.0, 0.0, 0.0)

    def set_steady(self, steady_ned_m_s: tuple[float, float, float]) -> None:
        """Change the steady wind (e.g. for a wind step)."""
        self.steady_ned_m_s = tuple(float(c) for c in steady_ned_m_s)

    def velocity_ned_m_s(self) -> tuple[float, float, float]:
        """Current air velocity: steady wind plus the last turbulence sample."""
        sn, se, sd = self.steady_ned_m_s
        gn, ge, gd = self.gust_ned_m_s
        return (sn + gn, se + ge, sd + gd)

    def _normals(self) -> tuple[float, float, float, float, float]:
        """The next five standard normal draws: exactly what five calls of the generator's
        gauss(0, 1) give (its Box–Muller pairs, the second of a pair kept for the next
        call), without five calls' overhead at every update."""
        uniform, log, sqrt, cos, sin = self._rng.random, math.log, math.sqrt, math.cos, math.sin
        spare = self._spare_normal
        x2pi = uniform() * _TWO_PI
        g2rad = sqrt(-2.0 * log(1.0 - uniform()))
        a, b = cos(x2pi) * g2rad, sin(x2pi) * g2rad
        x2pi = uniform() * _TWO_PI
        g2rad = sqrt(-2.0 * log(1.0 - uniform()))
        c, d = cos(x2pi) * g2rad, sin(x2pi) * g2rad
        if spare is not None:   # two pairs complete the five
            self._spare_normal = None
            return spare, a, b, c, d
        x2pi = uniform() * _TWO_PI
        g2rad = sqrt(-2.0 * log(1.0 - uniform()))
        self._spare_normal = sin(x2pi) * g2rad
        return a, b, c, d, cos(x2pi) * g2rad

    def step(self, dt_s: float, altitude_m: float, airspeed_m_s: float) -> tuple[float, float, float]:
        """Advance the turbulence by dt_s and return the air velocity (m/s NED)."""
        w20 = self.params.turbulence_w20_m_s
        if w20 <= 0.0:
            return self.velocity_ned_m_s()
        l_uv, l_w, s_uv, s_w = dryden_scales(altitude_m, w20)
        v_air = max(airspeed_m_s, self.params.min_airspeed_m_s)
        n0, n1, n2, n3, n4 = self._normals()
        phi = math.exp(-v_air * dt_s / l_uv)
        u = self._u = phi * self._u + s_uv * math.sqrt(1.0 - phi * phi) * n0
        # v and w: two-state filters, each step exact (see _second_order_gains)
        e, ah, l11, l21, l22 = _second_order_gains(v_air / l_uv, dt_s, s_uv)
        x1, x2 = self._v1, self._v2
        x1, x2 = self._v1, self._v2 = e * x1 + l11 * n1, e * (ah * x1 + x2) + l21 * n1 + l22 * n2
        v = _SQRT3 * x1 + (1.0 - _SQRT3) * x2
        e, ah, l11, l21, l22 = _second_order_gains(v_air / l_w, dt_s, s_w)
        x1, x2 = self._w1, self._w2
        x1, x2 = self._w1, self._w2 = e * x1 + l11 * n3, e * (ah * x1 + x2) + l21 * n3 + l22 * n4
        w = _SQRT3 * x1 + (1.0 - _SQRT3) * x2
        sn, se, sd = self.steady_ned_m_s
        hn = math.hypot(sn, se)
        cn, ce = (sn / hn, se / hn) if hn > 1e-6 else (1.0, 0.0)
        # u along the mean wind, v 90° to its right (clockwise seen from above), w down
        gn, ge = cn * u - ce * v, ce * u + cn * v
        self.gust_ned_m_s = (gn, ge, w)
        return (sn + gn, se + ge, sd + w)

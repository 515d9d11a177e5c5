"""The closed-form optimal law of the paper's eqs (27)–(30), and its general form.

Per axis the segment state is a double integrator (z position, v velocity, acceleration a
the control). The functional (26) is

    J = ½[c1 (v(t_f) − V_g)² + c2 (z(t_f) − Z_g)²] + ½ ∫ c3 a² dt.

Only the ratios matter, so the law uses the inverse weights w1 = c3/c1 and w2 = c3/c2
(0 for an infinite weight, ∞ for a zero weight). With time-to-go τ = t_f − t the
costate solution gives, exactly (D expanded so that every term is non-negative):

    D   = w1·w2 + w2·τ + w1·τ³/3 + τ⁴/12                     (eq 30, c3 = 1)
    A_v = (w2 + w1·τ² + τ³/3) / D                             (eq 28)
    A_z = (w1·τ + τ²/2) / D                                   (eq 29)
    B_g = (w2 − τ³/6) / D
    a   = −A_v·v − A_z·(z − Z_g) + B_g·V_g                    (true optimum)

Eq (27) as printed, a = −A_v (v − V_g) − A_z (z − Z_g), equals the optimum only when
V_g = 0 (it adds V_g·(w1 τ² + τ³/2)/D too much). The planner therefore applies the law in
error coordinates around the quintic reference, e = x − x_ref(t), where both targets are
zero and (27)–(30) are exact:

    a = a_ref − A_v·e_v − A_z·e_z        (per axis, 3-D)

The gains are the same on every axis, so the law is invariant under the segment frames'
rotations and is applied directly in NED.

Limits: c1, c2 → ∞ give a = −6/τ²·e_z − 4/τ·e_v; c1 → 0 with c2 → ∞ gives
a = −3/τ²·(e_z + τ·e_v). Infinite and zero weights are handled by dividing numerators and
D by the diverging inverse weight, so no NaN appears. τ is floored at `min_time_to_go_s`
because the hard-constraint gains grow without bound as τ → 0.

Time-to-go comes either from the plan's schedule (t_f − t, exact) or from eq (32),
range over closing speed, the guidance-style estimate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

DEFAULT_MIN_TIME_TO_GO_S = 1e-3
# Floor on time-to-go where the law is flown (`mavplan fly --mode guidance`, and
# Plan.guidance_acceleration, the same law): the telemetry loop has delay, and the
# hard-constraint gains grow without bound (as 1/τ²) as a segment's end nears.
GUIDANCE_MIN_TIME_TO_GO_S = 1.0
TIME_TO_GO_MODES = ("schedule", "range")


class Gains(NamedTuple):
    """Gains at each time-to-go (arrays shaped like τ; 1/s, 1/s², 1/s and s⁴ for D).

    `d` is eq (30) with c3 = 1 in the inverse weights (∞ when a weight is zero).
    """

    a_v: NDArray[np.float64]
    a_z: NDArray[np.float64]
    b_g: NDArray[np.float64]
    d: NDArray[np.float64]


def inverse_weights(c1: float, c2: float, c3: float = 1.0) -> tuple[float, float]:
    """(w1, w2) = (c3/c1, c3/c2); math.inf weights give 0, zero weights give math.inf."""
    if not (math.isfinite(c3) and c3 > 0):
        raise ValueError(f"c3 must be finite and positive, not {c3!r}")
    out = []
    for name, c in (("c1", c1), ("c2", c2)):
        if math.isnan(c) or c < 0:
            raise ValueError(f"{name} must be >= 0 (math.inf allowed), not {c!r}")
        out.append(0.0 if math.isinf(c) else (math.inf if c == 0 else c3 / c))
    return out[0], out[1]


def gains(time_to_go_s: ArrayLike, c1: float, c2: float, c3: float = 1.0, *,
          min_time_to_go_s: float = DEFAULT_MIN_TIME_TO_GO_S) -> Gains:
    """A_v, A_z (eqs 28–29), the target gain B_g and D (eq 30), vectorised over τ (s)."""
    w1, w2 = inverse_weights(c1, c2, c3)
    tau = np.maximum(np.asarray(time_to_go_s, dtype=float), min_time_to_go_s)
    t2, t3, t4 = tau * tau, tau ** 3, tau ** 4
    zero = np.zeros_like(tau)
    if math.isinf(w1) and math.isinf(w2):  # no terminal cost at all: do nothing
        return Gains(zero, zero, zero.copy(), np.full_like(tau, math.inf))
    if math.isinf(w1):  # divide by w1
        d1 = w2 + t3 / 3.0
        return Gains(t2 / d1, tau / d1, zero, np.full_like(tau, math.inf))
    if math.isinf(w2):  # divide by w2
        d2 = w1 + tau
        return Gains(1.0 / d2, zero, 1.0 / d2, np.full_like(tau, math.inf))
    d = w1 * w2 + w2 * tau + w1 * t3 / 3.0 + t4 / 12.0
    return Gains((w2 + w1 * t2 + t3 / 3.0) / d, (w1 * tau + t2 / 2.0) / d,
                 (w2 - t3 / 6.0) / d, d)


def gains_scalar(time_to_go_s: float, w1: float, w2: float,
                 min_time_to_go_s: float = DEFAULT_MIN_TIME_TO_GO_S) -> tuple[float, float]:
    """(A_v, A_z) in plain floats for one τ, from inverse weights (per-tick use)."""
    tau = time_to_go_s if time_to_go_s > min_time_to_go_s else min_time_to_go_s
    t2 = tau * tau
    t3 = t2 * tau
    if w1 == math.inf:
        if w2 == math.inf:
            return 0.0, 0.0
        d1 = w2 + t3 / 3.0
        return t2 / d1, tau / d1
    if w2 == math.inf:
        return 1.0 / (w1 + tau), 0.0
    d = w1 * w2 + w2 * tau + w1 * t3 / 3.0 + t2 * t2 / 12.0
    return (w2 + w1 * t2 + t3 / 3.0) / d, (w1 * tau + t2 / 2.0) / d


def optimal_acceleration(position: ArrayLike, velocity: ArrayLike, time_to_go_s: ArrayLike,
                         c1: float, c2: float, c3: float = 1.0, *,
                         position_given: ArrayLike = 0.0, velocity_given: ArrayLike = 0.0,
                         min_time_to_go_s: float = DEFAULT_MIN_TIME_TO_GO_S) -> NDArray[np.float64]:
    """True optimum of (26) for any targets: a = −A_v·v − A_z·(z − Z_g) + B_g·V_g.

    Arrays broadcast together (per axis, any shape); units m, m/s, s → m/s².
    """
    g = gains(time_to_go_s, c1, c2, c3, min_time_to_go_s=min_time_to_go_s)
    z, v = np.asarray(position, dtype=float), np.asarray(velocity, dtype=float)
    return -g.a_v * v - g.a_z * (z - np.asarray(position_given)) + g.b_g * np.asarray(velocity_given)


def printed_eq27_acceleration(position: ArrayLike, velocity: ArrayLike, time_to_go_s: ArrayLike,
                              c1: float, c2: float, c3: float = 1.0, *,
                              position_given: ArrayLike = 0.0, velocity_given: ArrayLike = 0.0,
                              min_time_to_go_s: float = DEFAULT_MIN_TIME_TO_GO_S) -> NDArray[np.float64]:
    """Eq (27) exactly as printed: −A_v(v − V_g) − A_z(z − Z_g). Optimal only for V_g = 0."""
    g = gains(time_to_go_s, c1, c2, c3, min_time_to_go_s=min_time_to_go_s)
    return (-g.a_v * (np.asarray(velocity, dtype=float) - np.asarray(velocity_given))
            - g.a_z * (np.asarray(position, dtype=float) - np.asarray(position_given)))


def error_feedback(reference_acceleration: ArrayLike, position_error: ArrayLike,
                   velocity_error: ArrayLike, time_to_go_s: ArrayLike,
                   c1: float, c2: float, c3: float = 1.0, *,
                   min_time_to_go_s: float = DEFAULT_MIN_TIME_TO_GO_S) -> NDArray[np.float64]:
    """a = a_ref − A_v·e_v − A_z·e_z for `(..., 3)` vectors and τ shaped `(...)`.

    Errors are actual minus reference (m, m/s); the result is m/s².
    """
    g = gains(time_to_go_s, c1, c2, c3, min_time_to_go_s=min_time_to_go_s)
    return (np.asarray(reference_acceleration, dtype=float)
            - g.a_v[..., None] * np.asarray(velocity_error, dtype=float)
            - g.a_z[..., None] * np.asarray(position_error, dtype=float))


def time_to_go_schedule(t_s: ArrayLike, t_final_s: ArrayLike) -> NDArray[np.float64]:
    """τ = t_f − t from the plan's schedule (s), never negative."""
    return np.maximum(np.asarray(t_final_s, dtype=float) - np.asarray(t_s, dtype=float), 0.0)


def time_to_go_range(position: ArrayLike, velocity: ArrayLike, target: ArrayLike,
                     fallback_s: ArrayLike, *, min_closing_speed_m_s: float = 1e-3) -> NDArray[np.float64]:
    """Eq (32): τ = D / |Ḋ|, range to `target` over the closing speed (`(..., 3)` inputs).

    Where the vehicle is not closing (closing speed below `min_closing_speed_m_s`, or it is
    at the target) the estimate is undefined and `fallback_s` (usually t_f − t) is used.
    """
    rel = np.asarray(target, dtype=float) - np.asarray(position, dtype=float)
    rng = np.linalg.norm(rel, axis=-1)
    closing = np.einsum("...i,...i->...", rel, np.asarray(velocity, dtype=float))
    ok = (rng > 0) & (closing > min_closing_speed_m_s * np.maximum(rng, 1e-300))
    with np.errstate(divide="ignore", invalid="ignore"):
        estimate = rng * rng / closing  # D / (rel·v / D)
    return np.where(ok, estimate, np.asarray(fallback_s, dtype=float))


Vec3 = tuple[float, float, float]


def guidance_time_to_go_s(schedule_s: float, position: Vec3, velocity: Vec3, target: Vec3,
                          mode: str = "schedule", *,
                          min_closing_speed_m_s: float = 1e-3) -> float:
    """Time-to-go of the flown law, plain floats (per tick): "schedule" is `schedule_s`
    (t_f − t of the current segment, exact); "range" is eq (32), range to the segment's end
    point `target` over the closing speed, falling back to the schedule when not closing
    (closing speed below `min_closing_speed_m_s`, or at the target). Units m, m/s, s."""
    if mode == "schedule":
        return schedule_s
    if mode != "range":
        raise ValueError(f"time_to_go must be 'schedule' or 'range', not {mode!r}")
    rel = (target[0] - position[0], target[1] - position[1], target[2] - position[2])
    rng = math.sqrt(rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2])
    closing = rel[0] * velocity[0] + rel[1] * velocity[1] + rel[2] * velocity[2]
    if rng > 0.0 and closing > min_closing_speed_m_s * rng:
        return rng * rng / closing
    return schedule_s


def guidance_acceleration(reference_position: Vec3, reference_velocity: Vec3,
                          reference_acceleration: Vec3, position: Vec3, velocity: Vec3,
                          time_to_go_s: float, w1: float, w2: float, *,
                          min_time_to_go_s: float = GUIDANCE_MIN_TIME_TO_GO_S) -> Vec3:
    """The flown law in error coordinates, plain floats (per tick), NED m/s²:
    a = a_ref − A_v·(v − v_ref) − A_z·(p − p_ref), gains from the inverse weights at
    time-to-go floored at `min_time_to_go_s`. The one implementation both the plan
    (Plan.guidance_acceleration) and `mavplan fly --mode guidance` use."""
    a_v, a_z = gains_scalar(time_to_go_s, w1, w2, min_time_to_go_s)
    return (reference_acceleration[0] - a_v * (velocity[0] - reference_velocity[0])
            - a_z * (position[0] - reference_position[0]),
            reference_acceleration[1] - a_v * (velocity[1] - reference_velocity[1])
            - a_z * (position[1] - reference_position[1]),
            reference_acceleration[2] - a_v * (velocity[2] - reference_velocity[2])
            - a_z * (position[2] - reference_position[2]))

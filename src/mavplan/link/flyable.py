"""What `mavplan fly` checks of a plan before it connects: the figures the flight computes with.

A plan file is JSON anyone can edit; `load_plan` checks what it reads, but `fly` does not
depend on that alone. Every plan figure the flight uses once the vehicle is armed is checked
here, before anything is sent, so a bad one is refused with one line (InputError, exit 2)
instead of failing in the air: the stream rate (the streamer's period and its waits), the
optimal law's weights (guidance mode's gains), the limits (guidance mode's correction
bounds), the duration and the waypoints.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from mavplan.errors import InputError
from mavplan.plan_check import MAX_PLAN_DURATION_S
from mavplan.trajectory.optimal_law import inverse_weights

# PX4 leaves OFFBOARD unless setpoints come faster than 2 Hz (its offboard documentation).
MIN_STREAM_RATE_HZ = 2.0
# 4× the usual 50 Hz: more is already beyond what a telemetry radio carries, and the
# streamer's tick (a Python thread) has to fit in the period at K× simulated speed.
MAX_STREAM_RATE_HZ = 200.0
_LIMIT_FIELDS = ("horizontal_speed_m_s", "vertical_speed_m_s", "horizontal_acceleration_m_s2",
                 "vertical_acceleration_m_s2", "tilt_max_deg")


def check_flyable(plan: Any, source: str | Path | None = None) -> None:
    """InputError (naming `source`, the plan's file, and the item) unless every figure the
    flight computes with is in range: stream_rate_hz in (2, 200] Hz; weights the optimal law
    accepts (c1, c2 ≥ 0 or inf, c3 finite and > 0); limits finite and positive (tilt below
    90°); duration in (0, a day]; waypoints finite."""
    rate = _number(plan.stream_rate_hz)
    if not MIN_STREAM_RATE_HZ < rate <= MAX_STREAM_RATE_HZ:
        raise InputError(source, f"{rate:g} Hz is outside ({MIN_STREAM_RATE_HZ:g}, "
                         f"{MAX_STREAM_RATE_HZ:g}] Hz: not a rate a vehicle follows",
                         item="stream_rate_hz")
    weights = plan.weights
    try:
        inverse_weights(_number(weights.c1), _number(weights.c2), _number(weights.c3))
    except ValueError as error:
        raise InputError(source, str(error), item="weights") from None
    for name in _LIMIT_FIELDS:
        value = _number(getattr(plan.limits, name))
        top = 90.0 if name == "tilt_max_deg" else math.inf
        if not 0.0 < value < top:
            raise InputError(source, f"{value:g} must be positive and finite"
                             + (" and below 90°" if top < math.inf else ""),
                             item=f"limits.{name}")
    duration = _number(plan.duration_s)
    if not 0.0 < duration <= MAX_PLAN_DURATION_S:
        raise InputError(source, f"{duration:g} s is outside (0, {MAX_PLAN_DURATION_S:g}] s",
                         item="duration")
    if not all(math.isfinite(float(v)) for v in plan.waypoints_ned_m.ravel()):
        raise InputError(source, "a waypoint position is not finite", item="waypoints")


def _number(value: Any) -> float:
    """`value` as a float (NaN for anything that is not a real number)."""
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return math.nan

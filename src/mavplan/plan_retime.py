"""Fitting a plan to the vehicle that flies it, by uniform time scaling (`mavplan fly`, before
take-off).

t → α·t with α ≥ 1 flies the same path slower: speeds scale by 1/α, accelerations by 1/α²
(`PiecewiseQuintic.time_scaled`), and every position is unchanged, so what the plan proves
about its path (waypoints passed exactly, fence clearances, corridor deviations) still holds.
`retime_plan` scales the time-dependent parts and recomputes the plan's exact metrics.

`fit_plan` chooses the smallest α that brings every exact peak (polynomial extrema, climb and
descent separately) within the usable share of the vehicle's limits (`FollowLimits`): each
limit less `margin` (RETIME_MARGIN, 10 %). A vehicle clips what it is asked for, the plan's
feed-forward plus its own position feedback, at its limit, so a plan flown at the limit
leaves the feedback no room whenever the vehicle is pushed off the path. 10 % of PX4's
default descent limit (MPC_Z_VEL_MAX_DN 1.5 m/s) is 0.15 m/s, what its vertical position
loop (MPC_Z_P 1 /s) asks for to correct a 0.15 m error, the size wind and gusts cause; 5 %
would leave room for half that. Without disturbances the margin hardly matters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from mavplan.errors import InfeasibleError
from mavplan.mission.model import GRAVITY_M_S2, Limits
from mavplan.plan import Plan
from mavplan.plan_yaw import YawSchedule
from mavplan.trajectory.extrema import segment_maxima, vertical_speed_peaks
from mavplan.trajectory.piecewise import PiecewiseQuintic

RETIME_MARGIN = 0.10
# What a vehicle limits, in the order `fit_plan` reports them; SI units in the names.
FOLLOW_QUANTITIES = ("horizontal_speed_m_s", "up_speed_m_s", "down_speed_m_s",
                     "horizontal_acceleration_m_s2", "tilt_deg")
_TIME_ORDER = {"horizontal_speed_m_s": 1, "up_speed_m_s": 1, "down_speed_m_s": 1,
               "horizontal_acceleration_m_s2": 2}   # a peak scales as α^−order (tilt: no power)
_VERB = {"horizontal_speed_m_s": "moves horizontally at", "up_speed_m_s": "climbs at",
         "down_speed_m_s": "descends at", "horizontal_acceleration_m_s2":
         "accelerates horizontally at", "tilt_deg": "tilts by"}
_UNIT = {"horizontal_speed_m_s": " m/s", "up_speed_m_s": " m/s", "down_speed_m_s": " m/s",
         "horizontal_acceleration_m_s2": " m/s²", "tilt_deg": "°"}


@dataclass(frozen=True)
class FollowLimits:
    """What a vehicle follows at most. `values`: FOLLOW_QUANTITIES name → limit in SI units
    (the quantities it limits and whose limit was read); `sources`: the same names → where
    each came from, e.g. {"down_speed_m_s": "MPC_Z_VEL_MAX_DN"}."""

    values: dict[str, float] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, value in self.values.items():
            if name not in FOLLOW_QUANTITIES:
                raise ValueError(f"unknown vehicle limit {name!r}")
            top = 90.0 if name == "tilt_deg" else math.inf
            if not (0.0 < value < top):
                raise ValueError(f"vehicle limit {name} must be in (0, {top:g}), not {value!r}")


def follow_peaks(trajectory: PiecewiseQuintic, limits: Limits) -> dict[str, float]:
    """Exact peaks of `trajectory` in FOLLOW_QUANTITIES names (m/s, m/s², degrees), plus
    "vertical_acceleration_m_s2" (|a_d|). `limits` (the plan's) only speeds up the search."""
    from mavplan.compiler import limit_peaks
    peaks = {name: value for name, (value, _) in limit_peaks(trajectory, limits).items()}
    climb, descent = vertical_speed_peaks(trajectory.coefficients, trajectory.durations_s)
    return {"horizontal_speed_m_s": peaks["horizontal_speed_m_s"], "up_speed_m_s": climb,
            "down_speed_m_s": descent,
            "horizontal_acceleration_m_s2": peaks["horizontal_acceleration_m_s2"],
            "tilt_deg": peaks["tilt_deg"],
            "vertical_acceleration_m_s2": peaks["vertical_acceleration_m_s2"]}


def retime_plan(plan: Plan, factor: float) -> Plan:
    """`plan` flown `factor`× slower (factor ≥ 1; exactly 1 returns `plan` itself).

    Scaled: the trajectory, waypoint arrival times and holds, yaw keyframe times (PCHIP
    commutes with scaling time, so yaw along the path is kept too). Recomputed exactly: the
    metrics (compiler.plan_metrics: peaks, energy, path length). The optimal law's data
    (segment frames, gain schedule, acceleration profile) derive from the trajectory, so the
    new Plan has them for its own timing; weights, limits and stream rate are kept."""
    from mavplan.compiler import plan_metrics
    if not (math.isfinite(factor) and factor >= 1.0):
        raise ValueError(f"a plan is only ever slowed down: factor must be >= 1, not {factor!r}")
    if factor == 1.0:
        return plan
    trajectory = plan.trajectory.time_scaled(factor)
    return replace(plan, trajectory=trajectory,
                   waypoint_times_s=plan.waypoint_times_s * factor,
                   waypoint_hold_s=plan.waypoint_hold_s * factor,
                   yaw=YawSchedule(plan.yaw.times_s * factor, plan.yaw.yaw_rad),
                   metrics=plan_metrics(trajectory, len(plan.waypoints_ned_m), plan.limits))


@dataclass(frozen=True)
class PlanFit:
    """What `fit_plan` found: the plan to fly (`plan`, re-timed by `factor` ≥ 1, or the
    given one when nothing exceeds the usable limits), the quantity that set the factor
    (`driver`, None when 1), the exact peaks before and after, the limits and margin."""

    plan: Plan
    original: Plan
    factor: float
    driver: str | None
    peaks_before: dict[str, float]
    peaks_after: dict[str, float]
    limits: FollowLimits
    margin: float

    @property
    def retimed(self) -> bool:
        return self.factor > 1.0

    def excesses(self) -> list[str]:
        """One phrase per vehicle limit the given plan exceeds (the limit itself, not the
        usable share), e.g. 'the plan descends at up to 1.70 m/s but the vehicle's
        MPC_Z_VEL_MAX_DN is 1.5 m/s'."""
        out = []
        for name in FOLLOW_QUANTITIES:
            limit = self.limits.values.get(name)
            peak = self.peaks_before[name]
            if limit is not None and peak > limit * (1 + 1e-9):
                out.append(f"the plan {_VERB[name]} up to {peak:.2f}{_UNIT[name]} but the "
                           f"vehicle's {self.limits.sources.get(name, name)} is {limit:g}"
                           f"{_UNIT[name]}")
        return out

    def describe(self) -> str:
        """One line: the factor, the limit that drove it and the new duration."""
        if not self.retimed or self.driver is None:
            return "plan within the vehicle's limits: flown as planned"
        name = self.driver
        limit = self.limits.values[name]
        unit = _UNIT[name]
        return (f"re-timed the plan ×{self.factor:.3f} to fit the vehicle: it "
                f"{_VERB[name]} up to {self.peaks_before[name]:.2f}{unit}, the vehicle's "
                f"{self.limits.sources.get(name, name)} is {limit:g}{unit} (flown at ≤ "
                f"{1 - self.margin:.0%} of it: {self.peaks_after[name]:.2f}{unit}); "
                f"{self.original.duration_s:.1f} s → {self.plan.duration_s:.1f} s, same path")


def fit_plan(plan: Plan, limits: FollowLimits, margin: float = RETIME_MARGIN) -> PlanFit:
    """The smallest uniform slow-down α ≥ 1 that keeps every exact peak of `plan` within
    (1 − margin) × the vehicle's limit (module docstring), the re-timed plan and its exact
    peaks. Speeds give α = peak / usable, the horizontal acceleration √(peak / usable); the
    tilt, atan(|a_h| / (g − a_d)), falls with α but not as a power: α is bisected on its
    exact peak. Raises InfeasibleError if the re-timed plan's recomputed exact peaks still
    exceed a vehicle limit (they never should)."""
    if not 0.0 <= margin < 1.0:
        raise ValueError(f"margin must be in [0, 1), not {margin!r}")
    before = follow_peaks(plan.trajectory, plan.limits)
    factors = {name: _factor(plan.trajectory, name, before, (1.0 - margin) * limit)
               for name, limit in limits.values.items()}
    driver = max(factors, key=factors.__getitem__, default=None)
    factor = factors[driver] if driver is not None else 1.0
    if factor <= 1.0:
        return PlanFit(plan, plan, 1.0, None, before, before, limits, margin)
    retimed = retime_plan(plan, factor)
    after = follow_peaks(retimed.trajectory, retimed.limits)
    for name, limit in limits.values.items():
        if after[name] > limit * (1 + 1e-9):
            raise InfeasibleError(f"re-timed ×{factor:.3f}, the plan still {_VERB[name]} "
                                  f"{after[name]:.4g}{_UNIT[name]}, above the vehicle's "
                                  f"{limits.sources.get(name, name)} {limit:g}", limit=name)
    return PlanFit(retimed, plan, factor, driver, before, after, limits, margin)


def _factor(trajectory: PiecewiseQuintic, name: str, peaks: dict[str, float],
            usable: float) -> float:
    """α ≥ 1 bringing the peak of quantity `name` to at most `usable`."""
    peak = peaks[name]
    if peak <= usable:
        return 1.0
    if name in _TIME_ORDER:
        return (peak / usable) ** (1.0 / _TIME_ORDER[name])
    # Tilt ≤ T wherever |a_h|/α² ≤ tan T·(g − a_d/α²), i.e. α² ≥ (|a_h|/tan T + a_d)/g; the
    # peaks of |a_h| and |a_d| give an α that is enough, and the bisection the least one.
    tan_t = math.tan(math.radians(usable))
    hi = max(1.0, math.sqrt((peaks["horizontal_acceleration_m_s2"] / tan_t
                             + peaks["vertical_acceleration_m_s2"]) / GRAVITY_M_S2))
    lo = 1.0
    while hi - lo > 1e-7 * hi:
        mid = 0.5 * (lo + hi)
        scaled = trajectory.time_scaled(mid)
        tilt = segment_maxima(scaled.coefficients, scaled.durations_s, quantities=(4,)).peak(4)[0]
        lo, hi = (lo, mid) if tilt <= usable else (mid, hi)
    return hi

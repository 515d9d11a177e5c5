"""Re-timing a plan (same path, slower) and fitting it to a vehicle's limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_plan_factory import make_plan

from mavplan.mission.model import GRAVITY_M_S2
from mavplan.plan import check_trajectory
from mavplan.plan_retime import (RETIME_MARGIN, FollowLimits, fit_plan, follow_peaks,
                                 retime_plan)

PLAN = make_plan()
PEAKS = follow_peaks(PLAN.trajectory, PLAN.limits)


def dense_peaks(plan) -> dict[str, float]:
    """The FOLLOW_QUANTITIES on a dense grid of every segment (they can only be lower)."""
    b = plan.trajectory.breakpoints_s
    t = np.concatenate([np.linspace(b[k], b[k + 1], 3001) for k in range(b.size - 1)])
    v, a = plan.evaluate(t, 1), plan.evaluate(t, 2)
    ah = np.hypot(a[:, 0], a[:, 1])
    return {"horizontal_speed_m_s": float(np.hypot(v[:, 0], v[:, 1]).max()),
            "up_speed_m_s": float(max(-v[:, 2].min(), 0.0)),
            "down_speed_m_s": float(max(v[:, 2].max(), 0.0)),
            "horizontal_acceleration_m_s2": float(ah.max()),
            "tilt_deg": float(np.degrees(np.arctan2(ah, GRAVITY_M_S2 - a[:, 2])).max())}


def test_retimed_plan_flies_the_same_path_with_every_figure_scaled() -> None:
    factor = 1.37
    slow = retime_plan(PLAN, factor)
    t = np.linspace(0.0, PLAN.duration_s, 1201)
    np.testing.assert_allclose(slow.evaluate(t * factor, 0), PLAN.evaluate(t, 0), atol=1e-9)
    np.testing.assert_allclose(slow.evaluate(t * factor, 1) * factor, PLAN.evaluate(t, 1),
                               atol=1e-9)
    np.testing.assert_allclose(slow.waypoint_times_s, PLAN.waypoint_times_s * factor)
    np.testing.assert_allclose(slow.waypoint_hold_s, PLAN.waypoint_hold_s * factor)
    yaw, rate = PLAN.yaw_at(t)
    slow_yaw, slow_rate = slow.yaw_at(t * factor)
    np.testing.assert_allclose(slow_yaw, yaw, atol=1e-12)
    np.testing.assert_allclose(slow_rate * factor, rate, atol=1e-12)
    check_trajectory(slow)   # rests at every waypoint for its (scaled) hold, ends at the last
    m, s = PLAN.metrics, slow.metrics
    assert s.duration_s == pytest.approx(m.duration_s * factor, rel=1e-12)
    assert s.path_length_m == pytest.approx(m.path_length_m, rel=1e-9)
    assert s.energy_m2_s3 == pytest.approx(m.energy_m2_s3 / factor**3, rel=1e-9)   # ∫‖a‖²dt
    assert s.peak_horizontal_speed_m_s == pytest.approx(m.peak_horizontal_speed_m_s / factor,
                                                        rel=1e-9)
    assert s.peak_vertical_acceleration_m_s2 == pytest.approx(
        m.peak_vertical_acceleration_m_s2 / factor**2, rel=1e-9)
    # The optimal law's schedule follows: time-to-go is the scaled one.
    g = slow.gain_schedule
    b = PLAN.trajectory.breakpoints_s
    original_t = g.time_s / factor
    clear = np.min(np.abs(original_t[:, None] - b[None, :]), axis=1) > 1e-6   # not on a junction
    k = PLAN.trajectory.segment_index(original_t)
    np.testing.assert_allclose(g.time_to_go_s[clear],
                               factor * (b[k + 1] - original_t)[clear], rtol=1e-9, atol=1e-9)
    # Frames depend on the path only.
    np.testing.assert_allclose(slow.frames.vectors_to_local(np.arange(PLAN.segment_count),
                                                            np.ones((PLAN.segment_count, 3))),
                               PLAN.frames.vectors_to_local(np.arange(PLAN.segment_count),
                                                            np.ones((PLAN.segment_count, 3))))


def test_retime_only_slows_down() -> None:
    assert retime_plan(PLAN, 1.0) is PLAN
    for bad in (0.99, 0.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="only ever slowed down"):
            retime_plan(PLAN, bad)


def test_a_plan_within_the_usable_limits_is_flown_as_planned() -> None:
    roomy = FollowLimits({name: PEAKS[name] / (1 - RETIME_MARGIN) * 1.01
                          for name in ("horizontal_speed_m_s", "down_speed_m_s", "tilt_deg")})
    fit = fit_plan(PLAN, roomy)
    assert fit.factor == 1.0 and fit.plan is PLAN and fit.driver is None
    assert fit.excesses() == [] and "flown as planned" in fit.describe()


@pytest.mark.parametrize("name, power", [("horizontal_speed_m_s", 1), ("down_speed_m_s", 1),
                                         ("horizontal_acceleration_m_s2", 2)])
def test_speed_and_acceleration_set_the_factor_by_their_power(name: str, power: int) -> None:
    limit = 0.7 * PEAKS[name]
    fit = fit_plan(PLAN, FollowLimits({name: limit}, {name: "P"}))
    usable = (1 - RETIME_MARGIN) * limit
    assert fit.driver == name
    assert fit.factor == pytest.approx((PEAKS[name] / usable) ** (1 / power), rel=1e-12)
    assert fit.peaks_after[name] == pytest.approx(usable, rel=1e-9)
    assert fit.plan.duration_s == pytest.approx(PLAN.duration_s * fit.factor, rel=1e-12)
    assert dense_peaks(fit.plan)[name] <= usable * (1 + 1e-9)


def test_climb_and_descent_are_separate_limits() -> None:
    # The factory plan descends at 1.78 m/s and climbs at 0.66: a 1 m/s climb limit leaves it
    # alone, a 1 m/s descent limit slows it.
    assert fit_plan(PLAN, FollowLimits({"up_speed_m_s": 1.0})).factor == 1.0
    fit = fit_plan(PLAN, FollowLimits({"up_speed_m_s": 1.0, "down_speed_m_s": 1.0},
                                      {"down_speed_m_s": "MPC_Z_VEL_MAX_DN"}))
    assert fit.driver == "down_speed_m_s"
    assert fit.factor == pytest.approx(PEAKS["down_speed_m_s"] / 0.9, rel=1e-12)
    assert fit.excesses() == ["the plan descends at up to 1.78 m/s but the vehicle's "
                              "MPC_Z_VEL_MAX_DN is 1 m/s"]
    assert fit.describe().startswith(f"re-timed the plan ×{fit.factor:.3f} to fit the vehicle: "
                                     f"it descends at up to 1.78 m/s, the vehicle's "
                                     f"MPC_Z_VEL_MAX_DN is 1 m/s")
    assert f"{PLAN.duration_s:.1f} s → {fit.plan.duration_s:.1f} s" in fit.describe()


def test_tilt_factor_is_the_least_that_keeps_the_exact_tilt_within_the_usable_limit() -> None:
    limit = 0.5 * PEAKS["tilt_deg"]
    usable = (1 - RETIME_MARGIN) * limit
    fit = fit_plan(PLAN, FollowLimits({"tilt_deg": limit}))
    assert fit.driver == "tilt_deg"
    assert fit.peaks_after["tilt_deg"] <= usable
    assert fit.peaks_after["tilt_deg"] == pytest.approx(usable, rel=1e-5)   # not slower than needed
    assert dense_peaks(fit.plan)["tilt_deg"] <= usable
    faster = follow_peaks(PLAN.trajectory.time_scaled(fit.factor * (1 - 1e-4)), PLAN.limits)
    assert faster["tilt_deg"] > usable


def test_the_most_demanding_limit_drives_and_every_limit_holds_after() -> None:
    limits = FollowLimits({"horizontal_speed_m_s": 0.8 * PEAKS["horizontal_speed_m_s"],
                           "down_speed_m_s": 0.6 * PEAKS["down_speed_m_s"],
                           "horizontal_acceleration_m_s2": 0.5 * PEAKS["horizontal_acceleration_m_s2"],
                           "tilt_deg": 0.9 * PEAKS["tilt_deg"]})
    fit = fit_plan(PLAN, limits)
    assert fit.driver == "down_speed_m_s"                # 1/(0.6·0.9) beats √(1/(0.5·0.9))
    sampled = dense_peaks(fit.plan)
    for name, limit in limits.values.items():
        assert fit.peaks_after[name] <= (1 - RETIME_MARGIN) * limit * (1 + 1e-9)
        assert sampled[name] <= fit.peaks_after[name] * (1 + 1e-9)


def test_follow_limits_refuse_unknown_names_and_impossible_values() -> None:
    with pytest.raises(ValueError, match="unknown vehicle limit"):
        FollowLimits({"vertical_speed_m_s": 1.0})
    for name, value in (("tilt_deg", 90.0), ("down_speed_m_s", 0.0), ("up_speed_m_s", math.nan)):
        with pytest.raises(ValueError, match=name):
            FollowLimits({name: value})

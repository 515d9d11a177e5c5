"""Plan metrics (energy, peaks, path length, margins) and the yaw schedule."""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad
from test_plan_factory import GIVEN_YAW_DEG, HOLD_AT, HOLD_S, make_plan

from mavplan.mission.model import GRAVITY_M_S2

PLAN = make_plan()
M = PLAN.metrics


def _dense(per_segment: int = 4000):
    b = PLAN.trajectory.breakpoints_s
    t = np.concatenate([np.linspace(b[k], b[k + 1], per_segment) for k in range(b.size - 1)])
    return t, PLAN.evaluate(t, 1), PLAN.evaluate(t, 2)


def test_energy_equals_quadrature():
    b = PLAN.trajectory.breakpoints_s
    total = sum(quad(lambda t: float(np.sum(PLAN.evaluate(t, 2) ** 2)), b[k], b[k + 1],
                     epsabs=1e-12, epsrel=1e-12)[0] for k in range(b.size - 1))
    assert abs(M.energy_m2_s3 - total) <= 1e-10 * total


def test_path_length_equals_quadrature():
    b = PLAN.trajectory.breakpoints_s
    total = sum(quad(lambda t: float(np.linalg.norm(PLAN.evaluate(t, 1))), b[k], b[k + 1],
                     epsabs=1e-11, epsrel=1e-11, limit=200)[0] for k in range(b.size - 1))
    assert abs(M.path_length_m - total) <= 1e-8 * total
    chord = np.linalg.norm(np.diff(PLAN.waypoints_ned_m, axis=0), axis=1).sum()
    assert M.path_length_m >= chord


def test_peaks_match_dense_samples_and_are_never_below_them():
    _, v, a = _dense()
    dense = {
        "peak_horizontal_speed_m_s": np.hypot(v[:, 0], v[:, 1]).max(),
        "peak_vertical_speed_m_s": np.abs(v[:, 2]).max(),
        "peak_horizontal_acceleration_m_s2": np.hypot(a[:, 0], a[:, 1]).max(),
        "peak_vertical_acceleration_m_s2": np.abs(a[:, 2]).max(),
        "peak_tilt_deg": np.degrees(np.arctan2(np.hypot(a[:, 0], a[:, 1]), GRAVITY_M_S2 - a[:, 2])).max(),
    }
    for name, sampled in dense.items():
        exact = getattr(M, name)
        assert exact >= sampled - 1e-12, name
        assert exact <= sampled * (1 + 1e-5) + 1e-9, name


def test_counts_duration_and_margins():
    assert M.segment_count == PLAN.segment_count and M.waypoint_count == len(PLAN.waypoints_ned_m)
    assert M.duration_s == PLAN.duration_s
    margins = M.margins(PLAN.limits)
    peak, limit, margin = margins["horizontal_acceleration_m_s2"]
    assert limit == PLAN.limits.effective_horizontal_acceleration_m_s2 == 5.0
    assert margin == limit - peak == limit - M.peak_horizontal_acceleration_m_s2
    assert set(margins) == {"horizontal_speed_m_s", "vertical_speed_m_s", "horizontal_acceleration_m_s2",
                            "vertical_acceleration_m_s2", "tilt_deg"}


def test_yaw_faces_travel_and_is_continuous_through_180():
    t, v, _ = _dense(400)
    yaw, rate = PLAN.yaw.evaluate(t)
    # No jumps: the unwrapped yaw moves at most |rate|max · dt between samples.
    step = np.abs(np.diff(yaw))
    assert step.max() <= np.abs(rate).max() * np.diff(t).max() * 1.01 + 1e-12
    # Heading crosses ±180° (travelling west, south-west to north-west) without a jump.
    wrapped, _ = PLAN.yaw_at(t)
    assert wrapped.max() > 3.0 and wrapped.min() < -3.0
    # At every free keyframe the yaw is exactly the direction of travel.
    keys = PLAN.yaw.times_s
    kv = PLAN.evaluate(keys, 1)
    moving = np.hypot(kv[:, 0], kv[:, 1]) >= 0.5
    heading = np.arctan2(kv[moving, 1], kv[moving, 0])
    given_window = (keys[moving] > PLAN.waypoint_times_s[HOLD_AT - 1]) & \
                   (keys[moving] < PLAN.waypoint_times_s[HOLD_AT + 1])
    diff = np.remainder(PLAN.yaw.yaw_rad[moving] - heading + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(diff[~given_window], 0.0, atol=1e-12)
    # Yaw rate is continuous (PCHIP is C1): rates on both sides of every keyframe agree.
    eps = 1e-7
    _, r_left = PLAN.yaw.evaluate(keys[1:-1] - eps)
    _, r_right = PLAN.yaw.evaluate(keys[1:-1] + eps)
    np.testing.assert_allclose(r_left, r_right, atol=1e-4)


def test_given_yaw_is_held_through_the_hold():
    t0 = PLAN.waypoint_times_s[HOLD_AT]
    hold = np.linspace(t0, t0 + HOLD_S, 17)
    wrapped, rate = PLAN.yaw_at(hold)
    np.testing.assert_allclose(np.degrees(wrapped), GIVEN_YAW_DEG, atol=1e-9)
    np.testing.assert_allclose(rate[1:-1], 0.0, atol=1e-12)
    sp = PLAN.setpoint_at(t0 + 1.0)
    assert abs(math.degrees(sp.yaw_rad) - GIVEN_YAW_DEG) < 1e-9

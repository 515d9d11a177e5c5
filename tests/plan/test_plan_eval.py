"""Plan evaluation: vectorised and scalar paths agree, explicit outside policy, guidance law."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_plan_factory import make_plan

from mavplan.mission.model import Weights
from mavplan.trajectory.optimal_law import error_feedback, gains

PLAN = make_plan()


def test_outside_raises_or_holds():
    end = PLAN.duration_s
    for bad in (-0.01, end + 0.01, math.nan):
        with pytest.raises(ValueError):
            PLAN.evaluate(bad)
        with pytest.raises(ValueError):
            PLAN.setpoint_at(bad)
    held = PLAN.evaluate([-5.0, end + 5.0], 0, outside="hold")
    np.testing.assert_array_equal(held[0], PLAN.evaluate(0.0))
    np.testing.assert_array_equal(held[1], PLAN.evaluate(end))
    for d in (1, 2, 3):
        np.testing.assert_array_equal(PLAN.evaluate([-5.0, end + 5.0], d, outside="hold"), 0.0)
    sp = PLAN.setpoint_at(end + 3.0, outside="hold")
    assert sp.position_ned_m == tuple(PLAN.evaluate(end).tolist())
    assert sp.velocity_ned_m_s == (0.0, 0.0, 0.0) and sp.acceleration_ned_m_s2 == (0.0, 0.0, 0.0)
    assert sp.yaw_rate_rad_s == 0.0
    assert sp.yaw_rad == pytest.approx(float(PLAN.yaw_at(end)[0]), abs=1e-12)
    with pytest.raises(ValueError):
        PLAN.evaluate(1.0, 4)


def test_setpoint_at_agrees_with_evaluate():
    rng = np.random.default_rng(11)
    times = np.concatenate([rng.uniform(0, PLAN.duration_s, 300), PLAN.trajectory.breakpoints_s,
                            PLAN.yaw.times_s])
    pos, vel, acc = (PLAN.evaluate(times, d) for d in (0, 1, 2))
    yaw, rate = PLAN.yaw_at(times)
    for i, t in enumerate(times.tolist()):
        sp = PLAN.setpoint_at(t)
        assert type(sp.position_ned_m[0]) is float and type(sp.yaw_rad) is float
        np.testing.assert_allclose(sp.position_ned_m, pos[i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(sp.velocity_ned_m_s, vel[i], rtol=0, atol=1e-12)
        np.testing.assert_allclose(sp.acceleration_ned_m_s2, acc[i], rtol=0, atol=1e-12)
        assert abs(math.remainder(sp.yaw_rad - yaw[i], 2 * math.pi)) < 1e-12
        assert -math.pi <= sp.yaw_rad < math.pi
        assert sp.yaw_rate_rad_s == pytest.approx(rate[i], abs=1e-12)


def test_sample_includes_end_and_uses_stream_rate():
    s = PLAN.sample()
    assert s.time_s[0] == 0.0 and s.time_s[-1] == PLAN.duration_s
    np.testing.assert_allclose(np.diff(s.time_s)[:-1], 1 / PLAN.stream_rate_hz, rtol=1e-9)
    np.testing.assert_array_equal(s.position_ned_m, PLAN.evaluate(s.time_s))
    coarse = PLAN.sample(2.9)  # 49 s: 143 ticks, then the end itself
    assert coarse.time_s.size == math.floor(PLAN.duration_s * 2.9) + 1 + 1
    assert PLAN.sample(4.0).time_s.size == 49 * 4 + 1  # the end is a tick


def test_acceleration_profile_and_gain_schedule():
    t, a = PLAN.acceleration_profile
    np.testing.assert_array_equal(a, PLAN.evaluate(t, 2))
    g = PLAN.gain_schedule
    breaks = PLAN.trajectory.breakpoints_s
    assert np.all(g.time_to_go_s >= 0) and np.all(g.time_to_go_s <= np.diff(breaks).max())
    np.testing.assert_allclose(g.time_to_go_s, breaks[g.segment + 1] - g.time_s)
    expected = gains(g.time_to_go_s, PLAN.weights.c1, PLAN.weights.c2, PLAN.weights.c3,
                     min_time_to_go_s=PLAN.min_time_to_go_s)
    np.testing.assert_array_equal(g.a_v, expected.a_v)


def test_guidance_on_the_reference_is_the_reference_acceleration():
    for t in (0.0, 3.3, 17.0, PLAN.duration_s):
        sp = PLAN.setpoint_at(t)
        a = PLAN.guidance_acceleration(t, sp.position_ned_m, sp.velocity_ned_m_s)
        assert a == pytest.approx(sp.acceleration_ned_m_s2, abs=1e-12)


def test_guidance_equals_vectorised_error_feedback():
    rng = np.random.default_rng(5)
    for t in rng.uniform(0, PLAN.duration_s, 50).tolist():
        pos = PLAN.evaluate(t) + rng.normal(size=3)
        vel = PLAN.evaluate(t, 1) + rng.normal(size=3)
        k = int(PLAN.trajectory.segment_index(t))
        tau = PLAN.trajectory.breakpoints_s[k + 1] - t
        w = PLAN.weights
        expected = error_feedback(PLAN.evaluate(t, 2), pos - PLAN.evaluate(t), vel - PLAN.evaluate(t, 1),
                                  tau, w.c1, w.c2, w.c3,
                                  min_time_to_go_s=PLAN.guidance_min_time_to_go_s)
        got = PLAN.guidance_acceleration(t, tuple(pos), tuple(vel))
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_guidance_range_time_to_go_eq32():
    t = 8.0  # inside segment 1, moving
    k = int(PLAN.trajectory.segment_index(t))
    target = PLAN.evaluate(PLAN.trajectory.breakpoints_s[k + 1])
    pos = PLAN.evaluate(t) + np.array([0.5, -0.3, 0.1])
    vel = PLAN.evaluate(t, 1)
    rel = target - pos
    tau = float(rel @ rel / (rel @ vel))  # D / (closing speed)
    w = PLAN.weights
    expected = error_feedback(PLAN.evaluate(t, 2), pos - PLAN.evaluate(t), np.zeros(3), tau,
                              w.c1, w.c2, w.c3)
    got = PLAN.guidance_acceleration(t, tuple(pos), tuple(vel), time_to_go="range")
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    # Not closing (moving away): falls back to the schedule.
    away = PLAN.guidance_acceleration(t, tuple(pos), tuple(-vel - rel), time_to_go="range")
    sched = PLAN.guidance_acceleration(t, tuple(pos), tuple(-vel - rel))
    assert away == sched


def test_guidance_flies_a_perturbed_double_integrator_back_onto_the_plan():
    """Closed loop with a hard-constraint law: an initial 3 m error vanishes by segment's end."""
    plan = make_plan(weights=Weights(c1=math.inf, c2=math.inf, c3=1.0))
    t_end = plan.trajectory.breakpoints_s[2]  # end of segment 1
    t0 = plan.trajectory.breakpoints_s[1]

    def rhs(t, y):
        # The exact terminal constraint needs τ → 0: one stream period, not the flown 1 s.
        return np.concatenate([y[3:], plan.guidance_acceleration(
            t, tuple(y[:3]), tuple(y[3:]), min_time_to_go_s=plan.min_time_to_go_s)])

    y0 = np.concatenate([plan.evaluate(t0) + [3.0, -2.0, 1.0], plan.evaluate(t0, 1)])
    sol = solve_ivp(rhs, (t0, t_end), y0, max_step=0.02, rtol=1e-9, atol=1e-9)
    err = np.linalg.norm(sol.y[:3, -1] - plan.evaluate(t_end))
    assert err < 1e-3


def test_tracking_error_in_segment_frames():
    t = np.array([10.0, 20.0])  # segments 1 and 2 of the factory plan
    k = PLAN.trajectory.segment_index(t)
    R = PLAN.frames.rotations_local_to_ned[k]
    offset_local = np.array([[0.5, -2.0, 1.5], [-1.0, 0.25, -3.0]])
    actual = PLAN.evaluate(t) + np.einsum("kij,kj->ki", R, offset_local)
    np.testing.assert_allclose(PLAN.tracking_error_local(t, actual), offset_local, atol=1e-12)
    # Lateral (Z) is to the right of travel: for a north-going chord, east.
    f = PLAN.frames
    assert np.allclose(np.cross(f.rotations_local_to_ned[:, :, 0], [0, 0, -1.0]),
                       f.rotations_local_to_ned[:, :, 2])


def test_sample_times_end_exactly_at_the_duration():
    from mavplan.plan import sample_times
    for duration, rate, count in ((1.0 - 1e-12, 10.0, 11), (1.0 + 1e-12, 10.0, 11), (0.95, 10.0, 11),
                                  (2.0, 4.0, 9), (0.01, 50.0, 2)):
        t = sample_times(duration, rate)
        assert t[-1] == duration and t.size == count and np.all(np.diff(t) > 0), (duration, t)

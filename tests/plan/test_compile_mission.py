"""compile_mission on Mission objects: waypoints, holds, yaw, limits, items; refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavplan.compiler import compile_mission, plan_report, verify_limits
from mavplan.errors import InfeasibleError, InputError
from mavplan.mission.model import (GeodeticPoint, Limits, Mission, MissionItem, NotFlown,
                                   PositionNed, Waypoint)
from mavplan.trajectory.junctions import solve_quintics
from mavplan.trajectory.piecewise import PiecewiseQuintic

HOME = GeodeticPoint(47.397742, 8.545594, 488.0)


def _mission(points, **kwargs) -> Mission:
    extra = kwargs.pop("waypoint_kwargs", {})
    wps = tuple(Waypoint(PositionNed(*map(float, p)), source_seq=i + 1, **extra.get(i, {}))
                for i, p in enumerate(points))
    return Mission(home=HOME, waypoints=wps, source_path=kwargs.pop("source_path", None), **kwargs)


def test_compiled_plan_hits_waypoints_holds_and_given_yaw_within_limits():
    camera = MissionItem(seq=4, frame=2, command=2000)
    mission = _mission([(0, 0, -10), (40, 10, -15), (60, 60, -15), (20, 80, -12)],
                       waypoint_kwargs={2: {"hold_s": 4.0, "yaw_deg": -170.0},
                                        1: {"speed_m_s": 3.0}},
                       items=(camera,), not_flown=(NotFlown(camera, "IMAGE_START_CAPTURE: camera"),),
                       limits=Limits(horizontal_speed_m_s=6.0, vertical_speed_m_s=1.5))
    plan = compile_mission(mission)
    np.testing.assert_allclose(plan.evaluate(plan.waypoint_times_s), plan.waypoints_ned_m, atol=1e-9)
    assert np.linalg.norm(plan.evaluate(plan.waypoint_times_s[1], 1)) == pytest.approx(3.0, rel=1e-9)
    t_hold = plan.waypoint_times_s[2] + np.linspace(0, 4.0, 5)
    np.testing.assert_allclose(plan.evaluate(t_hold), np.broadcast_to([60, 60, -15], (5, 3)), atol=1e-9)
    np.testing.assert_allclose(np.degrees(plan.yaw_at(t_hold)[0]), -170.0, atol=1e-9)
    for _, limit, margin in plan.metrics.margins(plan.limits).values():
        assert margin >= -1e-9 * limit
    assert plan.not_flown == mission.not_flown and plan.items == mission.items
    assert plan.frames.origins_ned_m.shape == (plan.segment_count, 3)
    report = plan_report(plan)
    assert "item 4: IMAGE_START_CAPTURE: camera" in report and "1 hold" in report


def test_fixed_speed_above_limit_is_infeasible_naming_segment_limit_and_items(tmp_path):
    mission = _mission([(0, 0, -10), (40, 0, -10), (80, 0, -10)],
                       waypoint_kwargs={1: {"speed_m_s": 20.0}}, source_path=tmp_path / "m.yaml")
    with pytest.raises(InfeasibleError) as info:
        compile_mission(mission)
    message = str(info.value)
    assert message.startswith(f"{tmp_path / 'm.yaml'}: segment ")
    assert info.value.limit == "horizontal_speed_m_s"
    assert "item" in message and "\n" not in message


def test_take_off_point_alone_is_refused_by_item():
    with pytest.raises(InputError, match="item 1: the mission has only its take-off point"):
        compile_mission(_mission([(0, 0, -10)]))
    plan = compile_mission(_mission([(0, 0, -10)], waypoint_kwargs={0: {"hold_s": 5.0}}))
    assert plan.duration_s == 5.0


def test_verify_limits_refuses_a_trajectory_over_a_limit():
    p = np.array([[0, 0, -10], [50, 0, -10], [50, 50, -10.0]])
    coef = solve_quintics(p, [5.0, 20.0])  # 50 m in 5 s from rest: far above 8 m/s
    traj = PiecewiseQuintic(np.array([0.0, 5.0, 25.0]), coef)
    with pytest.raises(InfeasibleError) as info:
        verify_limits(traj, Limits(), source="x.yaml")
    assert info.value.segment == 0 and info.value.limit == "horizontal_speed_m_s"
    verify_limits(traj, Limits(horizontal_speed_m_s=30.0, horizontal_acceleration_m_s2=20.0,
                               tilt_max_deg=80.0))


def test_plan_times_are_deterministic():
    mission = _mission([(0, 0, -10), (30, -20, -20), (-10, -40, -20)])
    a, b = compile_mission(mission), compile_mission(mission)
    assert a.trajectory.coefficients.tobytes() == b.trajectory.coefficients.tobytes()
    assert math.isfinite(a.metrics.energy_m2_s3) and a.metrics.energy_m2_s3 > 0


from hypothesis import given, settings, strategies as st  # noqa: E402


@st.composite
def random_missions(draw):
    n = draw(st.integers(2, 7))
    legs = draw(st.lists(st.tuples(st.floats(-80, 80), st.floats(-80, 80), st.floats(-8, 8)),
                         min_size=n, max_size=n))
    points = [(0.0, 0.0, -10.0)]
    for dn, de, dd in legs:
        n0, e0, d0 = points[-1]
        if math.hypot(dn, de) + abs(dd) < 1.0:
            dn += 5.0
        points.append((n0 + dn, e0 + de, min(-2.0, d0 + dd)))
    holds = draw(st.lists(st.sampled_from([0.0, 0.0, 2.0]), min_size=len(points), max_size=len(points)))
    yaws = draw(st.lists(st.one_of(st.none(), st.floats(-180, 180)), min_size=len(points),
                         max_size=len(points)))
    return _mission(points, waypoint_kwargs={i: {"hold_s": h, "yaw_deg": y}
                                             for i, (h, y) in enumerate(zip(holds, yaws))})


@settings(max_examples=15, deadline=None, derandomize=True)
@given(random_missions())
def test_random_missions_compile_exactly_and_round_trip(tmp_path_factory, mission):
    from mavplan.plan import load_plan, save_plan
    plan = compile_mission(mission)
    np.testing.assert_allclose(plan.evaluate(plan.waypoint_times_s), plan.waypoints_ned_m, atol=1e-9)
    for _, limit, margin in plan.metrics.margins(plan.limits).values():
        assert margin >= -1e-9 * limit
    yaw, _ = plan.yaw.evaluate(np.linspace(0, plan.duration_s, 2000))
    assert np.all(np.isfinite(yaw))
    given_at = np.isfinite(plan.waypoint_yaw_deg)
    got = np.degrees(plan.yaw_at(plan.waypoint_times_s[given_at])[0])
    diff = np.remainder(got - plan.waypoint_yaw_deg[given_at] + 180.0, 360.0) - 180.0
    np.testing.assert_allclose(diff, 0.0, atol=1e-9)
    back = load_plan(save_plan(plan, tmp_path_factory.mktemp("rt") / "p.json"))
    assert back.trajectory.coefficients.tobytes() == plan.trajectory.coefficients.tobytes()
    t = float(plan.duration_s) * 0.37
    assert back.setpoint_at(t) == plan.setpoint_at(t)


def test_reported_peaks_equal_an_independent_exact_solve_of_every_segment():
    """compile_mission checks the limits on build_trajectory's report (one exact verification);
    the peaks it keeps must be those of the plan's own coefficients, every segment solved."""
    from mavplan.trajectory.extrema import QUANTITIES, limit_vector, segment_maxima

    rng = np.random.default_rng(7)
    points = np.c_[np.cumsum(rng.uniform(-40, 40, (60, 2)), axis=0), -rng.uniform(5, 40, 60)]
    mission = _mission(points, waypoint_kwargs={9: {"hold_s": 2.0}, 20: {"speed_m_s": 4.0}})
    plan = compile_mission(mission)
    traj = plan.trajectory
    every = segment_maxima(traj.coefficients, traj.durations_s, prefilter=False).value.max(axis=1)
    kept = [plan.metrics.peak_horizontal_speed_m_s, plan.metrics.peak_vertical_speed_m_s,
            plan.metrics.peak_horizontal_acceleration_m_s2,
            plan.metrics.peak_vertical_acceleration_m_s2, plan.metrics.peak_tilt_deg]
    np.testing.assert_allclose(kept, every, rtol=1e-9)
    assert np.all(every <= limit_vector(mission.limits) * (1 + 1e-9))
    independent = verify_limits(traj, mission.limits)  # no peaks given: solved again here
    np.testing.assert_allclose([independent[q][0] for q in QUANTITIES], every, rtol=1e-9)


def test_path_length_and_headings_match_evaluation_at_the_same_times():
    """The block sampling of path length and travel headings agrees with Plan.evaluate."""
    from scipy.integrate import quad

    from mavplan.compiler import path_length_m

    mission = _mission([(0, 0, -10), (40, 10, -15), (60, 60, -15), (20, 80, -12), (0, 0, -10)],
                       waypoint_kwargs={2: {"hold_s": 3.0}})
    plan = compile_mission(mission)
    b = plan.trajectory.breakpoints_s
    total = sum(quad(lambda t: float(np.linalg.norm(plan.evaluate(t, 1))), b[k], b[k + 1],
                     epsabs=1e-11, epsrel=1e-11, limit=200)[0] for k in range(b.size - 1))
    assert path_length_m(plan.trajectory) == pytest.approx(total, rel=1e-8)
    keys = plan.yaw.times_s[1:-1]  # inner keyframes: headings of the horizontal velocity
    v = plan.evaluate(keys, 1)
    np.testing.assert_allclose(np.angle(np.exp(1j * (plan.yaw.yaw_rad[1:-1]
                                                    - np.arctan2(v[:, 1], v[:, 0])))), 0, atol=1e-9)
    assert np.all(np.hypot(v[:, 0], v[:, 1]) >= 0.5)

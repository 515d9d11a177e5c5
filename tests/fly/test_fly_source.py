"""The plan setpoint source, its re-planning, and the flight-summary figures (no network)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavplan.compiler import compile_mission
from mavplan.link._mavlink import mavlink
from mavplan.link.plan_source import PlanSource
from mavplan.link.streamer import SetpointNed, encode_setpoint, type_mask_for
from mavplan.mission import load_mission
from mavplan.report.measures import acceleration_energy, closest_approach_m, waypoint_misses


@pytest.fixture(scope="module")
def paper_plan(missions_dir):
    return compile_mission(load_mission(missions_dir / "paper_three_sections.yaml"))


def test_reference_source_holds_start_follows_plan_and_holds_end(paper_plan) -> None:
    origin = (3.0, -2.0, 0.5)
    source = PlanSource(paper_plan, origin)
    before = source(100.0)       # not started: hold the first point at rest
    assert before.position_ned_m == pytest.approx(np.add(paper_plan.waypoints_ned_m[0], origin))
    assert before.velocity_ned_m_s == (0.0, 0.0, 0.0)
    source.start_vehicle_s = 200.0
    t = 12.345
    sp = source(200.0 + t)
    ref = paper_plan.setpoint_at(t)
    assert sp.position_ned_m == pytest.approx(np.add(ref.position_ned_m, origin), abs=1e-12)
    assert sp.velocity_ned_m_s == pytest.approx(ref.velocity_ned_m_s, abs=1e-12)
    assert sp.acceleration_ned_m_s2 == pytest.approx(ref.acceleration_ned_m_s2, abs=1e-12)
    assert sp.yaw_rad == pytest.approx(ref.yaw_rad)
    after = source(200.0 + paper_plan.duration_s + 5.0)
    assert after.position_ned_m == pytest.approx(np.add(paper_plan.waypoints_ned_m[-1], origin),
                                                 abs=1e-9)
    source.stop()
    assert source(250.0) is None
    # Only setpoints inside the plan count towards the commanded energy.
    assert [c[0] for c in source.commanded] == [pytest.approx(t)]


def test_setpoint_message_carries_everything_with_mavsdk_mask(paper_plan) -> None:
    sp = PlanSource(paper_plan, (0.0, 0.0, 0.0))(0.0)
    assert type_mask_for(sp) == 0x0800
    assert type_mask_for(SetpointNed((1.0, 2.0, math.nan))) == 0x0DFF  # a partial group is ignored
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    message = encode_setpoint(mav, sp, 123456, 1, 1)
    decoded = mav.parse_buffer(message.pack(mav))[0]
    assert decoded.get_type() == "SET_POSITION_TARGET_LOCAL_NED"
    assert decoded.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED
    assert decoded.time_boot_ms == 123456
    assert (decoded.x, decoded.y, decoded.z) == pytest.approx(sp.position_ned_m, abs=1e-5)


def test_guidance_replans_the_segment_from_the_measured_state(paper_plan) -> None:
    messages: list[str] = []
    measured = {"state": None}
    source = PlanSource(paper_plan, (0.0, 0.0, 0.0), mode="guidance",
                        state=lambda: measured["state"], replan_threshold_m=0.5,
                        on_replan=messages.append)
    source.start_vehicle_s = 0.0
    t = 20.0                                   # inside segment 3 (18.7 s .. 31.8 s)
    ref = paper_plan.setpoint_at(t)
    # On the reference: the law returns the reference acceleration.
    measured["state"] = (t, ref.position_ned_m, ref.velocity_ned_m_s)
    sp = source(t)
    assert sp.acceleration_ned_m_s2 == pytest.approx(ref.acceleration_ned_m_s2, abs=1e-9)
    # 0.3 m off: corrected towards the reference, no re-plan.
    off = (ref.position_ned_m[0], ref.position_ned_m[1] + 0.3, ref.position_ned_m[2])
    measured["state"] = (t, off, ref.velocity_ned_m_s)
    sp = source(t)
    assert sp.acceleration_ned_m_s2[1] < ref.acceleration_ned_m_s2[1]
    assert not messages
    # 2 m off: re-planned from the measured state to the segment's end.
    far = (ref.position_ned_m[0] + 2.0, ref.position_ned_m[1], ref.position_ned_m[2])
    measured["state"] = (t, far, ref.velocity_ned_m_s)
    sp = source(t)
    assert len(messages) == 1 and "segment 3" in messages[0] and "re-planned" in messages[0]
    assert sp.position_ned_m == pytest.approx(far, abs=1e-9)   # starts where the vehicle is
    t_end = paper_plan.trajectory.breakpoints_s[3]
    end_ref, end_new = paper_plan.setpoint_at(t_end - 1e-9), source.reference(t_end - 1e-9)
    assert end_new[0] == pytest.approx(end_ref.position_ned_m, abs=1e-6)   # and rejoins
    assert end_new[1] == pytest.approx(end_ref.velocity_ned_m_s, abs=1e-5)
    after = source.reference(t_end + 0.5)[0]
    assert after == pytest.approx(paper_plan.setpoint_at(t_end + 0.5).position_ned_m)


def test_closest_approach_uses_the_segments_between_samples() -> None:
    track = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])     # passes 0.1 m from the point
    assert closest_approach_m(track, [0.1, 0.0, 0.0]) == pytest.approx(0.1)
    t = np.linspace(0.0, 10.0, 101)
    p = np.stack([t, np.zeros_like(t), np.zeros_like(t)], axis=1)
    misses = waypoint_misses(t, p, [[0, 0.05, 0], [5, 0, 0.2], [10, 0, 0], [20, 0, 0]],
                             [0.0, 5.0, 10.0, 20.0])
    assert misses[:3] == pytest.approx((0.05, 0.2, 0.0))
    assert misses[3] == math.inf     # never reached in its window


def test_energy_is_the_integral_of_squared_acceleration() -> None:
    t = np.linspace(0.0, 2.0, 2001)
    a = np.stack([np.full_like(t, 3.0), np.zeros_like(t), np.full_like(t, 4.0)], axis=1)
    assert acceleration_energy(t, a) == pytest.approx(50.0)


def test_guidance_law_is_the_plans_law_away_from_the_segment_end(paper_plan) -> None:
    state = {"value": None}
    source = PlanSource(paper_plan, (0.0, 0.0, 0.0), mode="guidance",
                        state=lambda: state["value"], replan_threshold_m=10.0)
    source.start_vehicle_s = 0.0
    t = 20.0   # 11.8 s before the segment's end: above the time-to-go floor
    ref = paper_plan.setpoint_at(t)
    p = (ref.position_ned_m[0] + 0.2, ref.position_ned_m[1] - 0.1, ref.position_ned_m[2])
    v = (ref.velocity_ned_m_s[0], ref.velocity_ned_m_s[1] + 0.3, ref.velocity_ned_m_s[2])
    state["value"] = (t, p, v)
    assert source(t).acceleration_ned_m_s2 == pytest.approx(
        paper_plan.guidance_acceleration(t, p, v), abs=1e-12)

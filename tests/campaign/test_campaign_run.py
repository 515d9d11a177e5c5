"""One campaign run: a lockstep simulated flight, deterministic per seed."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mavplan.campaign import ConditionSpec, fly_run, run_campaign
from mavplan.campaign.conditions import Conditions
from mavplan.campaign.run import (CAMPAIGN_LOOP_RATES, CLOCK_REFIT_STEADY_S, LoopRates,
                                  fence_clearance_m, run_options)
from mavplan.mission.airspace import Airspace, FenceCircle, FencePolygon


def test_a_calm_run_flies_the_plan_closely(short_plan) -> None:
    result = fly_run(short_plan, Conditions(seed=1))
    assert result.outcome == "completed", result.message
    assert result.message == "plan flown, vehicle in hold"   # fly's Flight's own words
    assert result.failsafes == ()
    assert result.rms_tracking_error_m < 0.1 and result.worst_waypoint_miss_m < 0.3
    # fitted to the simulated PX4's MPC_ACC_HOR (3 m/s², flown within 90 %): a little slower
    assert 1.0 < result.retime_factor < 1.2
    assert math.isclose(result.plan_flown_s, short_plan.duration_s * result.retime_factor,
                        abs_tol=0.1)
    assert result.setpoints_sent > short_plan.duration_s * short_plan.stream_rate_hz
    assert result.packets_lost == 0 and math.isinf(result.min_fence_clearance_m)


def test_the_same_seed_flies_the_same_figures_and_wind_costs_tracking(short_plan) -> None:
    windy = Conditions(seed=4, wind_ned_m_s=(6.0, 3.0, 0.0), gusts_w20_m_s=4.0,
                       latency_ms=40.0, jitter_ms=15.0, loss=0.05)
    first, again = fly_run(short_plan, windy), fly_run(short_plan, windy)
    assert first.figures() == again.figures()
    assert first.outcome == "completed" and first.packets_lost > 0
    other = fly_run(short_plan, replace(windy, seed=5))
    assert other.figures() != first.figures()
    calm = fly_run(short_plan, Conditions(seed=4))
    assert first.rms_tracking_error_m > calm.rms_tracking_error_m


def test_a_run_flies_against_the_simulated_ardupilot_too(short_plan) -> None:
    px4 = fly_run(short_plan, Conditions(seed=1))
    ardupilot = fly_run(short_plan, Conditions(seed=1), autopilot="ardupilot")
    assert ardupilot.outcome == "completed", ardupilot.message
    assert ardupilot.failsafes == () and ardupilot.rms_tracking_error_m < 0.1
    # re-timed to ArduPilot's own limits (its WPNAV parameters), not PX4's
    assert ardupilot.retime_factor != px4.retime_factor and ardupilot.retime_factor > 1.0


def test_a_plan_ending_in_land_waits_in_simulated_time_until_landed_and_disarmed(
        short_plan, short_mission, tmp_path) -> None:
    from mavplan.compiler import compile_mission
    from mavplan.mission import load_mission
    landing = tmp_path / "land.yaml"
    landing.write_text(short_mission.read_text().replace("end: hold", "end: land"))
    result = fly_run(compile_mission(load_mission(landing)), Conditions(seed=1))
    assert result.outcome == "completed", result.message
    assert result.message.startswith("plan flown, vehicle in land; landed and disarmed ")
    assert result.failsafes == ()
    # about 9 m down at PX4's landing speeds after the same flight ending in hold
    held = fly_run(short_plan, Conditions(seed=1))
    assert result.flight_s > held.flight_s + 5.0


def test_guidance_mode_completes(short_plan) -> None:
    result = fly_run(short_plan, Conditions(seed=2, wind_ned_m_s=(4.0, 0.0, 0.0)), "guidance")
    assert result.outcome == "completed", result.message
    assert result.rms_tracking_error_m < 0.3


def test_only_seed_reflies_the_run_of_that_seed(short_plan) -> None:
    spec = ConditionSpec(wind_random={"speed": (0.0, 6.0), "direction": (0.0, 360.0)})
    results = run_campaign(short_plan, spec, runs=2, seed=11)
    again = run_campaign(short_plan, spec, runs=5, seed=99, only_seed=results[1].seed)
    assert len(again) == 1 and again[0].figures() == results[1].figures()


def test_fence_clearance_is_signed_distance_to_every_boundary() -> None:
    airspace = Airspace(
        circles=(FenceCircle((0.0, 0.0), 50.0, True, "c"),
                 FenceCircle((30.0, 0.0), 5.0, False, "x")),
        polygons=(FencePolygon(((-10.0, -10.0), (40.0, -10.0), (40.0, 40.0), (-10.0, 40.0)),
                               True, "p"),),
        max_alt_m=20.0)
    points = np.array([[0.0, 0.0, -10.0], [20.0, 0.0, -12.0]])
    # point 2: 5 m from the exclusion circle, 10 m from the polygon's west edge, 8 m
    # below the ceiling; point 1: 10 m from the polygon, 10 m below the ceiling
    assert math.isclose(fence_clearance_m(airspace, points), 5.0)
    assert math.isclose(fence_clearance_m(airspace, np.array([[45.0, 0.0, -5.0]])), -5.0)
    assert math.isinf(fence_clearance_m(Airspace(), points))


def test_a_slow_lossy_link_flies_late_and_an_almost_dead_one_not_at_all(short_plan) -> None:
    # (seed 4: at 50 % each way an ACK round trip gets through one send in four, so with 4
    # sends about a third of the seeds fail at arming, as seeds 3 and 5 do)
    slow = fly_run(short_plan, Conditions(seed=4, latency_ms=900.0, loss=0.5))
    # the lead is capped at 0.5 s: 0.9 s each way leaves the vehicle metres behind the plan
    assert slow.outcome == "completed" and slow.rms_tracking_error_m > 1.0
    assert slow.packets_lost > 0.4 * slow.setpoints_sent
    # 90 % each way: the vehicle is found, but arming never gets its ACK through; as `fly`
    # does after the take-off command, the flight ends in hold, nothing streamed
    dead = fly_run(short_plan, Conditions(seed=3, loss=0.9))
    assert dead.outcome == "aborted" and "ARM_DISARM: no COMMAND_ACK" in dead.message
    assert dead.setpoints_sent == 0 and math.isnan(dead.rms_tracking_error_m)


def test_an_outage_past_the_setpoint_timeout_ends_link_lost_and_the_vehicle_fails_safe(
        short_plan) -> None:
    # seed 7 of this model: a spell down once the plan is being flown
    bursty = Conditions(seed=7, outage_rate_per_min=4.0, outage_mean_s=3.0)
    lost = fly_run(short_plan, bursty)
    assert lost.outcome == "link lost", lost.message
    assert "past its 1 s setpoint timeout" in lost.message and lost.link_down_s > 1.0
    # the ground station commanded nothing; the simulated PX4's offboard-loss failsafe
    # (COM_OBL_ACT 0) landed it, seen once the link was back
    assert "vehicle's own failsafe is in charge" in lost.message
    assert "mode changed to AUTO.LAND (not commanded)" in lost.failsafes
    assert fly_run(short_plan, bursty).figures() == lost.figures()   # outages are seeded too
    calm = fly_run(short_plan, replace(bursty, outage_rate_per_min=0.0))
    assert calm.outcome == "completed" and calm.link_down_s == 0.0


def test_a_steady_link_refits_the_clock_once_a_second_and_flies_the_same_figures(
        short_plan) -> None:
    # no jitter: a fixed latency, loss and an outage, in wind and gusts
    steady = Conditions(seed=3, wind_ned_m_s=(4.0, 1.0, 0.0), gusts_w20_m_s=2.0,
                        latency_ms=30.0, loss=0.05, outage_rate_per_min=2.0, outage_mean_s=0.4)
    assert run_options(steady_link=True).clock_refit_interval_s == CLOCK_REFIT_STEADY_S
    cheap = fly_run(short_plan, steady)
    refitted = fly_run(short_plan, steady, options=run_options(steady_link=False))
    assert cheap.outcome == "completed" and cheap.packets_lost > 0
    # The same line at every refit; the refits a slip check triggers fall elsewhere in the
    # window, which moves the figures by micrometres.
    exact, close = cheap.figures(), refitted.figures()
    assert exact.keys() == close.keys()
    for key, value in exact.items():
        if isinstance(value, float):
            assert value == pytest.approx(close[key], abs=1e-5, rel=1e-6, nan_ok=True), key
        else:
            assert value == close[key], key
    # with jitter the refit follows the delay: the default stays every 0.2 s
    assert run_options().clock_refit_interval_s < CLOCK_REFIT_STEADY_S


def test_loop_rates_are_a_whole_number_of_physics_steps_per_control_period() -> None:
    assert CAMPAIGN_LOOP_RATES.steps_per_period == 2            # 200 Hz over 10 ms
    assert LoopRates(1000.0, 500.0, 250.0, 100.0).steps_per_period == 10
    for physics_hz in (250.0, 50.0, math.nan):                 # 2.5 and 0.5 steps, none
        with pytest.raises(ValueError, match="not a whole number of steps"):
            LoopRates(physics_hz, 250.0, 250.0, 50.0)

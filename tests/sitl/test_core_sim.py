"""The Simulator facade: determinism, reset, exit statuses, wind model, noise, invariants."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sitl.core.params import VehicleParams
from sitl.core.sim import Setpoint, SimStatus, Simulator, StateNoise, simulate
from sitl.core.wind import Wind, WindParams, dryden_scales

NAN = math.nan
HOME = (0.0, 0.0, -10.0)
GUSTY = WindParams(steady_ned_m_s=(3.0, -2.0, 0.0), turbulence_w20_m_s=7.7)


def _figure_eight(t: float) -> Setpoint:
    return Setpoint(
        position_ned_m=(6.0 * math.sin(0.5 * t), 3.0 * math.sin(1.0 * t), -10.0),
        velocity_ned_m_s=(3.0 * math.cos(0.5 * t), 3.0 * math.cos(1.0 * t), 0.0),
        yaw_rad=0.3 * t,
    )


def _run(seed: int) -> object:
    return simulate(_figure_eight, 4.0, wind=GUSTY, seed=seed, hovering=True, initial_position_ned_m=HOME,
                    noise=StateNoise(0.1, 0.05))


def test_same_seed_same_trajectory_bit_for_bit() -> None:
    a, b = _run(7), _run(7)
    assert np.array_equal(a.position_ned_m, b.position_ned_m)
    assert np.array_equal(a.attitude_wxyz, b.attitude_wxyz)
    assert np.array_equal(a.motor_thrust_n, b.motor_thrust_n)
    c = _run(8)
    assert not np.array_equal(a.position_ned_m, c.position_ned_m)  # the seed drives the turbulence


def test_reset_replays_the_same_flight() -> None:
    sim = Simulator(wind=GUSTY, seed=3)
    trace = []
    for _ in range(2):
        sim.reset()
        sim.arm()
        sim.set_setpoint(Setpoint(position_ned_m=(2.0, 1.0, -3.0)))
        sim.run_for(3.0)
        trace.append(sim.state)
    assert trace[0] == trace[1]
    assert trace[0].time_s == 3.0
    sim.reset(initial_position_ned_m=(5.0, 5.0, 0.0))
    assert sim.state.position_ned_m == (5.0, 5.0, 0.0) and sim.state.landed and not sim.state.armed


def test_reading_noisy_state_does_not_change_the_flight() -> None:
    def fly(read_every: int) -> tuple:
        sim = Simulator(initial_position_ned_m=HOME, hovering=True, noise=StateNoise(0.5, 0.2), seed=1)
        sim.set_setpoint(Setpoint(position_ned_m=(3.0, 0.0, -10.0)))
        samples = []
        for k in range(200):
            sim.step(10)
            if k % read_every == 0:
                samples.append(sim.state.position_ned_m)
        v = sim.vehicle
        return (v.pn, v.pe, v.pd), samples

    (end_a, samples_a), (end_b, _) = fly(1), fly(7)
    assert end_a == end_b
    err = np.array(samples_a[100:]) - np.array([end_a] * 100)
    assert np.std(err[:, 1]) == pytest.approx(0.5, rel=0.25)  # the noise is on the report only


def test_simulate_reports_crash_and_divergence() -> None:
    crash = simulate(lambda t: Setpoint(acceleration_ned_m_s2=(0.0, 0.0, 30.0)), 5.0, hovering=True,
                     initial_position_ned_m=HOME)
    assert crash.status is SimStatus.CRASHED and crash.time_s[-1] < 3.0
    assert crash.position_ned_m[:, 2].max() == 0.0
    tiny = VehicleParams(inertia_xx_kg_m2=1e-6, inertia_yy_kg_m2=1e-6, inertia_zz_kg_m2=1e-6)
    lost = simulate(lambda t: Setpoint(position_ned_m=(1.0, 0.0, -10.0)), 2.0, params=tiny, hovering=True,
                    initial_position_ned_m=HOME)
    assert lost.status is SimStatus.DIVERGED
    ok = simulate(lambda t: Setpoint(position_ned_m=HOME), 1.0, hovering=True, initial_position_ned_m=HOME)
    assert ok.status is SimStatus.COMPLETED and len(ok.time_s) == 101 and ok.time_s[-1] == 1.0


def test_dryden_turbulence_has_the_specified_intensity() -> None:
    altitude_m, airspeed_m_s, dt = 30.0, 25.0, 0.01  # correlation time L/V ≈ 6 s for u, v
    wind = Wind(WindParams(steady_ned_m_s=(0.0, 4.0, 0.0), turbulence_w20_m_s=15.4), seed=5)
    samples = np.array([wind.step(dt, altitude_m, airspeed_m_s) for _ in range(60_000)])
    gust = samples - np.array([0.0, 4.0, 0.0])
    _, _, s_uv, s_w = dryden_scales(altitude_m, 15.4)
    assert s_w == pytest.approx(1.54)
    # u is along the mean wind (east here), v across it (south), w down
    assert np.std(gust[:, 1]) == pytest.approx(s_uv, rel=0.15)
    assert np.std(gust[:, 0]) == pytest.approx(s_uv, rel=0.15)
    assert np.std(gust[:, 2]) == pytest.approx(s_w, rel=0.15)
    assert abs(np.mean(gust[:, 2])) < 0.2 * s_w
    again = Wind(WindParams(steady_ned_m_s=(0.0, 4.0, 0.0), turbulence_w20_m_s=15.4), seed=5)
    assert [again.step(dt, altitude_m, airspeed_m_s) for _ in range(100)] == [tuple(s) for s in samples[:100]]


def test_dryden_low_altitude_scales_follow_mil_f_8785c() -> None:
    l_uv, l_w, s_uv, s_w = dryden_scales(100 * 0.3048, 10.0)  # 100 ft
    k = 0.177 + 0.000823 * 100
    assert l_w == pytest.approx(100 * 0.3048)
    assert l_uv == pytest.approx(100 / k**1.2 * 0.3048)
    assert s_uv == pytest.approx(1.0 / k**0.4)
    # below 10 ft the model is clamped
    assert dryden_scales(0.5, 10.0) == dryden_scales(10 * 0.3048, 10.0)


def test_hover_in_turbulence_stays_close() -> None:
    r = simulate(lambda t: Setpoint(position_ned_m=HOME), 5.0, wind=WindParams(turbulence_w20_m_s=7.7), seed=2,
                 hovering=True, initial_position_ned_m=HOME)
    dev = np.linalg.norm(r.position_ned_m - np.array(HOME), axis=1)
    assert r.status is SimStatus.COMPLETED and 0.005 < dev.max() < 1.0
    sim = Simulator(wind=GUSTY, initial_position_ned_m=HOME, hovering=True)
    sim.run_for(1.0)
    assert sim.air_velocity_ned_m_s != GUSTY.steady_ned_m_s  # steady plus a gust
    assert math.dist(sim.air_velocity_ned_m_s, GUSTY.steady_ned_m_s) < 4.0


_vec = st.tuples(*[st.floats(-15.0, 15.0)] * 3)
_setpoints = st.one_of(
    st.builds(lambda p, y: Setpoint(position_ned_m=(p[0], p[1], -abs(p[2])), yaw_rad=y), _vec, st.floats(-4, 4)),
    st.builds(lambda v, r: Setpoint(velocity_ned_m_s=v, yaw_rate_rad_s=r), _vec, st.floats(-3, 3)),
    st.builds(lambda a: Setpoint(acceleration_ned_m_s2=(a[0] / 3, a[1] / 3, a[2] / 3)), _vec),
    st.builds(lambda p, v, a: Setpoint((p[0], p[1], -abs(p[2])), v, a), _vec, _vec, _vec),
    st.builds(lambda p, v: Setpoint((NAN, NAN, -abs(p[2])), (v[0], v[1], NAN)), _vec, _vec),
    st.just(Setpoint()),  # nothing given: rejected, the vehicle stops
)


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(_setpoints, st.floats(0.05, 1.0)), min_size=1, max_size=5), st.booleans(),
       st.sampled_from([None, GUSTY]), st.integers(0, 2**16))
def test_random_setpoint_sequences_never_give_nan_or_go_underground(
    plan: list, start_on_ground: bool, wind: WindParams | None, seed: int
) -> None:
    sim = Simulator(wind=wind, seed=seed, initial_position_ned_m=(0.0, 0.0, 0.0 if start_on_ground else -5.0),
                    hovering=not start_on_ground)
    sim.arm()
    for setpoint, duration in plan:
        sim.set_setpoint(setpoint)
        for _ in range(int(duration * 100)):
            sim.step(10)
            s = sim.state
            assert all(math.isfinite(c) for c in s.position_ned_m + s.velocity_ned_m_s + s.attitude_wxyz)
            assert s.position_ned_m[2] <= 0.0
            assert abs(math.fsum(c * c for c in s.attitude_wxyz) - 1.0) < 1e-9
    assert sim.status in (SimStatus.RUNNING, SimStatus.CRASHED)


def test_px4_parameter_names_map_onto_the_controller() -> None:
    from sitl.core.params import PX4_PARAMETER_FIELDS, ControllerParams, controller_params_from_px4

    cp = controller_params_from_px4({"MPC_XY_P": 1.2, "MC_ROLLRATE_P": 0.2, "MPC_TILTMAX_AIR": 30})
    assert (cp.xy_p, cp.roll_rate_p, cp.tilt_max_deg) == (1.2, 0.2, 30.0)
    assert cp.z_p == ControllerParams().z_p
    assert set(PX4_PARAMETER_FIELDS.values()) <= set(ControllerParams.__dataclass_fields__)
    with pytest.raises(KeyError):
        controller_params_from_px4({"MPC_XY_PP": 1.0})


def test_state_snapshot_is_a_frozen_vehicle_state() -> None:
    import dataclasses

    from sitl.core.types import VehicleState

    sim = Simulator(initial_position_ned_m=HOME, hovering=True, wind=GUSTY, seed=3)
    sim.set_setpoint(Setpoint(position_ned_m=(1.0, 0.0, -10.0)))
    sim.run_for(0.5)
    s = sim.state
    rebuilt = VehicleState(**{f.name: getattr(s, f.name) for f in dataclasses.fields(VehicleState)})
    assert s == rebuilt and hash(s) == hash(rebuilt) and type(s) is VehicleState
    assert s.time_s == 0.5 and s.armed and 0.0 < s.position_ned_m[0] < 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.landed = True  # type: ignore[misc]


def test_the_wind_draws_exactly_what_the_generators_gauss_draws() -> None:
    # Wind._normals replaces five gauss(0, 1) calls per update: the same numbers, bit for bit,
    # whichever way the Box–Muller pairs fall across updates
    wind = Wind(WindParams(turbulence_w20_m_s=3.0), seed=7)
    reference = random.Random(7)
    for _ in range(101):
        assert wind._normals() == tuple(reference.gauss(0.0, 1.0) for _ in range(5))
    wind.reset()
    reference = random.Random(7)
    assert wind._normals() == tuple(reference.gauss(0.0, 1.0) for _ in range(5))

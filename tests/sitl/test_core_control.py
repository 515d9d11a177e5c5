"""The PX4-style cascade: loop step responses, setpoint semantics, limits, wind, saturation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.core.params import ControllerParams
from sitl.core.rotation import quat_to_euler, quat_yaw, tilt_rad
from sitl.core.sim import Setpoint, Simulator, SimStatus, simulate

NAN = math.nan
HOME = (0.0, 0.0, -10.0)


def step_metrics(t: np.ndarray, x: np.ndarray, target: float) -> tuple[float, int, float]:
    """(overshoot as a fraction of the step, sign changes of the error outside a 2 % band,
    time after which the error stays within 5 %)."""
    e = x - target
    e0 = abs(e[0])
    outside = np.abs(e) > 0.02 * e0
    crossings = int(np.sum(np.diff(np.sign(e[outside])) != 0))
    overshoot = max(0.0, float(np.max(-np.sign(e[0]) * e))) / e0
    late = np.where(np.abs(e) > 0.05 * e0)[0]
    settle = float(t[late[-1] + 1]) if len(late) and late[-1] + 1 < len(t) else float(t[-1])
    return overshoot, crossings, settle


def hover_run(setpoint: Setpoint, duration_s: float, **kw) -> object:
    return simulate(lambda t: setpoint, duration_s, hovering=True, initial_position_ned_m=HOME, record_rate_hz=200.0, **kw)


@pytest.mark.parametrize(
    ("setpoint", "axis", "target"),
    [
        (Setpoint(position_ned_m=(2.0, 0.0, -10.0)), 0, 2.0),
        (Setpoint(position_ned_m=(0.0, -2.0, -10.0)), 1, -2.0),
        (Setpoint(position_ned_m=(0.0, 0.0, -12.0)), 2, -12.0),
        (Setpoint(position_ned_m=(0.0, 0.0, -8.0)), 2, -8.0),
    ],
)
def test_position_steps_settle_without_oscillation(setpoint: Setpoint, axis: int, target: float) -> None:
    r = hover_run(setpoint, 8.0)
    overshoot, crossings, settle = step_metrics(r.time_s, r.position_ned_m[:, axis], target)
    assert overshoot < 0.15 and crossings <= 1 and settle < 4.5
    # the tail is the velocity integrator's slow zero (PX4 MPC_XY_VEL_I_ACC / P = 0.22 /s)
    assert abs(r.position_ned_m[-1, axis] - target) < 0.02


@pytest.mark.parametrize(("axis", "target"), [(0, 2.0), (2, -1.0), (2, 1.0)])
def test_velocity_steps_settle_without_oscillation(axis: int, target: float) -> None:
    vel = [0.0, 0.0, 0.0]
    vel[axis] = target
    r = hover_run(Setpoint(velocity_ned_m_s=tuple(vel)), 6.0)
    overshoot, crossings, settle = step_metrics(r.time_s, r.velocity_ned_m_s[:, axis], target)
    assert overshoot < 0.15 and crossings <= 1 and settle < 6.0
    others = [i for i in range(3) if i != axis]
    assert np.abs(r.velocity_ned_m_s[:, others]).max() < 0.15  # coupling while tilting


def test_attitude_loop_step_through_an_acceleration_setpoint() -> None:
    # acceleration control (PX4: position and velocity NaN) tilts the vehicle by atan(a/g)
    r = hover_run(Setpoint(position_ned_m=(NAN, NAN, -10.0), acceleration_ned_m_s2=(2.0, 0.0, NAN)), 1.5)
    pitch = np.array([quat_to_euler(tuple(q))[1] for q in r.attitude_wxyz])
    target = -math.atan(2.0 / 9.80665)
    overshoot, crossings, settle = step_metrics(r.time_s, pitch, target)
    assert overshoot < 0.15 and crossings <= 1 and settle < 0.8
    assert pitch[-1] == pytest.approx(target, abs=2e-3)
    assert r.position_ned_m[-1, 2] == pytest.approx(-10.0, abs=0.05)


def test_yaw_step_and_yaw_rate_step_settle() -> None:
    r = hover_run(Setpoint(position_ned_m=HOME, yaw_rad=1.0), 4.0)
    yaw = np.array([quat_yaw(tuple(q)) for q in r.attitude_wxyz])
    overshoot, crossings, settle = step_metrics(r.time_s, yaw, 1.0)
    assert overshoot < 0.05 and crossings == 0 and settle < 2.5
    # rate loop: yaw-rate setpoint with yaw NaN (PX4: yaw follows, rate fed forward)
    r = hover_run(Setpoint(position_ned_m=HOME, yaw_rate_rad_s=1.0), 2.0)
    overshoot, crossings, settle = step_metrics(r.time_s, r.body_rates_frd_rad_s[:, 2], 1.0)
    assert overshoot < 0.05 and crossings == 0 and settle < 1.0
    assert np.abs(r.position_ned_m[:, :2]).max() < 0.02


def test_yaw_nan_holds_the_current_heading() -> None:
    sim = Simulator(initial_position_ned_m=HOME, initial_yaw_rad=0.7, hovering=True)
    sim.set_setpoint(Setpoint(position_ned_m=(3.0, 3.0, -10.0)))
    sim.run_for(5.0)
    assert quat_yaw(sim.state.attitude_wxyz) == pytest.approx(0.7, abs=0.01)


def test_position_nan_with_velocity_is_velocity_control() -> None:
    # x, y by velocity, z by position: a mixed setpoint as PX4 accepts
    r = hover_run(Setpoint(position_ned_m=(NAN, NAN, -10.0), velocity_ned_m_s=(1.0, -1.0, NAN)), 8.0)
    assert r.velocity_ned_m_s[-1, :2] == pytest.approx((1.0, -1.0), abs=0.04)  # slow PI tail
    assert r.position_ned_m[-1, 2] == pytest.approx(-10.0, abs=0.02)


def test_velocity_feedforward_removes_the_position_loop_lag() -> None:
    # p(t) = 3t north; without feedforward the P loop lags by v / MPC_XY_P ≈ 3.2 m
    lags = []
    for vff in ((3.0, 0.0, 0.0), (NAN, NAN, NAN)):
        r = simulate(
            lambda t: Setpoint(position_ned_m=(3.0 * t, 0.0, -10.0), velocity_ned_m_s=vff),
            8.0, hovering=True, initial_position_ned_m=HOME,
        )
        lags.append(3.0 * r.time_s[-1] - r.position_ned_m[-1, 0])
    with_ff, without_ff = lags
    assert without_ff == pytest.approx(3.0 / ControllerParams().xy_p, rel=0.1)
    assert abs(with_ff) < 0.05 * without_ff


def test_invalid_setpoint_is_rejected_and_the_vehicle_stops() -> None:
    sim = Simulator(initial_position_ned_m=HOME, hovering=True)
    sim.set_setpoint(Setpoint(velocity_ned_m_s=(3.0, 0.0, 0.0)))
    sim.run_for(3.0)
    # x given without y: PX4 rejects it and falls back to "stop and wait"
    assert not sim.set_setpoint(Setpoint(position_ned_m=(5.0, NAN, -10.0)))
    sim.run_for(6.0)
    assert max(abs(c) for c in sim.state.velocity_ned_m_s) < 0.1


def test_speed_and_tilt_limits_are_settable_at_run_time() -> None:
    sim = Simulator(initial_position_ned_m=HOME, hovering=True)
    sim.set_limits(horizontal_speed_m_s=3.0, up_speed_m_s=1.0, tilt_max_deg=15.0)
    sim.set_setpoint(Setpoint(position_ned_m=(40.0, 0.0, -20.0)))
    top_speed = top_climb = top_tilt = 0.0
    for _ in range(400):
        sim.step(20)
        s = sim.state
        top_speed = max(top_speed, math.hypot(*s.velocity_ned_m_s[:2]))
        top_climb = max(top_climb, -s.velocity_ned_m_s[2])
        top_tilt = max(top_tilt, math.degrees(tilt_rad(s.attitude_wxyz)))
    assert 2.9 < top_speed < 3.15
    assert 0.95 < top_climb < 1.05
    assert top_tilt < 16.5


def _speed_history(request_m_s: float, steps: int) -> list[float]:
    """Ground speed every 10 ms after a velocity request along (0.6, 0.8) under a 3 m/s limit."""
    sim = Simulator(initial_position_ned_m=HOME, hovering=True)
    sim.set_limits(horizontal_speed_m_s=3.0, up_speed_m_s=1.0, tilt_max_deg=15.0)
    sim.set_setpoint(Setpoint(velocity_ned_m_s=(0.6 * request_m_s, 0.8 * request_m_s, 0.0)))
    speeds = []
    for _ in range(steps):
        sim.step(10)
        speeds.append(math.hypot(*sim.state.velocity_ned_m_s[:2]))
    return speeds


def test_a_request_above_the_speed_limit_is_flown_as_the_limit() -> None:
    # The drag feedforward follows the limited setpoint: asking 10 m/s under MPC_XY_VEL_MAX 3
    # flies exactly like asking 3 m/s (it once fed forward the drag of 10 m/s: 3.9 m/s peak).
    over, at = _speed_history(10.0, 1500), _speed_history(3.0, 1500)
    assert max(abs(a - b) for a, b in zip(over, at)) < 1e-6
    assert max(over) < 3.0 * 1.05
    assert sum(over[-100:]) / 100 == pytest.approx(3.0, abs=0.03)


def test_a_vertical_request_above_the_climb_limit_is_flown_as_the_limit() -> None:
    climbs = []
    for request in (-5.0, -1.0):
        sim = Simulator(initial_position_ned_m=HOME, hovering=True)
        sim.set_limits(horizontal_speed_m_s=3.0, up_speed_m_s=1.0, tilt_max_deg=15.0)
        sim.set_setpoint(Setpoint(velocity_ned_m_s=(0.0, 0.0, request)))
        sim.run_for(6.0)
        climbs.append(-sim.state.velocity_ned_m_s[2])
    assert climbs[0] == pytest.approx(climbs[1], abs=1e-6)
    assert climbs[0] == pytest.approx(1.0, abs=0.03)


def test_take_off_from_the_ground_to_a_position() -> None:
    sim = Simulator(initial_yaw_rad=0.3)
    sim.arm()
    sim.run_for(1.0)
    assert sim.state.landed  # armed without a climb request: stays on the ground
    sim.set_setpoint(Setpoint(position_ned_m=(0.0, 0.0, -5.0), yaw_rad=0.3))
    climb = 0.0
    for _ in range(60):
        sim.step(100)
        climb = max(climb, -sim.state.velocity_ned_m_s[2])
    s = sim.state
    assert not s.landed and s.position_ned_m[2] == pytest.approx(-5.0, abs=0.05)
    assert climb <= ControllerParams().up_speed_max_m_s + 0.1  # MPC_Z_VEL_MAX_UP


def test_wind_step_is_rejected() -> None:
    sim = Simulator(initial_position_ned_m=HOME, hovering=True)
    sim.run_for(0.5)
    sim.set_wind((5.0, 0.0, 0.0))
    dev = []
    for _ in range(1000):
        sim.step(10)
        dev.append(math.dist(sim.state.position_ned_m, HOME))
    dev_m = np.array(dev)
    assert 0.1 < dev_m.max() < 0.6  # pushed, but not far
    assert dev_m[500:].max() < 0.5 * dev_m.max()  # halved within 5 s (PX4's soft MPC_XY_VEL_I_ACC)
    assert dev_m[-1] < 0.12
    # air moving north pushes the vehicle north; it holds by tilting its thrust south (nose up)
    _, pitch, _ = quat_to_euler(sim.state.attitude_wxyz)
    assert pitch > 0.02


def test_too_aggressive_setpoint_saturates_without_flipping() -> None:
    r = simulate(
        lambda t: Setpoint(position_ned_m=(200.0 * (-1) ** int(t), -100.0, -60.0), acceleration_ned_m_s2=(40.0, 0.0, -30.0)),
        6.0, hovering=True, initial_position_ned_m=HOME, record_rate_hz=500.0,
    )
    assert r.status is SimStatus.COMPLETED
    tilt = np.degrees([tilt_rad(tuple(q)) for q in r.attitude_wxyz])
    assert tilt.max() < 60.0  # tilt limit 45° plus transients, never inverted
    assert np.abs(r.body_rates_frd_rad_s).max() < math.radians(300.0)
    assert np.isfinite(r.position_ned_m).all()


def test_roll_rate_loop_step_settles() -> None:
    # the innermost loop alone: rate PID + mixer on the airframe, collective at hover
    from sitl.core.attitude_control import Mixer, RateControl
    from sitl.core.dynamics import Vehicle
    from sitl.core.params import VehicleParams

    vp, cp = VehicleParams(), ControllerParams()
    veh = Vehicle(vp, 0.001)
    veh.reset((0.0, 0.0, -50.0), 0.0)
    veh.set_rotor_thrust((vp.mass_kg * vp.gravity_m_s2 / 4,) * 4)
    rate, mixer = RateControl(cp, 1.0 / cp.rate_rate_hz), Mixer(vp)
    t, wx = [], []
    for k in range(250):  # 0.5 s at the 500 Hz rate loop
        torque = rate.update((veh.wx, veh.wy, veh.wz), (1.0, 0.0, 0.0), False)
        veh.advance(2, mixer.mix(vp.hover_thrust_fraction, *torque))
        t.append(0.002 * (k + 1))
        wx.append(veh.wx)
    overshoot, crossings, settle = step_metrics(np.array(t), np.array(wx), 1.0)
    assert overshoot < 0.1 and crossings <= 1 and settle < 0.35
    assert wx[-1] == pytest.approx(1.0, abs=0.05)

"""Physics of the quadrotor core: thrust, gravity, torques, motor lag, attitude, ground."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.core.attitude_control import Mixer
from sitl.core.dynamics import Vehicle
from sitl.core.params import VehicleParams
from sitl.core.rotation import quat_from_euler, quat_rotate, quat_to_euler, quat_yaw
from sitl.core.sim import Setpoint, Simulator, SimStatus, simulate

P = VehicleParams()
WEIGHT_N = P.mass_kg * P.gravity_m_s2


def test_default_airframe_is_a_1_5_kg_quadrotor_with_margin() -> None:
    assert P.mass_kg == pytest.approx(1.5)
    # thrust-to-weight of the Iris: 4 × 7.07 N against 14.7 N
    assert 4 * P.rotor_thrust_max_n / WEIGHT_N == pytest.approx(1.92, abs=0.01)
    assert 0.4 < P.hover_thrust_fraction < 0.6


def test_hover_thrust_equals_weight() -> None:
    sim = Simulator(initial_position_ned_m=(0.0, 0.0, -10.0), hovering=True)
    sim.run_for(1.0)
    thrusts = []
    for _ in range(100):
        sim.step(10)
        thrusts.append(sum(sim.state.motor_thrust_n))
    assert np.mean(thrusts) == pytest.approx(WEIGHT_N, rel=1e-3)
    pos = sim.state.position_ned_m
    assert math.dist(pos, (0.0, 0.0, -10.0)) < 0.01
    assert sim.hover_thrust * 4 * P.rotor_thrust_max_n == pytest.approx(WEIGHT_N)


def test_free_fall_without_drag_matches_gravity() -> None:
    params = VehicleParams(drag_linear_n_per_m_s=0.0, drag_quadratic_n_per_m2_s2=0.0)
    sim = Simulator(params, initial_position_ned_m=(0.0, 0.0, -100.0))
    sim.run_for(2.0)
    s = sim.state
    g = P.gravity_m_s2
    assert s.velocity_ned_m_s[2] == pytest.approx(g * 2.0, rel=1e-9)
    # semi-implicit Euler overshoots ½gt² by ½g·t·dt
    assert s.position_ned_m[2] == pytest.approx(-100.0 + 0.5 * g * 4.0, abs=g * 2.0 * 1e-3)
    assert s.acceleration_ned_m_s2[2] == pytest.approx(g, rel=1e-9)
    assert s.velocity_ned_m_s[:2] == (0.0, 0.0)


def test_drag_gives_terminal_velocity() -> None:
    sim = Simulator(initial_position_ned_m=(0.0, 0.0, -5000.0))
    sim.run_for(40.0)
    kl, kq = P.drag_linear_n_per_m_s, P.drag_quadratic_n_per_m2_s2
    # m g = kl v + kq v²
    v_term = (-kl + math.sqrt(kl * kl + 4 * kq * WEIGHT_N)) / (2 * kq)
    assert sim.state.velocity_ned_m_s[2] == pytest.approx(v_term, rel=1e-3)


def _airborne_vehicle() -> Vehicle:
    veh = Vehicle(P, 0.001)
    veh.reset((0.0, 0.0, -50.0), 0.0)
    return veh


def test_motor_lag_is_first_order_with_exact_discretisation() -> None:
    veh = _airborne_vehicle()
    cmd = (4.0, 4.0, 4.0, 4.0)
    veh.advance(10, cmd)  # 10 ms spin-up
    assert veh.thrust_n[0] == pytest.approx(4.0 * (1.0 - math.exp(-0.010 / P.motor_time_constant_up_s)), rel=1e-12)
    # spinning down is slower
    veh.advance(2000, cmd)
    veh.advance(25, (0.0,) * 4)
    assert veh.thrust_n[0] == pytest.approx(4.0 * math.exp(-0.025 / P.motor_time_constant_down_s), rel=1e-9)
    # saturation: full rotor speed (k·ω²) caps thrust, and a rotor cannot pull downwards
    veh.advance(1000, (100.0, -5.0, 100.0, -5.0))
    assert veh.thrust_n[0] == pytest.approx(5.84e-6 * 1100.0**2) and veh.thrust_n[1] == pytest.approx(0.0, abs=1e-12)


def test_yaw_torque_step_spins_the_right_way() -> None:
    # PX4 quad X: rotors 1, 2 spin CCW, so a positive yaw torque speeds them up and yaws the
    # body clockwise seen from above (+yaw about FRD down)
    mixer = Mixer(P)
    cmd = mixer.mix(P.hover_thrust_fraction, 0.0, 0.0, 0.2)
    assert cmd[0] > cmd[2] and cmd[1] > cmd[3] and sum(cmd) == pytest.approx(WEIGHT_N)
    veh = _airborne_vehicle()
    veh.set_rotor_thrust(cmd)
    veh.advance(200, cmd)
    assert veh.wz > 0.0
    torque = -P.rotor_torque_per_thrust_m * (-cmd[0] - cmd[1] + cmd[2] + cmd[3])
    assert veh.wz == pytest.approx(torque / P.inertia_zz_kg_m2 * 0.2, rel=0.05)  # damping is small
    assert abs(veh.wx) < 1e-9 and abs(veh.wy) < 1e-9
    assert quat_yaw((veh.qw, veh.qx, veh.qy, veh.qz)) > 0.0
    assert abs(veh.vd) < 1e-9  # collective unchanged: still hovering


def test_roll_and_pitch_torques_follow_rotor_geometry() -> None:
    hover = WEIGHT_N / 4.0
    veh = _airborne_vehicle()
    # left rotors (2 rear-left, 3 front-left) up: roll right (+x in FRD)
    cmd = (hover, hover + 0.2, hover + 0.2, hover)
    veh.set_rotor_thrust(cmd)
    veh.advance(50, cmd)
    assert veh.wx > 0.0 and abs(veh.wy) < 0.02 * veh.wx
    veh = _airborne_vehicle()
    # front rotors (1, 3) up: pitch nose up (+y)
    cmd = (hover + 0.2, hover, hover + 0.2, hover)
    veh.set_rotor_thrust(cmd)
    veh.advance(50, cmd)
    assert veh.wy > 0.0 and abs(veh.wx) < 0.02 * veh.wy


def test_attitude_stays_normalised_in_aggressive_flight() -> None:
    def setpoint(t: float) -> Setpoint:
        k = int(t)  # a new corner of a zig-zag every second, with yaw spinning
        return Setpoint(position_ned_m=(8.0 * (k % 2), 8.0 * ((k // 2) % 2), -10.0 - 3.0 * (k % 3)), yaw_rate_rad_s=2.0)

    r = simulate(setpoint, 8.0, hovering=True, initial_position_ned_m=(0.0, 0.0, -10.0), rate_hz=1000.0)
    assert r.status is SimStatus.COMPLETED
    norms = np.linalg.norm(r.attitude_wxyz, axis=1)
    assert np.max(np.abs(norms - 1.0)) < 1e-12
    assert np.max(np.abs(r.body_rates_frd_rad_s)) > 1.0  # it really manoeuvred


def test_ground_holds_a_disarmed_vehicle() -> None:
    sim = Simulator()
    sim.run_for(2.0)
    s = sim.state
    assert s.landed and s.position_ned_m == (0.0, 0.0, 0.0) and s.velocity_ned_m_s == (0.0, 0.0, 0.0)


def test_drop_lands_without_sinking_or_bouncing() -> None:
    sim = Simulator(initial_position_ned_m=(0.0, 0.0, -0.25))
    depth = []
    for _ in range(100):
        sim.step(10)
        depth.append(sim.state.position_ned_m[2])
    assert max(depth) == 0.0  # never below the ground
    touch = depth.index(0.0)
    assert all(d == 0.0 for d in depth[touch:])  # no bounce
    assert sim.state.landed and sim.status is SimStatus.RUNNING


def test_hard_impact_is_a_crash() -> None:
    sim = Simulator(initial_position_ned_m=(0.0, 0.0, -5.0))
    sim.run_for(2.0)
    assert sim.status is SimStatus.CRASHED
    assert sim.state.position_ned_m[2] == 0.0 and not sim.state.armed


def test_descending_into_the_ground_lands_and_idles() -> None:
    sim = Simulator(initial_position_ned_m=(0.0, 0.0, -2.0), hovering=True)
    sim.set_setpoint(Setpoint(position_ned_m=(0.0, 0.0, 1.0)))  # a target below ground
    lowest = -2.0
    for _ in range(500):
        sim.step(10)
        lowest = max(lowest, sim.state.position_ned_m[2])
    s = sim.state
    assert lowest == 0.0 and s.landed and sim.status is SimStatus.RUNNING
    assert s.motor_thrust_n == pytest.approx((0.0,) * 4, abs=1e-6)  # PX4: idle once landed


def test_rotation_helpers_agree() -> None:
    q = quat_from_euler(0.3, -0.2, 2.5)
    assert quat_to_euler(q) == pytest.approx((0.3, -0.2, 2.5))
    # nose (body x) of a vehicle yawed 90° points east
    qy = quat_from_euler(0.0, 0.0, math.pi / 2)
    assert quat_rotate(qy, (1.0, 0.0, 0.0)) == pytest.approx((0.0, 1.0, 0.0))

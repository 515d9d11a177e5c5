"""Closed-loop tracking of smooth references with position + velocity + acceleration feedforward."""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import pytest
from scipy.interpolate import PPoly

from sitl.core.params import ControllerParams
from sitl.core.sim import Setpoint, SimResult, SimStatus, Simulator, simulate
from sitl.core.wind import WindParams

NAN = math.nan
Reference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


def _smoothstep(x: float) -> tuple[float, float, float]:
    """Quintic 0→1 with zero velocity and acceleration at both ends: (s, s', s'')."""
    x = min(max(x, 0.0), 1.0)
    return (
        10 * x**3 - 15 * x**4 + 6 * x**5,
        30 * x**2 - 60 * x**3 + 30 * x**4,
        60 * x - 180 * x**2 + 120 * x**3,
    )


def circle_reference(radius_m: float, speed_m_s: float, ramp_s: float, hold_s: float) -> tuple[Reference, float]:
    """Circle at 10 m altitude whose angle follows a quintic speed-up, a cruise, a slow-down."""
    omega = speed_m_s / radius_m

    def angle(t: float) -> tuple[float, float, float]:
        # θ' = ω·s((t)/ramp) up, ω cruising, ω·(1 - s(...)) down; θ in closed form
        if t < ramp_s:
            x = t / ramp_s
            integral = ramp_s * (2.5 * x**4 - 3 * x**5 + x**6)
            s, ds, _ = _smoothstep(x)
            return omega * integral, omega * s, omega * ds / ramp_s
        th_up = omega * ramp_s * 0.5
        if t < ramp_s + hold_s:
            return th_up + omega * (t - ramp_s), omega, 0.0
        x = min((t - ramp_s - hold_s) / ramp_s, 1.0)
        integral = ramp_s * (x - (2.5 * x**4 - 3 * x**5 + x**6))
        s, ds, _ = _smoothstep(x)
        return th_up + omega * hold_s + omega * integral, omega * (1 - s), -omega * ds / ramp_s

    def ref(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        th, thd, thdd = angle(t)
        c, s = math.cos(th), math.sin(th)
        p = np.array([radius_m * s, radius_m * (1 - c), -10.0])
        v = np.array([radius_m * c * thd, radius_m * s * thd, 0.0])
        a = np.array([
            -radius_m * s * thd**2 + radius_m * c * thdd,
            radius_m * c * thd**2 + radius_m * s * thdd,
            0.0,
        ])
        return p, v, a

    return ref, 2 * ramp_s + hold_s


def _quintic(p0, v0, a0, p1, v1, a1, T):  # (3,) each → coefficients (6, 3), highest power first
    A = np.array([
        [0, 0, 0, 0, 0, 1], [0, 0, 0, 0, 1, 0], [0, 0, 0, 2, 0, 0],
        [T**5, T**4, T**3, T**2, T, 1], [5 * T**4, 4 * T**3, 3 * T**2, 2 * T, 1, 0],
        [20 * T**3, 12 * T**2, 6 * T, 2, 0, 0],
    ])
    return np.linalg.solve(A, np.vstack([p0, v0, a0, p1, v1, a1]))


def random_quintic_reference(seed: int, n_knots: int = 6) -> tuple[Reference, float, float]:
    """Piecewise quintic through random knots (C2), at rest at both ends; peak speed ≤ 8 m/s."""
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.uniform(-25, 25, size=(n_knots, 3)) * [1, 1, 0.15], axis=0)
    pts[:, 2] += -15.0 - pts[:, 2].max()  # everything at least 15 m up
    vel = rng.uniform(-5, 5, size=(n_knots, 3)) * [1, 1, 0.2]
    acc = rng.uniform(-1.5, 1.5, size=(n_knots, 3)) * [1, 1, 0.2]
    vel[[0, -1]] = 0.0
    acc[[0, -1]] = 0.0
    durations = np.linalg.norm(np.diff(pts, axis=0), axis=1) / 5.0 + 1.0
    for _ in range(50):
        coefs = [_quintic(pts[k], vel[k], acc[k], pts[k + 1], vel[k + 1], acc[k + 1], durations[k]) for k in range(n_knots - 1)]
        peak = []
        for k, c in enumerate(coefs):
            t = np.linspace(0, durations[k], 200)
            dc = np.array([5, 4, 3, 2, 1])[:, None] * c[:5]
            v = np.stack([np.polyval(dc[:, i], t) for i in range(3)], axis=1)
            ddc = np.array([4, 3, 2, 1])[:, None] * dc[:4]
            a = np.stack([np.polyval(ddc[:, i], t) for i in range(3)], axis=1)
            peak.append((np.linalg.norm(v, axis=1).max(), np.linalg.norm(a, axis=1).max()))
        bad = [k for k, (vm, am) in enumerate(peak) if vm > 8.0 or am > 5.0]
        if not bad:
            break
        durations[bad] *= 1.15
    breaks = np.concatenate([[0.0], np.cumsum(durations)])
    max_speed = max(vm for vm, _ in peak)
    pp = PPoly(np.stack(coefs, axis=1), breaks, extrapolate=False)  # (6, K, 3), highest power first
    dpp, ddpp = pp.derivative(1), pp.derivative(2)
    end = float(breaks[-1])

    def ref(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tc = min(max(t, 0.0), end)
        return pp(tc), dpp(tc), ddpp(tc)

    return ref, end, float(max_speed)


def fly(ref: Reference, duration_s: float, face_along_path: bool = False) -> tuple[SimResult, np.ndarray]:
    """Fly the reference; optionally with the nose along the velocity (yaw and yaw rate given)."""

    def heading(t: float) -> tuple[float, float]:
        _, v, a = ref(min(max(t, 0.05), duration_s - 0.05))  # defined while moving
        return math.atan2(v[1], v[0]), (v[0] * a[1] - v[1] * a[0]) / max(v[0] ** 2 + v[1] ** 2, 1e-6)

    def setpoint(t: float) -> Setpoint:
        p, v, a = ref(t)
        yaw, yaw_rate = heading(t) if face_along_path else (NAN, NAN)
        return Setpoint(tuple(p), tuple(v), tuple(a), yaw, yaw_rate)

    p0 = tuple(ref(0.0)[0])
    yaw0 = heading(0.0)[0] if face_along_path else 0.0
    result = simulate(setpoint, duration_s, hovering=True, initial_position_ned_m=p0, initial_yaw_rad=yaw0)
    reference = np.array([ref(t)[0] for t in result.time_s])
    return result, np.linalg.norm(result.position_ned_m - reference, axis=1)


@pytest.mark.parametrize("face_along_path", [False, True])
def test_circle_at_8_m_s_is_tracked_within_5_cm_rms(face_along_path: bool) -> None:
    ref, duration = circle_reference(radius_m=20.0, speed_m_s=8.0, ramp_s=4.0, hold_s=8.0)
    result, err = fly(ref, duration + 1.0, face_along_path)
    assert result.status is SimStatus.COMPLETED
    speed = np.linalg.norm(result.velocity_ned_m_s, axis=1)
    assert speed.max() > 7.9  # the vehicle really flew at 8 m/s
    assert math.sqrt(np.mean(err**2)) <= 0.05
    assert err.max() <= 0.2


def test_random_quintic_is_tracked_within_5_cm_rms() -> None:
    for seed in (2, 8):
        ref, duration, max_speed = random_quintic_reference(seed)
        assert 6.0 < max_speed <= 8.0
        result, err = fly(ref, duration + 1.0)
        assert result.status is SimStatus.COMPLETED
        assert math.sqrt(np.mean(err**2)) <= 0.05, seed
        assert err.max() <= 0.2, seed


def test_repeating_each_setpoint_every_control_cycle_tracks_as_well() -> None:
    # an autopilot re-applies the latest offboard setpoint every cycle: only changes count
    ref, duration = circle_reference(radius_m=20.0, speed_m_s=8.0, ramp_s=3.0, hold_s=3.0)
    sim = Simulator(initial_position_ned_m=tuple(ref(0.0)[0]), hovering=True)
    err = []
    for k in range(int(duration * 500)):
        p, v, a = ref(math.floor(k / 5) / 100.0)  # the stream changes at 100 Hz
        sim.set_setpoint(Setpoint(tuple(p), tuple(v), tuple(a)))
        sim.step(2)
        if k % 5 == 4:
            err.append(math.dist(sim.state.position_ned_m, ref(sim.time_s)[0]))
    assert math.sqrt(np.mean(np.square(err))) <= 0.05
    assert max(err) <= 0.2


@pytest.mark.parametrize("physics_hz, rate_loop_hz, attitude_loop_hz",
                         [(500.0, 500.0, 250.0), (200.0, 200.0, 200.0)])
def test_cheaper_loops_fly_the_same_flight_as_1_khz(physics_hz: float, rate_loop_hz: float,
                                                    attitude_loop_hz: float) -> None:
    # PX4's Gazebo worlds and jMAVSim step their physics at 250 Hz. One physics step per
    # rate-loop cycle at 500 Hz, or everything but the 100 Hz position loop at 200 Hz (a
    # campaign's, campaign.run.CAMPAIGN_LOOP_RATES), is a cheaper faithful choice: the
    # flight, in gusts, stays within millimetres of the 1 kHz one under PX4's 500 Hz rate loop
    ref, duration, _ = random_quintic_reference(8)
    gusty = WindParams(steady_ned_m_s=(5.0, 0.0, 0.0), turbulence_w20_m_s=3.0)

    def setpoint(t: float) -> Setpoint:
        p, v, a = ref(t)
        return Setpoint(tuple(p), tuple(v), tuple(a))

    def fly(rate_hz: float, controller: ControllerParams | None = None) -> SimResult:
        return simulate(setpoint, round(duration + 1.0, 1), rate_hz=rate_hz, wind=gusty, seed=5,
                        hovering=True, initial_position_ned_m=tuple(ref(0.0)[0]),
                        setpoint_rate_hz=50.0, controller=controller)

    fine = fly(1000.0)
    coarse = fly(physics_hz, ControllerParams(rate_rate_hz=rate_loop_hz,
                                              attitude_rate_hz=attitude_loop_hz))
    assert np.allclose(fine.time_s, coarse.time_s, rtol=0.0, atol=1e-9)  # the same samples
    reference = np.array([ref(t)[0] for t in fine.time_s])
    rms = [math.sqrt(np.mean(np.sum((r.position_ned_m - reference) ** 2, axis=1)))
           for r in (fine, coarse)]
    assert 0.05 < rms[0] < 0.3  # 5 m/s wind and gusts are felt
    assert abs(rms[1] - rms[0]) < 0.002
    assert np.max(np.linalg.norm(coarse.position_ned_m - fine.position_ned_m, axis=1)) < 0.01

"""Closed-loop speed of the simulator core (physics + PX4-style cascade) at 1 kHz, one vehicle.

Prints steps per second and the real-time factor beside baselines measured in the same run:
the same loop written with small numpy arrays. RotorPy is not run (its package is not in the
package index here); the figure printed for it is the one measured for RotorPy 3.0.0 at 1 kHz.

    python bench/bench_sitl_core.py [--seconds 20] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from sitl.core.params import GRAVITY_M_S2, ControllerParams, VehicleParams
from sitl.core.sim import Setpoint, Simulator


def circle_setpoint(t: float) -> Setpoint:
    w, r = 0.4, 10.0
    return Setpoint(
        position_ned_m=(r * math.sin(w * t), r * (1 - math.cos(w * t)), -10.0),
        velocity_ned_m_s=(r * w * math.cos(w * t), r * w * math.sin(w * t), 0.0),
        acceleration_ned_m_s2=(-r * w * w * math.sin(w * t), r * w * w * math.cos(w * t), 0.0),
    )


def run_plain(seconds: float) -> float:
    """Wall time of `seconds` of simulated closed-loop flight with setpoints at 100 Hz."""
    sim = Simulator(initial_position_ned_m=(0.0, 0.0, -10.0), hovering=True)
    t0 = time.perf_counter()
    for k in range(int(seconds * 100)):
        sim.set_setpoint(circle_setpoint(k * 0.01))
        sim.step(10)
    return time.perf_counter() - t0


class NumpyQuad:
    """The same vehicle and cascade with (3,) / (4,) numpy arrays: the baseline."""

    def __init__(self) -> None:
        p, c = VehicleParams(), ControllerParams()
        self.p, self.c = p, c
        self.dt = 0.001
        self.J = np.array([p.inertia_xx_kg_m2, p.inertia_yy_kg_m2, p.inertia_zz_kg_m2])
        spin = np.array([1.0 if s else -1.0 for s in p.rotor_spin_cw])
        self.B = np.vstack([np.ones(4), -np.array(p.rotor_y_m), np.array(p.rotor_x_m), -p.rotor_torque_per_thrust_m * spin])
        h = p.rotor_thrust_max_n / math.sqrt(2.0)
        scale = np.array([4 * p.rotor_thrust_max_n, h * sum(map(abs, p.rotor_y_m)), h * sum(map(abs, p.rotor_x_m)), h * p.rotor_torque_per_thrust_m * 4])
        self.A = np.linalg.inv(self.B) * scale
        self.alpha = 1 - math.exp(-self.dt / p.motor_time_constant_up_s)
        self.hover = p.hover_thrust_fraction
        self.pos = np.array([0.0, 0.0, -10.0])
        self.vel = np.zeros(3)
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.w = np.zeros(3)
        self.T = np.full(4, p.mass_kg * GRAVITY_M_S2 / 4)
        self.cmd = self.T.copy()
        self.vint = np.zeros(3)
        self.rint = np.zeros(3)
        self.qd = self.q.copy()
        self.coll = self.hover
        self.rate_sp = np.zeros(3)
        self.kp_pos = np.array([c.xy_p, c.xy_p, c.z_p])
        self.kp_vel = np.array([c.xy_vel_p, c.xy_vel_p, c.z_vel_p])
        self.ki_vel = np.array([c.xy_vel_i, c.xy_vel_i, c.z_vel_i])
        self.k_att = np.array([c.roll_p, c.pitch_p, c.yaw_p])
        self.kp_rate = np.array([c.roll_rate_p, c.pitch_rate_p, c.yaw_rate_p])
        self.ki_rate = np.array([c.roll_rate_i, c.pitch_rate_i, c.yaw_rate_i])

    @staticmethod
    def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        w1, v1, w2, v2 = a[0], a[1:], b[0], b[1:]
        return np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])

    def rot(self) -> np.ndarray:
        w, x, y, z = self.q
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ])

    def position_loop(self, sp: Setpoint, dt: float) -> None:
        vsp = np.array(sp.velocity_ned_m_s) + self.kp_pos * (np.array(sp.position_ned_m) - self.pos)
        ev = vsp - self.vel
        acc = np.array(sp.acceleration_ned_m_s2) + self.kp_vel * ev + self.vint
        self.vint += self.ki_vel * ev * dt
        bz = np.array([-acc[0], -acc[1], GRAVITY_M_S2 - acc[2]])
        bz /= np.linalg.norm(bz)
        self.coll = (self.hover - acc[2] * self.hover / GRAVITY_M_S2) / bz[2]
        yc = np.array([0.0, 1.0, 0.0])
        bx = np.cross(yc, bz)
        bx /= np.linalg.norm(bx)
        by = np.cross(bz, bx)
        R = np.column_stack([bx, by, bz])
        tr = np.trace(R)
        s = math.sqrt(tr + 1.0) * 2
        self.qd = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])

    def attitude_loop(self) -> None:
        qe = self.qmul(self.q * np.array([1, -1, -1, -1]), self.qd)
        self.rate_sp = 2.0 * np.sign(qe[0]) * qe[1:] * self.k_att

    def rate_loop(self, dt: float) -> None:
        err = self.rate_sp - self.w
        torque = self.kp_rate * err + self.rint
        self.rint = np.clip(self.rint + self.ki_rate * err * dt, -0.3, 0.3)
        self.cmd = np.clip(self.A @ np.concatenate([[self.coll], torque]), 0.0, self.p.rotor_thrust_max_n)

    def physics(self) -> None:
        p, dt = self.p, self.dt
        self.T += (self.cmd - self.T) * self.alpha
        f = self.B @ self.T
        R = self.rot()
        acc = R @ np.array([0.0, 0.0, -f[0]]) / p.mass_kg + np.array([0.0, 0.0, GRAVITY_M_S2])
        acc -= (p.drag_linear_n_per_m_s + p.drag_quadratic_n_per_m2_s2 * np.linalg.norm(self.vel)) * self.vel / p.mass_kg
        dw = (f[1:] - np.cross(self.w, self.J * self.w) - p.rotational_damping_n_m_per_rad_s * self.w) / self.J
        self.vel += acc * dt
        self.w += dw * dt
        self.pos += self.vel * dt
        self.q += 0.5 * self.qmul(self.q, np.concatenate([[0.0], self.w])) * dt
        self.q /= np.linalg.norm(self.q)


def run_numpy(seconds: float) -> float:
    quad = NumpyQuad()
    t0 = time.perf_counter()
    for k in range(int(seconds * 1000)):
        if k % 10 == 0:
            quad.position_loop(circle_setpoint(k * 0.001), 0.01)
        if k % 4 == 0:
            quad.attitude_loop()
        if k % 2 == 0:
            quad.rate_loop(0.002)
        quad.physics()
    assert np.all(np.isfinite(quad.pos)) and abs(quad.pos[2] + 10.0) < 2.0, "numpy baseline went astray"
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per run (plain floats)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    plain = statistics.median(run_plain(args.seconds) for _ in range(args.repeats))
    base_s = max(2.0, args.seconds / 10)
    numpy_wall = statistics.median(run_numpy(base_s) for _ in range(args.repeats))
    print("closed loop, 1 kHz physics, PX4 cascade (rate 500 Hz, attitude 250 Hz, position 100 Hz), one vehicle")
    print(f"{'implementation':<28}{'steps/s':>12}{'x real time':>14}")
    rows = [("plain floats (sitl.core)", args.seconds, plain), ("small numpy arrays", base_s, numpy_wall)]
    for name, sim_s, wall in rows:
        print(f"{name:<28}{sim_s * 1000 / wall:>12,.0f}{sim_s / wall:>14.1f}")
    print(f"{'RotorPy (published, not run)':<28}{'':>12}{0.23:>14.2f}")
    print(f"speed-up over numpy: {(args.seconds / plain) / (base_s / numpy_wall):.1f}x")


if __name__ == "__main__":
    main()

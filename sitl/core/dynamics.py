"""Rigid-body 6-DOF quadrotor: NED translation, FRD rotation, lagged rotors, ground contact.

Integration is semi-implicit Euler at a fixed step: rotor thrust first (exact discretisation
of the first-order lag with the command held over the step), then velocity and body rates
from the forces at the current attitude and velocity, then position and attitude from the
new velocities (the quaternion renormalised every step). Ground contact: the plane
pd = ground_down_m stops the vehicle (no sinking, no bounce), levels it at its heading and
holds it while the net force presses it down; touching down faster than crash_speed_m_s or
tilted beyond crash_tilt_deg is a crash. The hot loop is plain floats held in locals; numpy would be ~20× slower for
vectors of three.
"""

from __future__ import annotations

import math
from typing import Callable

from sitl.core.params import VehicleParams

# the rate loop run inside the integration: state in, rotor thrust commands (N) out
RateTick = Callable[
    [float, float, float, float, float, float, float, float, float, float, float, float, float, bool],
    tuple[float, float, float, float],
]


class Vehicle:
    """State and physics of one quadrotor.

    State (public attributes, SI units): position ``pn, pe, pd`` (m, NED), velocity
    ``vn, ve, vd`` (m/s, NED), attitude ``qw, qx, qy, qz`` (body FRD → NED), body rates
    ``wx, wy, wz`` (rad/s, FRD), rotor thrusts ``thrust_n`` (4 N), last kinematic
    acceleration ``an, ae, ad`` (m/s², NED), ``landed`` (resting on the ground), ``crashed``.
    The ground is the plane ``pd = ground_down_m``.
    """

    def __init__(self, params: VehicleParams, dt_s: float, ground_down_m: float = 0.0) -> None:
        self.params = params
        self.dt_s = dt_s
        self.ground_down_m = ground_down_m
        p = params
        self._alpha_up = 1.0 - math.exp(-dt_s / p.motor_time_constant_up_s)
        self._alpha_dn = 1.0 - math.exp(-dt_s / p.motor_time_constant_down_s)
        self._spin = tuple(1.0 if cw else -1.0 for cw in p.rotor_spin_cw)
        self._thrust_max_n = p.rotor_thrust_max_n
        # everything the hot loop reads, unpacked once per call
        self._constants = (
            dt_s, 1.0 / p.mass_kg, p.gravity_m_s2,
            p.inertia_xx_kg_m2, p.inertia_yy_kg_m2, p.inertia_zz_kg_m2,
            p.rotational_damping_n_m_per_rad_s, p.drag_linear_n_per_m_s, p.drag_quadratic_n_per_m2_s2,
            p.rotor_torque_per_thrust_m, *p.rotor_x_m, *p.rotor_y_m, *self._spin,
            self._alpha_up, self._alpha_dn,
        )
        self.reset((0.0, 0.0, ground_down_m), 0.0)

    def reset(self, position_ned_m: tuple[float, float, float], yaw_rad: float) -> None:
        """Put the vehicle at rest at a position and heading; on the ground if at or below it."""
        self.pn, self.pe, self.pd = (float(c) for c in position_ned_m)
        if self.pd >= self.ground_down_m:
            self.pd = self.ground_down_m
        self.vn = self.ve = self.vd = 0.0
        self.an = self.ae = self.ad = 0.0
        self.qw, self.qx, self.qy, self.qz = math.cos(0.5 * yaw_rad), 0.0, 0.0, math.sin(0.5 * yaw_rad)
        self.wx = self.wy = self.wz = 0.0
        self.thrust_n = [0.0, 0.0, 0.0, 0.0]
        self.landed = self.pd >= self.ground_down_m
        self.crashed = False

    def set_rotor_thrust(self, thrust_n: tuple[float, float, float, float]) -> None:
        """Set rotor thrusts directly (e.g. to start in a hover without spin-up)."""
        self.thrust_n = [float(t) for t in thrust_n]

    def advance(
        self,
        n: int,
        command_n: tuple[float, float, float, float],
        wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0),
        rate_tick: RateTick | None = None,
        rate_div: int = 1,
        phase: int = 0,
    ) -> tuple[int, int]:
        """Integrate up to n steps with the air velocity held; returns (steps done, phase).

        Without ``rate_tick`` the rotor thrust commands (N) are held for all n steps. With it,
        the flight controller's rate loop runs inside the integration: ``rate_tick`` is
        called before every step whose ``phase`` (steps since the last rate-loop cycle,
        counted modulo ``rate_div``) is 0, with the state then (pn, pe, pd, vn, ve, vd, qw,
        qx, qy, qz, wx, wy, wz, landed), and returns the commands held until its next call
        (``command_n`` is held until the first). The state lives in locals for the whole
        call, so a closed loop costs one Python call per rate-loop cycle. After a crash the
        integration stops at the next rate-loop cycle.
        """
        p = self.params
        (dt, inv_m, g, ixx, iyy, izz, kdw, kl, kq, km, x0, x1, x2, x3, y0, y1, y2, y3,
         s0, s1, s2, s3, a_up, a_dn) = self._constants
        t_max = self._thrust_max_n
        wn, we, wd = wind_ned_m_s
        ground = self.ground_down_m
        pn, pe, pd = self.pn, self.pe, self.pd
        vn, ve, vd = self.vn, self.ve, self.vd
        qw, qx, qy, qz = self.qw, self.qx, self.qy, self.qz
        wx, wy, wz = self.wx, self.wy, self.wz
        t0, t1, t2, t3 = self.thrust_n
        an, ae, ad = self.an, self.ae, self.ad
        landed = self.landed
        crashed = self.crashed
        h = 0.5 * dt
        gyro_x, gyro_y, gyro_z = izz - iyy, ixx - izz, iyy - ixx  # gyroscopic coupling
        crash_speed, crash_tilt_cos = p.crash_speed_m_s, math.cos(math.radians(p.crash_tilt_deg))
        command = command_n
        remaining = n
        while remaining > 0:
            if rate_tick is None:
                k = remaining
            else:
                if phase == 0:
                    if crashed:
                        break
                    command = rate_tick(pn, pe, pd, vn, ve, vd, qw, qx, qy, qz, wx, wy, wz, landed)
                k = rate_div - phase
                if k > remaining:
                    k = remaining
                phase = (phase + k) % rate_div
            remaining -= k
            # saturation: a rotor makes between zero and full thrust whatever it is told
            c0, c1, c2, c3 = command
            if not (0.0 <= c0 <= t_max and 0.0 <= c1 <= t_max and 0.0 <= c2 <= t_max and 0.0 <= c3 <= t_max):
                c0, c1, c2, c3 = (t_max if c > t_max else (c if c > 0.0 else 0.0) for c in command)
            an = ae = ad = 0.0
            for _ in range(k):
                # rotor lag, exact for a command held over the step
                t0 += (c0 - t0) * (a_up if c0 > t0 else a_dn)
                t1 += (c1 - t1) * (a_up if c1 > t1 else a_dn)
                t2 += (c2 - t2) * (a_up if c2 > t2 else a_dn)
                t3 += (c3 - t3) * (a_up if c3 > t3 else a_dn)
                tsum = t0 + t1 + t2 + t3
                # thrust along -body z, rotated to NED
                bzn = 2.0 * (qx * qz + qw * qy)
                bze = 2.0 * (qy * qz - qw * qx)
                bzd = 1.0 - 2.0 * (qx * qx + qy * qy)
                rn, re, rd = vn - wn, ve - we, vd - wd
                sp = math.sqrt(rn * rn + re * re + rd * rd)
                kd = kl + kq * sp
                an = (-tsum * bzn - kd * rn) * inv_m
                ae = (-tsum * bze - kd * re) * inv_m
                ad = (-tsum * bzd - kd * rd) * inv_m + g
                if landed:
                    if ad >= 0.0:
                        an = ae = ad = 0.0
                        vn = ve = vd = 0.0
                        wx = wy = wz = 0.0
                        continue
                    landed = False
                # torques (FRD): thrust acts along -z at (x, y, 0); reactions oppose the spin
                tx = -(y0 * t0 + y1 * t1 + y2 * t2 + y3 * t3)
                ty = x0 * t0 + x1 * t1 + x2 * t2 + x3 * t3
                tz = -km * (s0 * t0 + s1 * t1 + s2 * t2 + s3 * t3)
                dwx = (tx - (wy * wz * gyro_x) - kdw * wx) / ixx
                dwy = (ty - (wz * wx * gyro_y) - kdw * wy) / iyy
                dwz = (tz - (wx * wy * gyro_z) - kdw * wz) / izz
                vn += an * dt
                ve += ae * dt
                vd += ad * dt
                wx += dwx * dt
                wy += dwy * dt
                wz += dwz * dt
                pn += vn * dt
                pe += ve * dt
                pd += vd * dt
                # q̇ = ½ q ⊗ (0, ω), then renormalise
                dqw = -(qx * wx + qy * wy + qz * wz) * h
                dqx = (qw * wx + qy * wz - qz * wy) * h
                dqy = (qw * wy - qx * wz + qz * wx) * h
                dqz = (qw * wz + qx * wy - qy * wx) * h
                qw += dqw
                qx += dqx
                qy += dqy
                qz += dqz
                inv = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
                qw *= inv
                qx *= inv
                qy *= inv
                qz *= inv
                if pd >= ground:
                    # touch-down: too fast or too tilted is a crash; otherwise settle level
                    impact = vd
                    tilt_cos = 1.0 - 2.0 * (qx * qx + qy * qy)
                    if impact > crash_speed or tilt_cos < crash_tilt_cos:
                        crashed = True
                    pd = ground
                    vn = ve = vd = 0.0
                    wx = wy = wz = 0.0
                    an = ae = ad = 0.0
                    yaw_half = 0.5 * math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
                    qw, qx, qy, qz = math.cos(yaw_half), 0.0, 0.0, math.sin(yaw_half)
                    landed = True
        self.pn, self.pe, self.pd = pn, pe, pd
        self.vn, self.ve, self.vd = vn, ve, vd
        self.qw, self.qx, self.qy, self.qz = qw, qx, qy, qz
        self.wx, self.wy, self.wz = wx, wy, wz
        self.an, self.ae, self.ad = an, ae, ad
        self.thrust_n = [t0, t1, t2, t3]
        self.landed = landed
        self.crashed = crashed
        return n - remaining, phase

    def is_finite(self) -> bool:
        """True while every state value is a finite number."""
        s = self.pn + self.pe + self.pd + self.vn + self.ve + self.vd
        s += self.qw + self.qx + self.qy + self.qz + self.wx + self.wy + self.wz
        return math.isfinite(s)

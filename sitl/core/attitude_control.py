"""PX4-style inner loops: thrust vector → attitude setpoint, attitude P, body-rate PID, mixer.

- :func:`thrust_to_attitude` follows PX4 ``ControlMath::bodyzToAttitude``.
- :class:`AttitudeControl` follows PX4 ``AttitudeControl::update``: roll/pitch (thrust axis)
  prioritised over yaw by the yaw weight, error 2·sign(w)·imag(q⁻¹ ⊗ q_d) times the gain,
  yaw-rate feedforward about the NED down axis, rate limits.
- :class:`RateControl` follows PX4 ``RateControl``: PID with derivative on the measured rate,
  integrator frozen on the ground and faded for large errors.
- :class:`Mixer` inverts the rotor effectiveness exactly (a unit torque moves the rotors by
  ±1/√2 of full thrust, PX4's normalisation), keeps roll/pitch before yaw when
  rotors saturate (thrust may move up or down to make room, as PX4's airmode for roll/pitch).
"""

from __future__ import annotations

import math

import numpy as np

from sitl.core.params import ControllerParams, VehicleParams
from sitl.core.rotation import Quat, quat_from_rotation_columns

_INV_400_DEG = 1.0 / math.radians(400.0)


def thrust_to_attitude(thr_n: float, thr_e: float, thr_d: float, yaw_sp_rad: float) -> tuple[Quat, float]:
    """Normalised NED thrust vector and yaw → (attitude setpoint quaternion, collective ≥ 0)."""
    collective = math.sqrt(thr_n * thr_n + thr_e * thr_e + thr_d * thr_d)
    if collective < 1e-9:
        zn, ze, zd = 0.0, 0.0, 1.0
    else:
        zn, ze, zd = -thr_n / collective, -thr_e / collective, -thr_d / collective
    ycx, ycy = -math.sin(yaw_sp_rad), math.cos(yaw_sp_rad)
    # body x = y_C × body z (y_C has no down component)
    if abs(zd) < 1e-6:
        xn, xe, xd = 0.0, 0.0, 1.0
    elif zd < 0.0:
        xn, xe, xd = -(ycy * zd), -(-ycx * zd), -(ycx * ze - ycy * zn)
    else:
        xn, xe, xd = ycy * zd, -ycx * zd, ycx * ze - ycy * zn
    n = math.sqrt(xn * xn + xe * xe + xd * xd)
    xn, xe, xd = xn / n, xe / n, xd / n
    bx = (xn, xe, xd)
    by = (ze * xd - zd * xe, zd * xn - zn * xd, zn * xe - ze * xn)
    bz = (zn, ze, zd)
    return quat_from_rotation_columns(bx, by, bz), collective


class AttitudeControl:
    """Quaternion attitude P controller producing body-rate setpoints (rad/s, FRD)."""

    def __init__(self, params: ControllerParams) -> None:
        self.gain = (params.roll_p, params.pitch_p, params.yaw_p)
        self.yaw_weight = params.yaw_weight
        self.rate_limit = (
            math.radians(params.roll_rate_max_deg_s),
            math.radians(params.pitch_rate_max_deg_s),
            math.radians(params.yaw_rate_max_deg_s),
        )

    def update(self, q: Quat, qd: Quat, yawspeed_sp_rad_s: float) -> tuple[float, float, float]:
        qw, qx, qy, qz = q
        dw, dx, dy, dz = qd
        # current and desired body down axes in NED
        ezx, ezy, ezz = 2.0 * (qx * qz + qw * qy), 2.0 * (qy * qz - qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)
        edx, edy, edz = 2.0 * (dx * dz + dw * dy), 2.0 * (dy * dz - dw * dx), 1.0 - 2.0 * (dx * dx + dy * dy)
        # shortest rotation e_z → e_z_d (world frame)
        d = ezx * edx + ezy * edy + ezz * edz
        rw, rx, ry, rz = 1.0 + d, ezy * edz - ezz * edy, ezz * edx - ezx * edz, ezx * edy - ezy * edx
        n = math.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
        if n < 1e-9 or abs(rx / n) > 1.0 - 1e-5 or abs(ry / n) > 1.0 - 1e-5:
            # opposite thrust directions: full attitude control gives the right combination
            rw, rx, ry, rz = dw, dx, dy, dz
        else:
            rw, rx, ry, rz = rw / n, rx / n, ry / n, rz / n
            # reduced desired attitude = world rotation ⊗ current attitude
            rw, rx, ry, rz = (
                rw * qw - rx * qx - ry * qy - rz * qz,
                rw * qx + rx * qw + ry * qz - rz * qy,
                rw * qy - rx * qz + ry * qw + rz * qx,
                rw * qz + rx * qy - ry * qx + rz * qw,
            )
        # q_mix = qd_red⁻¹ ⊗ qd: the remaining rotation about body z (yaw)
        mw = rw * dw + rx * dx + ry * dy + rz * dz
        mz = rw * dz - rx * dy + ry * dx - rz * dw
        if mw < 0.0:
            mw, mz = -mw, -mz
        # keep acos/asin in their domain despite rounding
        mw = 1.0 if mw > 1.0 else mw
        mz = 1.0 if mz > 1.0 else (-1.0 if mz < -1.0 else mz)
        yw = self.yaw_weight
        cw, cz = math.cos(yw * math.acos(mw)), math.sin(yw * math.asin(mz))
        # qd = qd_red ⊗ (cw, 0, 0, cz)
        dw, dx, dy, dz = rw * cw - rz * cz, rx * cw + ry * cz, ry * cw - rx * cz, rz * cw + rw * cz
        # qe = q⁻¹ ⊗ qd
        ew = qw * dw + qx * dx + qy * dy + qz * dz
        ex = qw * dx - qx * dw - qy * dz + qz * dy
        ey = qw * dy + qx * dz - qy * dw - qz * dx
        ez = qw * dz - qx * dy + qy * dx - qz * dw
        sgn = 2.0 if ew >= 0.0 else -2.0
        gx, gy, gz = self.gain
        rsx, rsy, rsz = sgn * ex * gx, sgn * ey * gy, sgn * ez * gz
        # yaw-rate feedforward about NED down, expressed in body: third row of R
        if math.isfinite(yawspeed_sp_rad_s):
            rsx += 2.0 * (qx * qz - qw * qy) * yawspeed_sp_rad_s
            rsy += 2.0 * (qy * qz + qw * qx) * yawspeed_sp_rad_s
            rsz += ezz * yawspeed_sp_rad_s
        lx, ly, lz = self.rate_limit
        return (
            lx if rsx > lx else (-lx if rsx < -lx else rsx),
            ly if rsy > ly else (-ly if rsy < -ly else rsy),
            lz if rsz > lz else (-lz if rsz < -lz else rsz),
        )


class RateControl:
    """Body-rate PID → normalised torque (roll, pitch, yaw)."""

    def __init__(self, params: ControllerParams, dt_s: float) -> None:
        self.kp = (params.roll_rate_p, params.pitch_rate_p, params.yaw_rate_p)
        self.ki = (params.roll_rate_i, params.pitch_rate_i, params.yaw_rate_i)
        self.kd = (params.roll_rate_d, params.pitch_rate_d, params.yaw_rate_d)
        self.int_lim = params.rate_integral_limit
        self.dt_s = dt_s
        self.d_alpha = 1.0 - math.exp(-dt_s * 2.0 * math.pi * params.rate_derivative_cutoff_hz)
        self.reset()

    def reset(self) -> None:
        self.integ = [0.0, 0.0, 0.0]
        self.prev_rate: tuple[float, float, float] | None = None
        self.accel = [0.0, 0.0, 0.0]

    def update(self, rate: tuple[float, float, float], rate_sp: tuple[float, float, float], landed: bool) -> tuple[float, float, float]:
        # unrolled over the three axes: this runs at the rate-loop rate
        dt = self.dt_s
        wx, wy, wz = rate
        ex, ey, ez = rate_sp[0] - wx, rate_sp[1] - wy, rate_sp[2] - wz
        acc = self.accel
        prev = self.prev_rate
        if prev is not None:
            a = self.d_alpha
            acc[0] += ((wx - prev[0]) / dt - acc[0]) * a
            acc[1] += ((wy - prev[1]) / dt - acc[1]) * a
            acc[2] += ((wz - prev[2]) / dt - acc[2]) * a
        self.prev_rate = rate
        kp, ki, kd, ig = self.kp, self.ki, self.kd, self.integ
        out = (
            kp[0] * ex + ig[0] - kd[0] * acc[0],
            kp[1] * ey + ig[1] - kd[1] * acc[1],
            kp[2] * ez + ig[2] - kd[2] * acc[2],
        )
        if not landed:
            # fade integration for large errors (PX4: zero at 400°/s); unrolled for speed
            lim = self.int_lim
            fx, fy, fz = ex * _INV_400_DEG, ey * _INV_400_DEG, ez * _INV_400_DEG
            gx, gy, gz = 1.0 - fx * fx, 1.0 - fy * fy, 1.0 - fz * fz
            if gx > 0.0:
                v = ig[0] + gx * ki[0] * ex * dt
                ig[0] = lim if v > lim else (-lim if v < -lim else v)
            if gy > 0.0:
                v = ig[1] + gy * ki[1] * ey * dt
                ig[1] = lim if v > lim else (-lim if v < -lim else v)
            if gz > 0.0:
                v = ig[2] + gz * ki[2] * ez * dt
                ig[2] = lim if v > lim else (-lim if v < -lim else v)
        return out


class Mixer:
    """Collective (0..1) and normalised torques → rotor thrust commands (N)."""

    def __init__(self, vehicle: VehicleParams) -> None:
        t_max = vehicle.rotor_thrust_max_n
        xs, ys, km = vehicle.rotor_x_m, vehicle.rotor_y_m, vehicle.rotor_torque_per_thrust_m
        spin = [1.0 if cw else -1.0 for cw in vehicle.rotor_spin_cw]
        effectiveness = np.array([[1.0] * 4, [-y for y in ys], list(xs), [-km * s for s in spin]])
        alloc = np.linalg.inv(effectiveness)  # (4 rotors, [F, L, M, N])
        # physical size of a normalised torque of 1: rotors moving ±1/√2 of full thrust, as
        # PX4's pseudo-inverse allocation normalises each torque column of a quad X
        h = t_max / math.sqrt(2.0)
        scale = (4.0 * t_max, h * sum(abs(y) for y in ys), h * sum(abs(x) for x in xs), h * km * 4.0)
        self.t_max = t_max
        self.rows = [tuple(float(alloc[i, j] * scale[j]) for j in range(4)) for i in range(4)]

    def mix(self, collective: float, roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
        t_max = self.t_max
        (a0, b0, c0, d0), (a1, b1, c1, d1), (a2, b2, c2, d2), (a3, b3, c3, d3) = self.rows
        u0 = a0 * collective + b0 * roll + c0 * pitch
        u1 = a1 * collective + b1 * roll + c1 * pitch
        u2 = a2 * collective + b2 * roll + c2 * pitch
        u3 = a3 * collective + b3 * roll + c3 * pitch
        y0, y1, y2, y3 = d0 * yaw, d1 * yaw, d2 * yaw, d3 * yaw
        v0, v1, v2, v3 = u0 + y0, u1 + y1, u2 + y2, u3 + y3
        if 0.0 <= v0 <= t_max and 0.0 <= v1 <= t_max and 0.0 <= v2 <= t_max and 0.0 <= v3 <= t_max:
            return v0, v1, v2, v3
        return self._desaturate(collective, roll, pitch, [u0, u1, u2, u3], [y0, y1, y2, y3])

    def _desaturate(self, collective: float, roll: float, pitch: float, u: list[float], yw: list[float]) -> tuple[float, float, float, float]:
        """Keep roll/pitch (shifting thrust if need be), then give yaw the room left."""
        t_max = self.t_max
        rows = self.rows
        lo, hi = min(u), max(u)
        if lo < 0.0 or hi > t_max:
            rp = [r[1] * roll + r[2] * pitch for r in rows]
            spread = max(rp) - min(rp)
            if spread > t_max:
                k = t_max / spread
                u = [rows[i][0] * collective + rp[i] * k for i in range(4)]
                lo, hi = min(u), max(u)
            if lo < 0.0:
                u = [x - lo for x in u]
            elif hi > t_max:
                u = [x - (hi - t_max) for x in u]
        k = 1.0
        for i in range(4):
            y = yw[i]
            if y > 0.0:
                k = min(k, (t_max - u[i]) / y)
            elif y < 0.0:
                k = min(k, u[i] / -y)
        k = max(0.0, k)
        return tuple(min(t_max, max(0.0, u[i] + yw[i] * k)) for i in range(4))  # type: ignore[return-value]

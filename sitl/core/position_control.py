"""PX4-style position and velocity control: setpoints → thrust vector and yaw.

Mirrors PX4's ``PositionControl`` (src/modules/mc_pos_control/PositionControl): per axis a
NaN setpoint component means "not controlled". Position P adds to the velocity feedforward;
velocity PID adds to the acceleration feedforward; the acceleration becomes a thrust vector
with the tilt limit, vertical-priority thrust saturation and tracking anti-windup. A yaw of
NaN holds the current yaw, a yaw rate of NaN means zero (PX4 ``PositionControl::update``).
Thrust is normalised: 1 = every rotor at full thrust; hover = ``hover_thrust``.
"""

from __future__ import annotations

import math

from sitl.core.params import GRAVITY_M_S2, ControllerParams

_isfinite = math.isfinite


def constrain_xy(v0x: float, v0y: float, v1x: float, v1y: float, vmax: float) -> tuple[float, float]:
    """v0 + v1 limited to length vmax, giving v0 priority (PX4 ``ControlMath::constrainXY``)."""
    sx, sy = v0x + v1x, v0y + v1y
    if sx * sx + sy * sy <= vmax * vmax:
        return sx, sy
    n0 = math.hypot(v0x, v0y)
    if n0 >= vmax:
        return (v0x / n0 * vmax, v0y / n0 * vmax) if n0 > 0.0 else (0.0, 0.0)
    # largest s with |v0 + s·v1| = vmax
    a = v1x * v1x + v1y * v1y
    b = 2.0 * (v0x * v1x + v0y * v1y)
    c = n0 * n0 - vmax * vmax
    s = (-b + math.sqrt(max(b * b - 4.0 * a * c, 0.0))) / (2.0 * a)
    return v0x + s * v1x, v0y + s * v1y


def limited_feedforward(
    vel_sp: tuple[float, float, float], vsp: list[float], vsp_pos: list[float]
) -> tuple[float, float, float]:
    """The feedforward velocity (m/s, NED) that survives the speed limits.

    ``vel_sp`` is the requested feedforward (NaN = none), ``vsp`` the limited velocity
    setpoint, ``vsp_pos`` its position-P share. Horizontally the limit scales the feedforward
    by s in [0, 1] (:func:`constrain_xy`); vertically it is clipped. What is left is never
    larger than the request nor against it.
    """
    fx, fy, fz = (c if _isfinite(c) else 0.0 for c in vel_sp)
    out_x = out_y = out_z = 0.0
    n2 = fx * fx + fy * fy
    if n2 > 0.0 and _isfinite(vsp[0]) and _isfinite(vsp[1]):
        s = ((vsp[0] - vsp_pos[0]) * fx + (vsp[1] - vsp_pos[1]) * fy) / n2
        s = min(max(s, 0.0), 1.0)
        out_x, out_y = s * fx, s * fy
    if fz != 0.0 and _isfinite(vsp[2]):
        share = vsp[2] - vsp_pos[2]
        out_z = min(max(share / fz, 0.0), 1.0) * fz
    return out_x, out_y, out_z


class PositionControl:
    """One position/velocity controller instance; call :meth:`update` at the position rate."""

    def __init__(
        self,
        params: ControllerParams,
        hover_thrust: float,
        drag_linear_per_s: float = 0.0,
        drag_quadratic_per_m: float = 0.0,
    ) -> None:
        """``drag_*``: the airframe's drag divided by its mass, fed forward (1/s, 1/m)."""
        self.params = params
        self.drag_ff_lin = drag_linear_per_s
        self.drag_ff_quad = drag_quadratic_per_m
        self.hover_thrust = hover_thrust
        self.tilt_max_rad = params.tilt_max_rad
        self.speed_xy_m_s = params.horizontal_speed_max_m_s
        self.speed_up_m_s = params.up_speed_max_m_s
        self.speed_down_m_s = params.down_speed_max_m_s
        self.thrust_min = params.thrust_min
        self.reset()

    def reset(self) -> None:
        """Clear integrators and the velocity-derivative filter."""
        self.int_n = self.int_e = self.int_d = 0.0
        self.prev_v: tuple[float, float, float] | None = None
        self.vdot = [0.0, 0.0, 0.0]
        # outputs
        self.thrust_ned = (0.0, 0.0, -self.hover_thrust)
        self.yaw_sp_rad = 0.0
        self.yawspeed_sp_rad_s = 0.0
        self.acc_sp = (0.0, 0.0, 0.0)
        self.vel_sp = (0.0, 0.0, 0.0)

    def update(
        self,
        dt: float,
        pos: tuple[float, float, float],
        vel: tuple[float, float, float],
        yaw_rad: float,
        pos_sp: tuple[float, float, float],
        vel_sp: tuple[float, float, float],
        acc_sp: tuple[float, float, float],
        yaw_sp_rad: float,
        yawspeed_sp_rad_s: float,
    ) -> None:
        """Run one cycle; results in ``thrust_ned`` (normalised), ``yaw_sp_rad``, ``yawspeed_sp_rad_s``."""
        p = self.params
        # velocity derivative: finite difference + first-order low-pass [MPC_VELD_LP]
        if self.prev_v is not None:
            alpha = 1.0 - math.exp(-dt * 2.0 * math.pi * p.vel_derivative_cutoff_hz)
            for i in range(3):
                self.vdot[i] += ((vel[i] - self.prev_v[i]) / dt - self.vdot[i]) * alpha
        self.prev_v = vel

        # position P, adding to velocity feedforward where given
        gains_p = (p.xy_p, p.xy_p, p.z_p)
        vsp_pos = [0.0, 0.0, 0.0]
        vsp = [0.0, 0.0, 0.0]
        for i in range(3):
            e = (pos_sp[i] - pos[i]) * gains_p[i]
            ff = vel_sp[i]
            if _isfinite(e):
                vsp_pos[i] = e
                vsp[i] = e + ff if _isfinite(ff) else e
            else:
                vsp[i] = ff
        # limits: position correction has priority over feedforward horizontally
        if _isfinite(vsp[0]) and _isfinite(vsp[1]):
            vsp[0], vsp[1] = constrain_xy(
                vsp_pos[0], vsp_pos[1], vsp[0] - vsp_pos[0], vsp[1] - vsp_pos[1], self.speed_xy_m_s
            )
        if _isfinite(vsp[2]):
            vsp[2] = min(max(vsp[2], -self.speed_up_m_s), self.speed_down_m_s)
        self.vel_sp = (vsp[0], vsp[1], vsp[2])

        # velocity PID, adding to acceleration feedforward where given
        kp = (p.xy_vel_p, p.xy_vel_p, p.z_vel_p)
        ki = (p.xy_vel_i, p.xy_vel_i, p.z_vel_i)
        kd = (p.xy_vel_d, p.xy_vel_d, p.z_vel_d)
        integ = (self.int_n, self.int_e, self.int_d)
        verr = [0.0, 0.0, 0.0]
        acc = [0.0, 0.0, 0.0]
        # drag at the feedforward velocity only (drag on the P-made velocity would overshoot
        # steps), and at its share of the limited setpoint: a request above MPC_XY_VEL_MAX is
        # flown at the limit, so its drag is too
        vff = limited_feedforward(vel_sp, vsp, vsp_pos)
        drag = self.drag_ff_lin + self.drag_ff_quad * math.sqrt(vff[0] * vff[0] + vff[1] * vff[1] + vff[2] * vff[2])
        for i in range(3):
            ev = vsp[i] - vel[i]
            verr[i] = ev
            a_ff = acc_sp[i]
            # derivative of the velocity error: the feedforward acceleration is the setpoint's
            # derivative (PX4 differentiates the measurement only, which fights feedforward)
            a_vel = ev * kp[i] + integ[i] - (self.vdot[i] - (a_ff if _isfinite(a_ff) else 0.0)) * kd[i]
            if _isfinite(a_vel):
                a_vel += drag * vff[i]  # still-air estimate of the airframe's drag
                acc[i] = a_vel + a_ff if _isfinite(a_ff) else a_vel
            else:
                acc[i] = a_ff if _isfinite(a_ff) else 0.0
        self.acc_sp = (acc[0], acc[1], acc[2])

        thr_n, thr_e, thr_d = self.acceleration_to_thrust(acc[0], acc[1], acc[2])

        # vertical anti-windup: stop integrating into saturation
        ez = verr[2]
        if (thr_d >= -self.thrust_min and ez >= 0.0) or (thr_d <= -p.thrust_max and ez <= 0.0):
            ez = 0.0
        # vertical priority with a horizontal margin
        txy = math.hypot(thr_n, thr_e)
        tmax2 = p.thrust_max * p.thrust_max
        alloc_xy = min(txy, p.thrust_xy_margin)
        thr_d = max(thr_d, -math.sqrt(tmax2 - alloc_xy * alloc_xy))
        rem = tmax2 - thr_d * thr_d
        txy_max = math.sqrt(rem) if rem > 0.0 else 0.0
        if txy > txy_max:
            thr_n, thr_e = thr_n / txy * txy_max, thr_e / txy * txy_max
        # horizontal tracking anti-windup (Rundqwist): bleed the integrator while saturated
        scale = GRAVITY_M_S2 / self.hover_thrust
        prod_n, prod_e = thr_n * scale, thr_e * scale
        if acc[0] * acc[0] + acc[1] * acc[1] > prod_n * prod_n + prod_e * prod_e:
            arw = 2.0 / p.xy_vel_p
            verr[0] -= arw * (acc[0] - prod_n)
            verr[1] -= arw * (acc[1] - prod_e)
        en = verr[0] if _isfinite(verr[0]) else 0.0
        ee = verr[1] if _isfinite(verr[1]) else 0.0
        ez = ez if _isfinite(ez) else 0.0
        self.int_n += en * ki[0] * dt
        self.int_e += ee * ki[1] * dt
        idz = self.int_d + ez * ki[2] * dt
        self.int_d = max(-GRAVITY_M_S2, min(GRAVITY_M_S2, idz))

        self.thrust_ned = (thr_n, thr_e, thr_d)
        self.yawspeed_sp_rad_s = yawspeed_sp_rad_s if _isfinite(yawspeed_sp_rad_s) else 0.0
        self.yaw_sp_rad = yaw_sp_rad if _isfinite(yaw_sp_rad) else yaw_rad

    def acceleration_to_thrust(self, ax: float, ay: float, az: float) -> tuple[float, float, float]:
        """Acceleration (m/s², NED) → normalised thrust vector with the tilt limit."""
        # desired body down axis is along g - a; vertical acceleration included (PX4 default)
        bx, by, bz = -ax, -ay, GRAVITY_M_S2 - az
        n = math.sqrt(bx * bx + by * by + bz * bz)
        if n < 1e-6:
            bx, by, bz = 0.0, 0.0, 1.0
        else:
            bx, by, bz = bx / n, by / n, bz / n
        # tilt limit: rotate body z towards up until within tilt_max
        if bz < math.cos(self.tilt_max_rad):
            h = math.hypot(bx, by)
            if h < 1e-9:
                bx, by, bz = 0.0, 0.0, 1.0
            else:
                s = math.sin(self.tilt_max_rad)
                bx, by, bz = bx / h * s, by / h * s, math.cos(self.tilt_max_rad)
        thrust_ned_z = az * (self.hover_thrust / GRAVITY_M_S2) - self.hover_thrust
        collective = min(thrust_ned_z / bz, -self.thrust_min)
        # (bx, by, bz) is the desired body down axis; collective < 0 points thrust up
        return bx * collective, by * collective, bz * collective

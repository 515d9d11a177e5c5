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
    ff_n: float, ff_e: float, ff_d: float, share_n: float, share_e: float, share_d: float
) -> tuple[float, float, float]:
    """The feedforward velocity (m/s, NED) that survives the speed limits.

    ``ff_*`` is the requested feedforward (0 where none), ``share_*`` the limited velocity
    setpoint less its position-P share (NaN where the axis has no velocity setpoint).
    Horizontally the limit scales the feedforward by s in [0, 1] (:func:`constrain_xy`);
    vertically it is clipped. What is left is never larger than the request nor against it.
    """
    out_x = out_y = out_z = 0.0
    n2 = ff_n * ff_n + ff_e * ff_e
    if n2 > 0.0 and _isfinite(share_n) and _isfinite(share_e):
        s = (share_n * ff_n + share_e * ff_e) / n2
        s = min(max(s, 0.0), 1.0)
        out_x, out_y = s * ff_n, s * ff_e
    if ff_d != 0.0 and _isfinite(share_d):
        out_z = min(max(share_d / ff_d, 0.0), 1.0) * ff_d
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
        p = params
        self.params = p
        self.drag_ff_lin = drag_linear_per_s
        self.drag_ff_quad = drag_quadratic_per_m
        self.hover_thrust = hover_thrust
        self.tilt_max_rad = p.tilt_max_rad
        self.speed_xy_m_s = p.horizontal_speed_max_m_s
        self.speed_up_m_s = p.up_speed_max_m_s
        self.speed_down_m_s = p.down_speed_max_m_s
        self.thrust_min = p.thrust_min
        # the gains, read together on every cycle
        self._gains = (p.xy_p, p.z_p, p.xy_vel_p, p.z_vel_p, p.xy_vel_i, p.z_vel_i, p.xy_vel_d, p.z_vel_d,
                       p.thrust_max, p.thrust_xy_margin, 2.0 / p.xy_vel_p, GRAVITY_M_S2 / hover_thrust)
        self._alpha_dt = (math.nan, 0.0)  # the velocity-derivative filter's gain for the last dt
        self.reset()

    @property
    def tilt_max_rad(self) -> float:
        """Tilt limit (rad), MPC_TILTMAX_AIR."""
        return self._tilt_max_rad

    @tilt_max_rad.setter
    def tilt_max_rad(self, value: float) -> None:
        self._tilt_max_rad = value
        self._tilt_cos = math.cos(value)
        self._tilt_sin = math.sin(value)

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

    def _derivative_alpha(self, dt: float) -> float:
        last_dt, alpha = self._alpha_dt
        if dt != last_dt:
            alpha = 1.0 - math.exp(-dt * 2.0 * math.pi * self.params.vel_derivative_cutoff_hz)
            self._alpha_dt = (dt, alpha)
        return alpha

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
        """Run one cycle; results in ``thrust_ned`` (normalised), ``yaw_sp_rad``, ``yawspeed_sp_rad_s``.

        Unrolled over the three axes (north, east, down): this runs at the position rate.
        """
        isfinite = _isfinite
        (xy_p, z_p, xy_vel_p, z_vel_p, xy_vel_i, z_vel_i, xy_vel_d, z_vel_d,
         thrust_max, thrust_xy_margin, arw, thrust_to_acc) = self._gains
        pn, pe, pd = pos
        vn, ve, vd = vel
        # velocity derivative: finite difference + first-order low-pass [MPC_VELD_LP]
        vdot = self.vdot
        prev = self.prev_v
        if prev is not None:
            alpha = self._derivative_alpha(dt)
            vdot[0] += ((vn - prev[0]) / dt - vdot[0]) * alpha
            vdot[1] += ((ve - prev[1]) / dt - vdot[1]) * alpha
            vdot[2] += ((vd - prev[2]) / dt - vdot[2]) * alpha
        self.prev_v = vel

        # position P, adding to velocity feedforward where given (NaN: not controlled)
        fn, fe, fd = vel_sp
        en = (pos_sp[0] - pn) * xy_p
        ee = (pos_sp[1] - pe) * xy_p
        ez = (pos_sp[2] - pd) * z_p
        if isfinite(en):
            pos_n = en
            sp_n = en + fn if isfinite(fn) else en
        else:
            pos_n, sp_n = 0.0, fn
        if isfinite(ee):
            pos_e = ee
            sp_e = ee + fe if isfinite(fe) else ee
        else:
            pos_e, sp_e = 0.0, fe
        if isfinite(ez):
            pos_d = ez
            sp_d = ez + fd if isfinite(fd) else ez
        else:
            pos_d, sp_d = 0.0, fd
        # limits: position correction has priority over feedforward horizontally
        if isfinite(sp_n) and isfinite(sp_e):
            sp_n, sp_e = constrain_xy(pos_n, pos_e, sp_n - pos_n, sp_e - pos_e, self.speed_xy_m_s)
        if isfinite(sp_d):
            sp_d = min(max(sp_d, -self.speed_up_m_s), self.speed_down_m_s)
        self.vel_sp = (sp_n, sp_e, sp_d)

        # drag at the feedforward velocity only (drag on the P-made velocity would overshoot
        # steps), and at its share of the limited setpoint: a request above MPC_XY_VEL_MAX is
        # flown at the limit, so its drag is too
        ff_n, ff_e, ff_d = limited_feedforward(
            fn if isfinite(fn) else 0.0, fe if isfinite(fe) else 0.0, fd if isfinite(fd) else 0.0,
            sp_n - pos_n, sp_e - pos_e, sp_d - pos_d,
        )
        drag = self.drag_ff_lin + self.drag_ff_quad * math.sqrt(ff_n * ff_n + ff_e * ff_e + ff_d * ff_d)

        # velocity PID, adding to acceleration feedforward where given
        an_ff, ae_ff, ad_ff = acc_sp
        an_ok, ae_ok, ad_ok = isfinite(an_ff), isfinite(ae_ff), isfinite(ad_ff)
        verr_n = sp_n - vn
        verr_e = sp_e - ve
        verr_d = sp_d - vd
        # derivative of the velocity error: the feedforward acceleration is the setpoint's
        # derivative (PX4 differentiates the measurement only, which fights feedforward)
        a = verr_n * xy_vel_p + self.int_n - (vdot[0] - (an_ff if an_ok else 0.0)) * xy_vel_d
        if isfinite(a):
            a += drag * ff_n  # still-air estimate of the airframe's drag
            acc_n = a + an_ff if an_ok else a
        else:
            acc_n = an_ff if an_ok else 0.0
        a = verr_e * xy_vel_p + self.int_e - (vdot[1] - (ae_ff if ae_ok else 0.0)) * xy_vel_d
        if isfinite(a):
            a += drag * ff_e
            acc_e = a + ae_ff if ae_ok else a
        else:
            acc_e = ae_ff if ae_ok else 0.0
        a = verr_d * z_vel_p + self.int_d - (vdot[2] - (ad_ff if ad_ok else 0.0)) * z_vel_d
        if isfinite(a):
            a += drag * ff_d
            acc_d = a + ad_ff if ad_ok else a
        else:
            acc_d = ad_ff if ad_ok else 0.0
        self.acc_sp = (acc_n, acc_e, acc_d)

        thr_n, thr_e, thr_d = self.acceleration_to_thrust(acc_n, acc_e, acc_d)

        # vertical anti-windup: stop integrating into saturation
        if (thr_d >= -self.thrust_min and verr_d >= 0.0) or (thr_d <= -thrust_max and verr_d <= 0.0):
            verr_d = 0.0
        # vertical priority with a horizontal margin
        txy = math.hypot(thr_n, thr_e)
        tmax2 = thrust_max * thrust_max
        alloc_xy = min(txy, thrust_xy_margin)
        thr_d = max(thr_d, -math.sqrt(tmax2 - alloc_xy * alloc_xy))
        rem = tmax2 - thr_d * thr_d
        txy_max = math.sqrt(rem) if rem > 0.0 else 0.0
        if txy > txy_max:
            thr_n, thr_e = thr_n / txy * txy_max, thr_e / txy * txy_max
        # horizontal tracking anti-windup (Rundqwist): bleed the integrator while saturated
        prod_n, prod_e = thr_n * thrust_to_acc, thr_e * thrust_to_acc
        if acc_n * acc_n + acc_e * acc_e > prod_n * prod_n + prod_e * prod_e:
            verr_n -= arw * (acc_n - prod_n)
            verr_e -= arw * (acc_e - prod_e)
        self.int_n += (verr_n if isfinite(verr_n) else 0.0) * xy_vel_i * dt
        self.int_e += (verr_e if isfinite(verr_e) else 0.0) * xy_vel_i * dt
        idz = self.int_d + (verr_d if isfinite(verr_d) else 0.0) * z_vel_i * dt
        self.int_d = max(-GRAVITY_M_S2, min(GRAVITY_M_S2, idz))

        self.thrust_ned = (thr_n, thr_e, thr_d)
        self.yawspeed_sp_rad_s = yawspeed_sp_rad_s if isfinite(yawspeed_sp_rad_s) else 0.0
        self.yaw_sp_rad = yaw_sp_rad if isfinite(yaw_sp_rad) else yaw_rad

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
        if bz < self._tilt_cos:
            h = math.hypot(bx, by)
            if h < 1e-9:
                bx, by, bz = 0.0, 0.0, 1.0
            else:
                s = self._tilt_sin
                bx, by, bz = bx / h * s, by / h * s, self._tilt_cos
        hover = self.hover_thrust
        thrust_ned_z = az * (hover / GRAVITY_M_S2) - hover
        collective = min(thrust_ned_z / bz, -self.thrust_min)
        # (bx, by, bz) is the desired body down axis; collective < 0 points thrust up
        return bx * collective, by * collective, bz * collective

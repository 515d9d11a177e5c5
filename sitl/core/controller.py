"""The multi-rate PX4-style cascade: position → velocity → attitude → rate → mixer.

:meth:`Controller.update` runs at the rate-loop rate; the attitude and position loops run
on every k-th call. Setpoints follow PX4 offboard semantics (NaN = not controlled). Take-off
and ground handling follow PX4 ``mc_pos_control``: armed on the ground the motors stay idle
until a setpoint asks to climb (position above the vehicle, negative down velocity or down
acceleration); while landed the integrators stay reset.
"""

from __future__ import annotations

import math

from sitl.core.attitude_control import AttitudeControl, Mixer, RateControl, thrust_to_attitude
from sitl.core.params import ControllerParams, VehicleParams
from sitl.core.position_control import PositionControl
from sitl.core.rotation import quat_conjugate, quat_rotate

_NAN = float("nan")
_IDLE = (0.0, 0.0, 0.0, 0.0)
_isfinite = math.isfinite


def _divider(fast_hz: float, slow_hz: float, what: str) -> int:
    k = fast_hz / slow_hz
    if k < 1.0 - 1e-9 or abs(k - round(k)) > 1e-6:
        raise ValueError(f"{what}: {slow_hz} Hz does not divide {fast_hz} Hz")
    return int(round(k))


def _same(a: tuple[float, ...], b: tuple[float, ...]) -> bool:
    """Element-wise equality with NaN equal to NaN."""
    if len(a) != len(b):
        return False
    for x, y in zip(a, b):
        if x != y and not (x != x and y != y):
            return False
    return True


def setpoint_valid(pos: tuple[float, float, float], vel: tuple[float, float, float], acc: tuple[float, float, float]) -> bool:
    """PX4 ``PositionControl::_inputValid``: every axis controlled, x/y given in pairs."""
    fin = _isfinite
    px, py, pz = fin(pos[0]), fin(pos[1]), fin(pos[2])
    vx, vy, vz = fin(vel[0]), fin(vel[1]), fin(vel[2])
    ax, ay, az = fin(acc[0]), fin(acc[1]), fin(acc[2])
    return (px or vx or ax) and (py or vy or ay) and (pz or vz or az) and px == py and vx == vy and ax == ay


class Controller:
    """Flight controller for one vehicle; ``update`` returns rotor thrust commands (N)."""

    def __init__(self, vehicle: VehicleParams, params: ControllerParams, physics_rate_hz: float) -> None:
        self.params = params
        self.rate_div = _divider(physics_rate_hz, params.rate_rate_hz, "rate loop")
        self.att_div = _divider(params.rate_rate_hz, params.attitude_rate_hz, "attitude loop")
        self.pos_div = _divider(params.rate_rate_hz, params.position_rate_hz, "position loop")
        self._pos_dt_s = self.pos_div / params.rate_rate_hz
        self.hover_thrust = vehicle.hover_thrust_fraction
        ff = params.drag_feedforward
        self.position = PositionControl(
            params,
            self.hover_thrust,
            ff * vehicle.drag_linear_n_per_m_s / vehicle.mass_kg,
            ff * vehicle.drag_quadratic_n_per_m2_s2 / vehicle.mass_kg,
        )
        self.attitude = AttitudeControl(params)
        self.rate = RateControl(params, 1.0 / params.rate_rate_hz)
        self.mixer = Mixer(vehicle)
        self.armed = False
        self.tick = 0
        self.pos_sp = (_NAN, _NAN, _NAN)
        self.vel_sp = (0.0, 0.0, 0.0)
        self.acc_sp = (_NAN, _NAN, _NAN)
        self.yaw_sp_rad = _NAN
        self.yawspeed_sp_rad_s = _NAN
        self.setpoint_ok = True
        self.reset()

    def reset(self) -> None:
        """Clear every loop's memory (integrators, filters, setpoints held downstream)."""
        self.position.reset()
        self.rate.reset()
        self.qd = (1.0, 0.0, 0.0, 0.0)
        self.collective = 0.0
        self.rate_sp = (0.0, 0.0, 0.0)
        self.rate_ff = (0.0, 0.0, 0.0)
        self._ff_prev: tuple[int, tuple[float, float, float]] | None = None
        self._ff_until = 0
        self._last_key: tuple[float, ...] = ()
        self.idle = True
        self.command_n: tuple[float, float, float, float] = _IDLE

    def set_setpoint(
        self,
        position_ned_m: tuple[float, float, float],
        velocity_ned_m_s: tuple[float, float, float],
        acceleration_ned_m_s2: tuple[float, float, float],
        yaw_rad: float,
        yaw_rate_rad_s: float,
    ) -> bool:
        """Store a setpoint; an invalid one is replaced by PX4's failsafe "stop and wait"."""
        pn, pe, pd = position_ned_m
        vn, ve, vd = velocity_ned_m_s
        an, ae, ad = acceleration_ned_m_s2
        pos = (float(pn), float(pe), float(pd))
        vel = (float(vn), float(ve), float(vd))
        acc = (float(an), float(ae), float(ad))
        ok = setpoint_valid(pos, vel, acc)  # type: ignore[arg-type]
        if ok:
            self.pos_sp, self.vel_sp, self.acc_sp = pos, vel, acc  # type: ignore[assignment]
            self.yaw_sp_rad, self.yawspeed_sp_rad_s = float(yaw_rad), float(yaw_rate_rad_s)
        else:
            self.pos_sp, self.vel_sp, self.acc_sp = (_NAN,) * 3, (0.0, 0.0, 0.0), (_NAN,) * 3  # type: ignore[assignment]
            self.yaw_sp_rad = self.yawspeed_sp_rad_s = _NAN
        self.setpoint_ok = ok
        key = (*self.pos_sp, *self.vel_sp, *self.acc_sp, self.yaw_sp_rad, self.yawspeed_sp_rad_s)
        if key != self._last_key and not _same(key, self._last_key):
            # only a change moves the feedforward: callers may repeat a setpoint every cycle
            self._last_key = key
            self._update_rate_feedforward()
        return ok

    def set_limits(
        self,
        horizontal_speed_m_s: float | None = None,
        up_speed_m_s: float | None = None,
        down_speed_m_s: float | None = None,
        tilt_max_deg: float | None = None,
    ) -> None:
        """Change speed and tilt limits at run time (None keeps the current value)."""
        pc = self.position
        if horizontal_speed_m_s is not None:
            pc.speed_xy_m_s = max(0.0, float(horizontal_speed_m_s))
        if up_speed_m_s is not None:
            pc.speed_up_m_s = max(0.0, float(up_speed_m_s))
        if down_speed_m_s is not None:
            pc.speed_down_m_s = max(0.0, float(down_speed_m_s))
        if tilt_max_deg is not None:
            pc.tilt_max_rad = math.radians(min(max(float(tilt_max_deg), 0.0), 89.0))

    def _update_rate_feedforward(self) -> None:
        """Body rates that turn the reference thrust direction as the setpoints do (not in PX4).

        Computed from the setpoints alone (acceleration feedforward plus expected drag, no
        feedback terms) at each changed setpoint, differenced against the previous one, and
        held for as long as the last interval between changes. Without
        it the attitude loop lags a turning thrust vector by ~1/MC_ROLL_P seconds. Yaw is
        left to the yaw-rate feedforward; the result is clamped to the rate limits.
        """
        now = self.tick
        an, ae, ad = self.acc_sp
        k = self.params.attitude_rate_feedforward
        fin = _isfinite
        an_ok, ae_ok, ad_ok = fin(an), fin(ae), fin(ad)
        if k <= 0.0 or not (an_ok or ae_ok or ad_ok):
            self._ff_prev = None
            self.rate_ff = (0.0, 0.0, 0.0)
            return
        pc = self.position
        vn, ve, vd = self.vel_sp
        vn, ve, vd = (vn if fin(vn) else 0.0), (ve if fin(ve) else 0.0), (vd if fin(vd) else 0.0)
        speed = math.sqrt(vn * vn + ve * ve + vd * vd)
        drag = pc.drag_ff_lin + pc.drag_ff_quad * speed
        a0 = (an if an_ok else 0.0) + drag * vn
        a1 = (ae if ae_ok else 0.0) + drag * ve
        a2 = (ad if ad_ok else 0.0) + drag * vd
        yaw = self.yaw_sp_rad if fin(self.yaw_sp_rad) else pc.yaw_sp_rad
        tn, te, td = pc.acceleration_to_thrust(a0, a1, a2)
        qd, collective = thrust_to_attitude(tn, te, td, yaw)
        # desired body down axis (NED); only its turning is fed forward
        bz = (-tn / collective, -te / collective, -td / collective) if collective > 1e-9 else (0.0, 0.0, 1.0)
        prev = self._ff_prev
        self._ff_prev = (now, bz)
        if prev is None or now <= prev[0] or (now - prev[0]) > self.params.rate_rate_hz * 0.5:
            self.rate_ff = (0.0, 0.0, 0.0)
            return
        px, py, pz = prev[1]
        # smallest world angular velocity turning the axis: z × ż ≈ (z_prev × z) / dt, less what
        # the yaw-rate feedforward's turn about down already does: ψ̇ z × (e_d × z) = ψ̇ (e_d - z z_d)
        rate = k * self.params.rate_rate_hz / (now - prev[0])
        yr = self.yawspeed_sp_rad_s if _isfinite(self.yawspeed_sp_rad_s) else 0.0
        wn = (py * bz[2] - pz * bz[1]) * rate + yr * bz[0] * bz[2]
        we = (pz * bz[0] - px * bz[2]) * rate + yr * bz[1] * bz[2]
        wd = (px * bz[1] - py * bz[0]) * rate - yr * (1.0 - bz[2] * bz[2])
        bx, by, _ = quat_rotate(quat_conjugate(qd), (wn, we, wd))
        # held until the next change is due at the same interval, then dropped
        self._ff_until = now + (now - prev[0])
        lim = self.attitude.rate_limit
        self.rate_ff = (max(-lim[0], min(lim[0], bx)), max(-lim[1], min(lim[1], by)), 0.0)

    def rate_tick(
        self,
        pn: float, pe: float, pd: float,
        vn: float, ve: float, vd: float,
        qw: float, qx: float, qy: float, qz: float,
        wx: float, wy: float, wz: float,
        landed: bool,
    ) -> tuple[float, float, float, float]:
        """One rate-loop cycle; runs the outer loops when due. Returns rotor thrusts (N).

        The state: position (m, NED), velocity (m/s, NED), attitude (body FRD → NED), body
        rates (rad/s, FRD), landed; plain arguments, as ``Vehicle.advance`` calls it.
        """
        tick = self.tick
        self.tick = tick + 1
        if not self.armed:
            self.command_n = _IDLE
            return _IDLE
        if tick % self.pos_div == 0:
            if landed and not self._want_takeoff(pd):
                self.idle = True
            else:
                self.idle = False
                yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
                pc = self.position
                pc.update(
                    self._pos_dt_s,
                    (pn, pe, pd),
                    (vn, ve, vd),
                    yaw,
                    self.pos_sp,
                    self.vel_sp,
                    self.acc_sp,
                    self.yaw_sp_rad,
                    self.yawspeed_sp_rad_s,
                )
                tn, te, td = pc.thrust_ned
                self.qd, self.collective = thrust_to_attitude(tn, te, td, pc.yaw_sp_rad)
        if self.idle:
            self.position.reset()
            self.rate.reset()
            self.command_n = _IDLE
            return _IDLE
        if tick % self.att_div == 0:
            rx, ry, rz = self.attitude.update((qw, qx, qy, qz), self.qd, self.position.yawspeed_sp_rad_s)
            if tick > self._ff_until:
                self.rate_ff = (0.0, 0.0, 0.0)
            fx, fy, fz = self.rate_ff
            self.rate_sp = (rx + fx, ry + fy, rz + fz)
        roll, pitch, yaw_t = self.rate.update((wx, wy, wz), self.rate_sp, landed)
        command = self.command_n = self.mixer.mix(self.collective, roll, pitch, yaw_t)
        return command

    def _want_takeoff(self, pd: float) -> bool:
        """A setpoint asks to climb from the ground at ``pd`` (m, down)."""
        pz, vz, az = self.pos_sp[2], self.vel_sp[2], self.acc_sp[2]
        return (_isfinite(pz) and pz < pd) or (_isfinite(vz) and vz < 0.0) or (_isfinite(az) and az < 0.0)

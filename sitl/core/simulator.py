"""The Simulator: one vehicle, its controller and the wind on a fixed physics step."""

from __future__ import annotations

import math
import random
from typing import Any

from sitl.core.controller import Controller
from sitl.core.dynamics import Vehicle
from sitl.core.params import ControllerParams, VehicleParams
from sitl.core.types import Setpoint, SimStatus, StateNoise, Vec3, VehicleState
from sitl.core.wind import Wind, WindParams

_NAN = float("nan")
_NAN3 = (_NAN, _NAN, _NAN)
_new = object.__new__


# a state beyond these is numerically lost (far beyond any real quadrotor)
_DIVERGE_POSITION_M = 1.0e5
_DIVERGE_SPEED_M_S = 300.0
_DIVERGE_RATE_RAD_S = 300.0


class Simulator:
    """One quadrotor on simulated time. Not thread-safe: drive it from one thread."""

    def __init__(
        self,
        params: VehicleParams | None = None,
        controller: ControllerParams | None = None,
        wind: WindParams | None = None,
        seed: int = 0,
        rate_hz: float = 1000.0,
        initial_position_ned_m: Vec3 = (0.0, 0.0, 0.0),
        initial_yaw_rad: float = 0.0,
        *,
        noise: StateNoise | None = None,
        ground_down_m: float = 0.0,
        hovering: bool = False,
    ) -> None:
        """``hovering=True`` starts armed, in the air at the initial position with hover thrust."""
        self.params = params or VehicleParams()
        self.controller_params = controller or ControllerParams()
        self.wind_params = wind or WindParams()
        self.seed = seed
        self.rate_hz = float(rate_hz)
        self.dt_s = 1.0 / self.rate_hz
        self.noise = noise or StateNoise()
        self.ground_down_m = ground_down_m
        self._initial = (tuple(float(c) for c in initial_position_ned_m), float(initial_yaw_rad), hovering)
        self.vehicle = Vehicle(self.params, self.dt_s, ground_down_m)
        self.controller = Controller(self.params, self.controller_params, self.rate_hz)
        self.wind = Wind(self.wind_params, seed)
        wind_steps = self.rate_hz / self.wind_params.update_rate_hz
        self._wind_div = max(1, int(round(wind_steps / self.controller.rate_div))) * self.controller.rate_div
        self.reset()

    # ----------------------------------------------------------------- lifecycle
    def reset(self, initial_position_ned_m: Vec3 | None = None, initial_yaw_rad: float | None = None) -> None:
        """Back to the initial conditions (optionally new ones): time 0, disarmed, wind reset."""
        pos, yaw, hovering = self._initial
        if initial_position_ned_m is not None:
            pos = tuple(float(c) for c in initial_position_ned_m)
        if initial_yaw_rad is not None:
            yaw = float(initial_yaw_rad)
        self._initial = (pos, yaw, hovering)
        self.vehicle.reset(pos, yaw)  # type: ignore[arg-type]
        self.controller.reset()
        self.controller.tick = 0  # the loop phases restart with the physics clock
        self.controller.armed = False
        self.controller.set_setpoint(_NAN3, (0.0, 0.0, 0.0), _NAN3, _NAN, _NAN)
        self.wind.reset()
        self.wind.set_steady(self.wind_params.steady_ned_m_s)
        self._air = self.wind.velocity_ned_m_s()
        self._steps = 0
        self._phase = 0
        self._status = SimStatus.RUNNING
        self._setpoint = Setpoint(velocity_ned_m_s=(0.0, 0.0, 0.0))
        self._failed_motors: tuple[bool, bool, bool, bool] = (False, False, False, False)
        if hovering and not self.vehicle.landed:
            self.controller.armed = True
            hover_n = self.params.mass_kg * self.params.gravity_m_s2 / 4.0
            self.vehicle.set_rotor_thrust((hover_n,) * 4)
            self.set_setpoint(Setpoint(position_ned_m=pos, yaw_rad=yaw))  # type: ignore[arg-type]

    # ----------------------------------------------------------------- properties
    @property
    def time_s(self) -> float:
        return self._steps / self.rate_hz

    @property
    def status(self) -> SimStatus:
        return self._status

    @property
    def armed(self) -> bool:
        return self.controller.armed

    @property
    def landed(self) -> bool:
        return self.vehicle.landed

    @property
    def setpoint(self) -> Setpoint:
        """The last setpoint given (as given, before validity checks)."""
        return self._setpoint

    @property
    def air_velocity_ned_m_s(self) -> tuple[float, float, float]:
        """Wind at the vehicle now (steady plus turbulence), m/s NED, the air's own velocity."""
        return self._air  # type: ignore[return-value]

    @property
    def failed_motors(self) -> tuple[bool, bool, bool, bool]:
        """Which rotors (PX4 motor order, 0-based) make no thrust whatever they are told."""
        return self._failed_motors

    @property
    def hover_thrust(self) -> float:
        """Collective (0..1) that balances the weight, as PX4's MPC_THR_HOVER."""
        return self.controller.hover_thrust

    @property
    def state(self) -> VehicleState:
        v = self.vehicle
        pos = (v.pn, v.pe, v.pd)
        vel = (v.vn, v.ve, v.vd)
        nz = self.noise
        if nz.position_std_m > 0.0 or nz.velocity_std_m_s > 0.0:
            # seeded by (seed, step) so reading the state does not change the trajectory
            rng = random.Random(self.seed * 1_000_003 + self._steps)
            sp, sv = nz.position_std_m, nz.velocity_std_m_s
            pos = tuple(c + rng.gauss(0.0, sp) for c in pos)  # type: ignore[assignment]
            vel = tuple(c + rng.gauss(0.0, sv) for c in vel)  # type: ignore[assignment]
        # read every control period: filled in one step rather than through the frozen
        # dataclass's per-field __setattr__ (a quarter of the cost); equal to VehicleState(...)
        state = _new(VehicleState)
        state.__dict__.update(
            time_s=self._steps / self.rate_hz,
            position_ned_m=pos,
            velocity_ned_m_s=vel,
            acceleration_ned_m_s2=(v.an, v.ae, v.ad),
            attitude_wxyz=(v.qw, v.qx, v.qy, v.qz),
            body_rates_frd_rad_s=(v.wx, v.wy, v.wz),
            landed=v.landed,
            armed=self.controller.armed,
            motor_thrust_n=tuple(v.thrust_n),
        )
        return state

    # ----------------------------------------------------------------- commands
    def arm(self) -> None:
        if self._status in (SimStatus.CRASHED, SimStatus.DIVERGED):
            return
        if not self.controller.armed:
            self.controller.reset()
            self.controller.armed = True

    def disarm(self) -> None:
        """Motors off immediately (in the air the vehicle falls)."""
        self.controller.armed = False
        self.controller.reset()

    def set_setpoint(self, setpoint: Setpoint) -> bool:
        """Give a new setpoint; returns False if PX4 would reject it (then: stop and hold)."""
        self._setpoint = setpoint
        return self.controller.set_setpoint(
            setpoint.position_ned_m,
            setpoint.velocity_ned_m_s,
            setpoint.acceleration_ned_m_s2,
            setpoint.yaw_rad,
            setpoint.yaw_rate_rad_s,
        )

    def set_limits(
        self,
        *,
        horizontal_speed_m_s: float | None = None,
        up_speed_m_s: float | None = None,
        down_speed_m_s: float | None = None,
        tilt_max_deg: float | None = None,
    ) -> None:
        """Run-time limits (PX4 MPC_XY_VEL_MAX, MPC_Z_VEL_MAX_UP/DN, MPC_TILTMAX_AIR)."""
        self.controller.set_limits(horizontal_speed_m_s, up_speed_m_s, down_speed_m_s, tilt_max_deg)

    def set_motor_failed(self, index: int, failed: bool) -> None:
        """Rotor `index` (0..3, PX4 motor order) stops making thrust (or works again) from now
        on; the controller does not know, the rotor spins down with its time constant."""
        if not 0 <= index < 4:
            raise ValueError(f"motor index {index} is not 0..3")
        mask = list(self._failed_motors)
        mask[index] = bool(failed)
        self._failed_motors = (mask[0], mask[1], mask[2], mask[3])

    def set_wind(self, steady_ned_m_s: Vec3) -> None:
        """Change the steady wind (air velocity, m/s NED) from now on."""
        self.wind.set_steady(steady_ned_m_s)
        self._air = self.wind.velocity_ned_m_s()

    # ----------------------------------------------------------------- stepping
    def run_for(self, duration_s: float) -> None:
        self.step(int(round(duration_s * self.rate_hz)))

    def step(self, n: int = 1) -> None:
        """Advance n physics steps (controller and wind run at their own rates inside)."""
        if self._status is not SimStatus.RUNNING:
            # terminal: time runs on, the wreck does not move
            self._steps += int(n)
            return
        veh = self.vehicle
        ctl = self.controller
        wind = self.wind
        advance = veh.advance
        rate_tick = ctl.rate_tick
        rate_div = ctl.rate_div
        wind_div = self._wind_div
        wind_dt_s = wind_div * self.dt_s
        gusty = self.wind_params.turbulence_w20_m_s > 0.0
        ground = self.ground_down_m
        air = self._air
        failed = self._failed_motors if any(self._failed_motors) else None
        command_n = ctl.command_n
        if failed:       # a failed motor gives no thrust, whatever the rate loop asks
            def rate_tick(*state: Any, _tick: Any = rate_tick) -> Any:
                return tuple(0.0 if off else c for c, off in zip(_tick(*state), failed))
            command_n = tuple(0.0 if off else c for c, off in zip(command_n, failed))
        steps, phase = self._steps, self._phase
        remaining = int(n)
        sane = self._sane
        diverged = False
        # in blocks of one wind period (the turbulence is held over it), each one call of the
        # integrator with the rate loop inside; the state is checked after each block
        while remaining > 0:
            at = steps % wind_div
            if gusty and at == 0:
                sn, se, sd = wind.steady_ned_m_s
                airspeed = math.sqrt((veh.vn - sn) ** 2 + (veh.ve - se) ** 2 + (veh.vd - sd) ** 2)
                air = self._air = wind.step(wind_dt_s, ground - veh.pd, airspeed)
            block = wind_div - at
            done, phase = advance(block if block < remaining else remaining, command_n, air,
                                  rate_tick, rate_div, phase)
            command_n = ctl.command_n if not failed else \
                tuple(0.0 if off else c for c, off in zip(ctl.command_n, failed))
            steps += done
            remaining -= done
            if veh.crashed or done < block:
                break
            if not sane(veh):
                diverged = True
                break
        self._steps, self._phase = steps, phase
        if veh.crashed:
            self._status = SimStatus.CRASHED
            self.disarm()
        elif diverged:
            self._status = SimStatus.DIVERGED
            self.disarm()
        if remaining > 0:
            self._steps += remaining

    @staticmethod
    def _sane(v: Vehicle) -> bool:
        if not v.is_finite():
            return False
        if abs(v.pn) > _DIVERGE_POSITION_M or abs(v.pe) > _DIVERGE_POSITION_M or abs(v.pd) > _DIVERGE_POSITION_M:
            return False
        if v.vn * v.vn + v.ve * v.ve + v.vd * v.vd > _DIVERGE_SPEED_M_S**2:
            return False
        return v.wx * v.wx + v.wy * v.wy + v.wz * v.wz <= _DIVERGE_RATE_RAD_S**2

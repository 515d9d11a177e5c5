"""Vehicle and controller parameters (frozen dataclasses, units in field names).

Vehicle default: the 3DR Iris quadrotor as modelled by PX4's Gazebo-classic SITL
(``Tools/sitl_gazebo/models/iris/iris.sdf``), a ~1.5 kg, 450-550 mm class airframe:

- mass 1.5 kg, inertia Ixx = Iyy = 0.029125 kg m², Izz = 0.055225 kg m² (iris.sdf base_link).
- rotor positions x = ±0.13 m, y = ±0.22 m (front) / ±0.20 m (rear) (iris.sdf rotor joints).
- motorConstant 5.84e-6 N/(rad/s)², maxRotVelocity 1100 rad/s → 7.07 N per rotor at full
  command (thrust-to-weight 1.92).
- momentConstant 0.06 m: yaw reaction torque = 0.06 m × rotor thrust.
- timeConstantUp 0.0125 s, timeConstantDown 0.025 s: first-order motor lag.
- Drag: linear 0.25 N/(m/s) (iris.sdf rotorDragCoefficient 8.06428e-5 N/(m/s)/(rad/s) × the
  ~794 rad/s hover rotor speed, summed over four rotors) and quadratic 0.01 N/(m/s)² for the
  body (½ρC_dA with C_dA ≈ 0.016 m², an assumption); rotational damping 0.025 N m/(rad/s)
  per axis (PX4 SIH's SIH_KDW default).

Controller defaults follow PX4's multicopter parameters (v1.14 defaults in brackets) where
the structure is the same, and are retuned where the airframe needs it; every retuned
value says so.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body quadrotor in X configuration (body FRD, PX4 motor order).

    Rotor i sits at (rotor_x_m[i], rotor_y_m[i]) in body FRD and spins clockwise seen from
    above when rotor_spin_cw[i] is true. PX4 quad-X order: 1 front right (CCW), 2 rear left
    (CCW), 3 front left (CW), 4 rear right (CW). Rotor thrust is k·ω², saturating at the
    maximum rotor speed; its reaction torque is rotor_torque_per_thrust_m × thrust. The
    first-order lag acts on thrust (up and down time constants differ, as in Gazebo's motor
    model, which lags rotor speed: the same to first order about hover).
    """

    mass_kg: float = 1.5
    inertia_xx_kg_m2: float = 0.029125
    inertia_yy_kg_m2: float = 0.029125
    inertia_zz_kg_m2: float = 0.055225
    rotor_x_m: tuple[float, float, float, float] = (0.13, -0.13, 0.13, -0.13)
    rotor_y_m: tuple[float, float, float, float] = (0.22, -0.20, -0.22, 0.20)
    rotor_spin_cw: tuple[bool, bool, bool, bool] = (False, False, True, True)
    rotor_thrust_coefficient_n_per_rad2_s2: float = 5.84e-6
    rotor_speed_max_rad_s: float = 1100.0
    rotor_torque_per_thrust_m: float = 0.06
    motor_time_constant_up_s: float = 0.0125
    motor_time_constant_down_s: float = 0.025
    drag_linear_n_per_m_s: float = 0.25
    drag_quadratic_n_per_m2_s2: float = 0.01
    rotational_damping_n_m_per_rad_s: float = 0.025
    gravity_m_s2: float = GRAVITY_M_S2
    crash_speed_m_s: float = 3.0
    crash_tilt_deg: float = 60.0

    @property
    def rotor_thrust_max_n(self) -> float:
        """Thrust of one rotor at full speed (saturation), N."""
        return self.rotor_thrust_coefficient_n_per_rad2_s2 * self.rotor_speed_max_rad_s**2

    @property
    def hover_thrust_fraction(self) -> float:
        """Collective command (0..1 of all rotors at full thrust) that balances weight."""
        return self.mass_kg * self.gravity_m_s2 / (4.0 * self.rotor_thrust_max_n)


@dataclass(frozen=True)
class ControllerParams:
    """PX4-style cascade gains, loop rates and limits.

    Position/velocity loop in m/s per m and m/s² per m/s (PX4 MPC_*_ACC parameters), the
    attitude loop in rad/s per rad, the rate loop in normalised torque per rad/s (PX4
    MC_*RATE_*): a normalised torque of 1 moves the rotors ±1/√2 of full thrust.
    Loop rates must divide the physics rate.
    """

    position_rate_hz: float = 100.0
    attitude_rate_hz: float = 250.0
    rate_rate_hz: float = 500.0
    # position P [MPC_XY_P 0.95, MPC_Z_P 1.0]
    xy_p: float = 0.95
    z_p: float = 1.0
    # velocity PID [MPC_XY_VEL_P/I/D_ACC 1.8/0.4/0.2, MPC_Z_VEL_P/I/D_ACC 4.0/2.0/0.0]
    xy_vel_p: float = 1.8
    xy_vel_i: float = 0.4
    xy_vel_d: float = 0.2
    z_vel_p: float = 4.0
    z_vel_i: float = 2.0
    z_vel_d: float = 0.0
    # fraction of the airframe's known drag at the velocity setpoint fed forward (not in PX4;
    # without it drag at 8 m/s costs ~1 m/s of velocity error)
    drag_feedforward: float = 1.0
    # fraction of the attitude setpoint's rate of change fed forward to the rate loop (not in
    # PX4; removes the attitude loop's lag behind a turning thrust vector)
    attitude_rate_feedforward: float = 1.0
    # velocity-derivative low-pass [MPC_VELD_LP 5 Hz]
    vel_derivative_cutoff_hz: float = 5.0
    # thrust limits, normalised [MPC_THR_MIN 0.12, MPC_THR_MAX 1.0, MPC_THR_XY_MARG 0.3]
    thrust_min: float = 0.12
    thrust_max: float = 1.0
    thrust_xy_margin: float = 0.3
    # limits [MPC_TILTMAX_AIR 45°, MPC_XY_VEL_MAX 12, MPC_Z_VEL_MAX_UP 3, MPC_Z_VEL_MAX_DN 1.5]
    tilt_max_deg: float = 45.0
    horizontal_speed_max_m_s: float = 12.0
    up_speed_max_m_s: float = 3.0
    down_speed_max_m_s: float = 1.5
    # attitude P [MC_ROLL_P 6.5, MC_PITCH_P 6.5, MC_YAW_P 2.8, MC_YAW_WEIGHT 0.4]
    roll_p: float = 6.5
    pitch_p: float = 6.5
    yaw_p: float = 2.8
    yaw_weight: float = 0.4
    # rate limits [MC_ROLLRATE_MAX 220°/s, MC_PITCHRATE_MAX 220°/s, MC_YAWRATE_MAX 200°/s]
    roll_rate_max_deg_s: float = 220.0
    pitch_rate_max_deg_s: float = 220.0
    yaw_rate_max_deg_s: float = 200.0
    # rate PID [MC_ROLLRATE_P/I/D 0.15/0.2/0.003, MC_YAWRATE_P/I/D 0.2/0.1/0.0, MC_RR_INT_LIM 0.3]
    roll_rate_p: float = 0.15
    roll_rate_i: float = 0.2
    roll_rate_d: float = 0.003
    pitch_rate_p: float = 0.15
    pitch_rate_i: float = 0.2
    pitch_rate_d: float = 0.003
    yaw_rate_p: float = 0.2
    yaw_rate_i: float = 0.1
    yaw_rate_d: float = 0.0
    rate_integral_limit: float = 0.3
    # rate-derivative low-pass on the differentiated gyro [IMU_DGYRO_CUTOFF 30 Hz]
    rate_derivative_cutoff_hz: float = 30.0

    @property
    def tilt_max_rad(self) -> float:
        return math.radians(self.tilt_max_deg)


# PX4 parameter name → ControllerParams field (same units: m/s, m/s², deg, deg/s, normalised)
PX4_PARAMETER_FIELDS: dict[str, str] = {
    "MPC_XY_P": "xy_p",
    "MPC_Z_P": "z_p",
    "MPC_XY_VEL_P_ACC": "xy_vel_p",
    "MPC_XY_VEL_I_ACC": "xy_vel_i",
    "MPC_XY_VEL_D_ACC": "xy_vel_d",
    "MPC_Z_VEL_P_ACC": "z_vel_p",
    "MPC_Z_VEL_I_ACC": "z_vel_i",
    "MPC_Z_VEL_D_ACC": "z_vel_d",
    "MPC_VELD_LP": "vel_derivative_cutoff_hz",
    "MPC_THR_MIN": "thrust_min",
    "MPC_THR_MAX": "thrust_max",
    "MPC_THR_XY_MARG": "thrust_xy_margin",
    "MPC_TILTMAX_AIR": "tilt_max_deg",
    "MPC_XY_VEL_MAX": "horizontal_speed_max_m_s",
    "MPC_Z_VEL_MAX_UP": "up_speed_max_m_s",
    "MPC_Z_VEL_MAX_DN": "down_speed_max_m_s",
    "MC_ROLL_P": "roll_p",
    "MC_PITCH_P": "pitch_p",
    "MC_YAW_P": "yaw_p",
    "MC_YAW_WEIGHT": "yaw_weight",
    "MC_ROLLRATE_MAX": "roll_rate_max_deg_s",
    "MC_PITCHRATE_MAX": "pitch_rate_max_deg_s",
    "MC_YAWRATE_MAX": "yaw_rate_max_deg_s",
    "MC_ROLLRATE_P": "roll_rate_p",
    "MC_ROLLRATE_I": "roll_rate_i",
    "MC_ROLLRATE_D": "roll_rate_d",
    "MC_PITCHRATE_P": "pitch_rate_p",
    "MC_PITCHRATE_I": "pitch_rate_i",
    "MC_PITCHRATE_D": "pitch_rate_d",
    "MC_YAWRATE_P": "yaw_rate_p",
    "MC_YAWRATE_I": "yaw_rate_i",
    "MC_YAWRATE_D": "yaw_rate_d",
    "MC_RR_INT_LIM": "rate_integral_limit",
    "IMU_DGYRO_CUTOFF": "rate_derivative_cutoff_hz",
}


def controller_params_from_px4(px4: dict[str, float], base: ControllerParams | None = None) -> ControllerParams:
    """ControllerParams with the PX4 parameters given (names as in PX4); others from base.

    Unknown names raise KeyError so a typo is not silently ignored.
    """
    changes = {PX4_PARAMETER_FIELDS[name]: float(value) for name, value in px4.items()}
    return dataclasses.replace(base or ControllerParams(), **changes)

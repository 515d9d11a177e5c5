"""Value types of the simulator facade: setpoints in, state snapshots and status out."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

_NAN = float("nan")
_NAN3 = (_NAN, _NAN, _NAN)
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Setpoint:
    """Offboard setpoint (NED, SI units); NaN = not given, as in PX4's trajectory_setpoint."""

    position_ned_m: Vec3 = _NAN3
    velocity_ned_m_s: Vec3 = _NAN3
    acceleration_ned_m_s2: Vec3 = _NAN3
    yaw_rad: float = _NAN
    yaw_rate_rad_s: float = _NAN


@dataclass(frozen=True)
class VehicleState:
    """Snapshot of the vehicle (true state, plus noise when the simulator has noise set)."""

    time_s: float
    position_ned_m: Vec3
    velocity_ned_m_s: Vec3
    acceleration_ned_m_s2: Vec3
    attitude_wxyz: tuple[float, float, float, float]  # body FRD → NED
    body_rates_frd_rad_s: Vec3
    landed: bool
    armed: bool
    motor_thrust_n: tuple[float, float, float, float]


class SimStatus(Enum):
    RUNNING = "running"
    COMPLETED = "completed"
    CRASHED = "crashed"
    DIVERGED = "diverged"


@dataclass(frozen=True)
class StateNoise:
    """Gaussian noise added to the reported state (not to what the controller sees)."""

    position_std_m: float = 0.0
    velocity_std_m_s: float = 0.0

"""simulate(): fly a setpoint function for a duration and record the history."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from sitl.core.params import ControllerParams, VehicleParams
from sitl.core.simulator import Simulator
from sitl.core.types import Setpoint, SimStatus, StateNoise, Vec3
from sitl.core.wind import WindParams


@dataclass(frozen=True)
class SimResult:
    """Recorded history: N samples at the record rate (true state, no noise)."""

    time_s: np.ndarray  # (N,)
    position_ned_m: np.ndarray  # (N, 3)
    velocity_ned_m_s: np.ndarray  # (N, 3)
    attitude_wxyz: np.ndarray  # (N, 4)
    status: SimStatus
    acceleration_ned_m_s2: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3)
    body_rates_frd_rad_s: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (N, 3)
    motor_thrust_n: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))  # (N, 4)
    landed: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))  # (N,)


def simulate(
    setpoint_at: Callable[[float], Setpoint],
    duration_s: float,
    *,
    params: VehicleParams | None = None,
    controller: ControllerParams | None = None,
    wind: WindParams | None = None,
    seed: int = 0,
    rate_hz: float = 1000.0,
    initial_position_ned_m: Vec3 = (0.0, 0.0, 0.0),
    initial_yaw_rad: float = 0.0,
    hovering: bool = False,
    noise: StateNoise | None = None,
    setpoint_rate_hz: float = 100.0,
    record_rate_hz: float = 100.0,
    simulator: Simulator | None = None,
) -> SimResult:
    """Fly ``setpoint_at(t_s)`` (sampled at setpoint_rate_hz) for duration_s, armed.

    Stops early when the vehicle crashes or the state diverges; the status says which.
    Pass ``simulator`` to continue an existing one (the other construction arguments are
    then ignored).
    """
    sim = simulator or Simulator(
        params, controller, wind, seed, rate_hz, initial_position_ned_m, initial_yaw_rad,
        noise=noise, hovering=hovering,
    )
    sim.arm()
    rate = sim.rate_hz
    total = int(round(duration_s * rate))
    sp_div = max(1, int(round(rate / setpoint_rate_hz)))
    rec_div = max(1, int(round(rate / record_rate_hz)))
    t0_steps = sim._steps
    rows: list[tuple] = []
    v = sim.vehicle

    def record() -> None:
        rows.append((sim.time_s, v.pn, v.pe, v.pd, v.vn, v.ve, v.vd, v.qw, v.qx, v.qy, v.qz,
                     v.an, v.ae, v.ad, v.wx, v.wy, v.wz, *v.thrust_n, v.landed))

    done = 0
    record()
    while done < total and sim.status is SimStatus.RUNNING:
        if done % sp_div == 0:
            sim.set_setpoint(setpoint_at(sim.time_s))
        nxt = min(total, (done // sp_div + 1) * sp_div, (done // rec_div + 1) * rec_div)
        sim.step(nxt - done)
        done = sim._steps - t0_steps
        if done % rec_div == 0:
            record()
    if rows[-1][0] != sim.time_s:
        record()  # the end is always in the history
    status = SimStatus.COMPLETED if sim.status is SimStatus.RUNNING else sim.status
    a = np.array(rows, dtype=float)
    return SimResult(
        time_s=a[:, 0],
        position_ned_m=a[:, 1:4],
        velocity_ned_m_s=a[:, 4:7],
        attitude_wxyz=a[:, 7:11],
        status=status,
        acceleration_ned_m_s2=a[:, 11:14],
        body_rates_frd_rad_s=a[:, 14:17],
        motor_thrust_n=a[:, 17:21],
        landed=a[:, 21].astype(bool),
    )

"""Facade of the simulator core: one vehicle, its PX4-style controller and the wind.

>>> sim = Simulator()
>>> sim.arm()
>>> sim.set_setpoint(Setpoint(position_ned_m=(0.0, 0.0, -5.0)))  # accepted
True
>>> sim.run_for(6.0)
>>> round(sim.state.position_ned_m[2], 1)
-5.0

Everything runs on simulated time at a fixed physics step (1 kHz by default), so the same
seed and inputs give the same trajectory bit for bit. Setpoints follow PX4 offboard
semantics: NaN components are not controlled (see :mod:`sitl.core.position_control`).
"""

from sitl.core.params import ControllerParams, VehicleParams
from sitl.core.run import SimResult, simulate
from sitl.core.simulator import Simulator
from sitl.core.types import Setpoint, SimStatus, StateNoise, VehicleState
from sitl.core.wind import WindParams

__all__ = [
    "ControllerParams",
    "Setpoint",
    "SimResult",
    "SimStatus",
    "Simulator",
    "StateNoise",
    "VehicleParams",
    "VehicleState",
    "WindParams",
    "simulate",
]

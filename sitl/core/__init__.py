"""In-process quadrotor core: rigid-body dynamics, PX4-style cascade controller, wind.

Pure stepping code in plain floats (no sockets, no MAVLink). The facade for other
parts of ``sitl`` is :mod:`sitl.core.sim`.
"""

from sitl.core.sim import SimResult, SimStatus, Setpoint, Simulator, VehicleState, simulate

__all__ = ["SimResult", "SimStatus", "Setpoint", "Simulator", "VehicleState", "simulate"]

"""The ArduPilot Copter 4.x personality of the simulator.

It uses the vehicle machinery of sitl.vehicle (transport, signing, telemetry scheduling,
parameter store, mission store and protocol) and the flight behaviours of sitl.px4, and
declares what differs on ArduPilot: Copter's modes and HEARTBEAT identity (modes.py), its
parameters in ArduPilot units (params.py), GUIDED's SET_POSITION_TARGET rules (guided.py),
item-0-is-home mission semantics (mission.py) and the command handlers (copter.py).
Select it with `SitlConfig(autopilot="ardupilot")` or `python -m sitl --autopilot ardupilot`.
"""

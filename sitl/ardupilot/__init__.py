"""The ArduPilot Copter 4.x personality of the simulator.

It uses the vehicle machinery of sitl.vehicle (transport, signing, telemetry scheduling,
parameter store, mission store and protocol) and the shared flight behaviours of
sitl.vehicle.flight, and declares what is ArduPilot's: Copter's modes and HEARTBEAT identity
(modes.py), its parameters in ArduPilot units (params.py) and the shared tuning read from
them (tuning.py), GUIDED's SET_POSITION_TARGET rules (guided.py),
item-0-is-home mission semantics (mission.py) and the command handlers (copter.py). It imports nothing of sitl.px4.
Select it with `SitlConfig(autopilot="ardupilot")` or `python -m sitl --autopilot ardupilot`.
"""

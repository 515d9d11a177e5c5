"""sitl: a MAVLink quadrotor simulator that stands in for a PX4 or an ArduPilot Copter autopilot.

core/ is the physics and control cascade; vehicle/ what every autopilot has (transport,
signing, telemetry, parameter and mission stores, the server loop); px4/ and ardupilot/ the
personalities, chosen by name in personalities.py; server.Sitl the server with that choice made.
It never imports mavplan: the planner and the simulator meet only on the wire.
"""

"""sitl: a MAVLink quadrotor simulator that stands in for a PX4 autopilot.

It never imports mavplan: the planner and the simulator meet only on the wire.
"""

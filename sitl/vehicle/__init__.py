"""What every simulated autopilot has, whatever its personality: the transport and MAVLink
signing, telemetry scheduling, the parameter store, the mission store and protocol, the
battery, geodesy, the fleet router and the server loop (sitl.vehicle.server.Server), and the
flight behaviours every multicopter personality flies (sitl.vehicle.flight).

It imports neither sitl.px4 nor sitl.ardupilot: sitl.personalities picks one by name, and
sitl.server.Sitl is the server with that choice made.
"""

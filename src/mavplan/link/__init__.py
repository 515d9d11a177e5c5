"""The only place that speaks MAVLink for the planner: transports, session, commands,
mission protocol, setpoint streaming, per-autopilot behaviour."""

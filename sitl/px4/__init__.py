"""The PX4 personality of the simulator: PX4's main/sub modes (modes.py), its parameters
(params.py, param_defaults.py) and the shared tuning read from them (tuning.py, MPC_*),
Commander's and the navigator's command handling (commands.py), its failsafes (failsafe.py),
what its geofence says (geofence.py, GF_*), offboard setpoints (offboard.py), manual
(position) flight (manual.py) and orbit (orbit.py), on the shared multicopter of
sitl.vehicle.flight (autopilot.py). It imports nothing of sitl.ardupilot.
Select it with `SitlConfig(autopilot="px4")` (the default) or `python -m sitl --autopilot px4`.
"""

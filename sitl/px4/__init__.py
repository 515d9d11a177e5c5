"""The PX4 personality of the simulator: PX4's main/sub modes (modes.py), its parameters
(params.py, param_defaults.py), Commander's and the navigator's command handling
(commands.py), failsafes (failsafe.py), geofence (GF_*), offboard, manual (position) flight,
orbit, mission execution (mission_exec.py) and the flight behaviours they share
(navigator.py, MPC_* limits), all on the shared vehicle of sitl.vehicle (autopilot.py).
Select it with `SitlConfig(autopilot="px4")` (the default) or `python -m sitl --autopilot px4`.
"""

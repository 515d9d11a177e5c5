"""Bounds that library modules enforce and the command line shows in `--help`, in a module
of their own so that building the parser loads no numpy."""

# mavplan.densify (upload --densify --tolerance)
MIN_TOLERANCE_M = 0.01     # MISSION_ITEM_INT stores lat/lon in 1e-7 degrees, about 1 cm
MAX_TOLERANCE_M = 1000.0
MAX_POINTS = 10_000        # waypoints: far above what autopilots store, and a bound on the work

# mavplan.tlog.replay (replay --max-gap)
MAX_GAP_S = 10.0           # log seconds: a longer forward gap of the log clock is replayed as this

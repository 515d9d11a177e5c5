"""mavplan: MAVLink ground-station mission planner.

Compiles waypoint missions into smooth quintic trajectories with closed-form optimal
acceleration laws, uploads and flies them over MAVLink, and records and analyses tlogs.
"""

__version__ = "0.1.0"

"""Pure trajectory maths: quintic segments, junction derivatives, time allocation,
exact limit checks, per-segment local frames and the closed-form optimal law.

numpy and scipy only; no files, sockets or MAVLink; vectorised over segments.
The compiler's entry point is `build_trajectory` (see `mavplan.trajectory.build`).
"""

from mavplan.trajectory.build import (DEFAULT_JERK_WEIGHT_S2, LimitPeak, TrajectoryReport,
                                      build_trajectory)
from mavplan.trajectory.junctions import bisector_velocities

__all__ = ["DEFAULT_JERK_WEIGHT_S2", "LimitPeak", "TrajectoryReport", "bisector_velocities",
           "build_trajectory"]

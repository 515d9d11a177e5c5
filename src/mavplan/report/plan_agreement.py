"""Whether a plan given to `report --plan` is this flight's: refused, or warned about, in one line.

A plan compared with another flight's log gives figures that mean nothing (a tracking error
of thousands of kilometres). Two checks, each a refusal (InputError naming the plan file) or
a one-line warning kept in the report:
- home: the plan's home against the log's (HOME_POSITION, else the first GPS fix). Beyond
  HOME_REFUSE_M it is another site: refused. Beyond HOME_WARN_M (the distance `fly` accepts
  between the vehicle and the plan's home by default) it is warned about.
- overlap, once the flight is aligned with the plan: no flown sample within the plan's time
  span, or a flight that stays far from the plan (median distance beyond FAR_M), is refused;
  a flight covering less than MIN_COVERAGE of the plan's duration is warned about, and so is
  a log without any flown track (nothing to compare, nothing to contradict the plan).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mavplan.errors import InputError
from mavplan.mission.geodesy import ground_distance_m
from mavplan.report.flight import Flight

HOME_WARN_M = 10.0
HOME_REFUSE_M = 1000.0
FAR_M = 100.0
MIN_COVERAGE = 0.5


def check_home(flight: Flight, plan: Any, plan_path: str | Path | None) -> list[str]:
    """Warnings (at most one) about the plan's home against the log's; InputError if the
    plan is for another site. Nothing to check when the log has no geodetic track."""
    origin = flight.track.origin
    if origin is None:
        return []
    lat, lon, _alt = origin
    distance = ground_distance_m(lat, lon, plan.home)
    where = f"the log's home ({lat:.6f}, {lon:.6f})"
    if distance > HOME_REFUSE_M:
        raise InputError(plan_path, f"not this flight's plan: its home is "
                         f"{_distance_text(distance)} from {where}")
    if distance > HOME_WARN_M:
        return [f"the plan's home is {distance:.0f} m from {where}"]
    return []


def check_overlap(comparison: Any, plan_path: str | Path | None) -> list[str]:
    """Warnings (at most one) about how much of the plan the flight covers; InputError if
    it does not overlap the plan at all or stays far from it."""
    t = comparison.plan_t_s
    duration = comparison.duration_s
    if comparison.alignment.startswith("none"):
        return ["the log has no flown track to compare with the plan"]
    if t.size == 0:
        raise InputError(plan_path, f"not this flight's plan: no flown position within its "
                         f"{duration:.1f} s ({comparison.alignment})")
    median = float(np.median(comparison.error_m))
    if median > FAR_M:
        raise InputError(plan_path, f"not this flight's plan: the flight stays "
                         f"{_distance_text(median)} from it (median)")
    coverage = float(t.max() - t.min()) / duration if duration > 0 else 1.0
    if coverage < MIN_COVERAGE:
        return [f"the log covers only {coverage:.0%} of the plan's {duration:.1f} s"]
    return []


def _distance_text(metres: float) -> str:
    return f"{metres / 1000:.1f} km" if metres >= 10_000 else f"{metres:.0f} m"

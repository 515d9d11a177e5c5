"""Acceptance: a plan flown against the simulator with its geofence uploaded breaches the
fence when the trajectory crosses it, and the simulator says so the way PX4 does.

Today's compiler does not certify clearance to fences: its trajectory for PX4's
geofence-avoidance sample mission cuts 10.6 m into the 111.05 m exclusion circle for ~18 s.
The other half ("the certified plan does not breach") is `fly_with_fence` called with the
certified plan, asserting `not flight.breached` and a completed flight.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from fence_flight import AUTO_LOITER, OFFBOARD, exclusion_circles_ned, first_entry_s, fly_with_fence

from mavplan.compiler import compile_file

GEOFENCE_PLAN = Path("missions") / "qgc" / "px4_multicopter_mission_geofence_avoid.plan"
CRITICAL = 2


def test_uncertified_plan_breaches_the_exclusion_circle(testdata: Path, tmp_path: Path) -> None:
    plan = compile_file(testdata / GEOFENCE_PLAN)
    [circle] = exclusion_circles_ned(plan)
    entry_s = first_entry_s(plan, circle)
    assert entry_s == pytest.approx(75.7, abs=0.2)   # the compiler's plan enters the circle here
    flight = fly_with_fence(plan, tmp_path)
    summary = flight.summary
    print(f"\n{plan.name}: {summary.headline}; wall {summary.wall_duration_s:.1f} s")
    assert flight.fence_upload.mission_type == 1 and flight.fence_upload.item_count == len(plan.fence)
    assert flight.fence_upload.verified
    # the vehicle reported the breach as PX4 does, switched to Hold, and fly stopped streaming
    [breach] = flight.breach_texts
    assert (breach.severity, breach.text) == (CRITICAL, "Geofence: approaching or outside geofence")
    assert [(t.severity, t.text) for t in flight.texts if t.text.startswith("Failsafe")] == \
        [(CRITICAL, "Failsafe activated\t")]
    assert flight.held_after_offboard and flight.modes[-1] == AUTO_LOITER
    assert OFFBOARD in flight.modes
    assert summary.outcome == "failsafe"
    assert "Geofence: approaching or outside geofence" in summary.failsafes
    # found within one 200 ms check of the plan's entry (tracking lag ≤ 0.3 s), right at the edge
    breach_s = flight.breach_plan_time_s()
    north, east, radius = circle
    depth_m = radius - ((breach.position_ned_m[0] - north) ** 2 + (breach.position_ned_m[1] - east) ** 2) ** 0.5
    print(f"  breach reported at plan t = {breach_s:.2f} s (plan enters at {entry_s:.2f} s), "
          f"{depth_m:.2f} m inside the circle")
    assert entry_s - 0.1 <= breach_s <= entry_s + 0.5
    assert -0.4 < depth_m < 2.0

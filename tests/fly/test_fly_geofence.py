"""Acceptance: the uncertified plan breaches and the certified one does not.

PX4's geofence-avoidance sample mission, compiled with its fences ignored (the smooth curve
the compiler made before it certified plans), cuts 10.6 m into the 111.05 m exclusion circle
for ~18 s; flown against the simulator with the fence uploaded, the vehicle reports the breach
the way PX4 does and holds. The same mission compiled as `mavplan compile` does (certified,
repaired) flies to its end with no breach, and `report --plan` shows the flown track's
clearance to every fence. Both end in hold: the mission's RTL return, which the vehicle flies
straight home by itself, crosses the zones (the compiler warns of it), and is not the plan.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from fence_flight import AUTO_LOITER, OFFBOARD, exclusion_circles_ned, first_entry_s, fly_with_fence

from mavplan.compiler import compile_mission
from mavplan.mission.airspace import Airspace
from mavplan.mission.loader import load_mission
from mavplan.mission.model import EndAction
from mavplan.plan import save_plan
from mavplan.report.build import build_report

GEOFENCE_PLAN = Path("missions") / "qgc" / "px4_multicopter_mission_geofence_avoid.plan"
CRITICAL = 2
# The test is about fences: a 5 s offboard-loss timeout (0.5 s of wall time at 10x) keeps a
# loaded machine's scheduling pauses from ending the flight as a lost link.
SLACK = {"COM_OF_LOSS_T": 5.0}


def _mission(testdata: Path):
    return dataclasses.replace(load_mission(testdata / GEOFENCE_PLAN), end_action=EndAction.HOLD)


def test_uncertified_plan_breaches_the_exclusion_circle(testdata: Path, tmp_path: Path) -> None:
    # Fences still uploaded (mission.fence), but not given to the compiler, corridors open.
    mission = dataclasses.replace(_mission(testdata), airspace=Airspace(), corridor_m=1e4,
                                  corridor_vertical_m=1e4)
    plan = compile_mission(mission)
    assert plan.fence and plan.certificate.repairs == ()
    [circle] = exclusion_circles_ned(plan)
    entry_s = first_entry_s(plan, circle)
    assert entry_s == pytest.approx(75.7, abs=0.2)   # the compiler's plan enters the circle here
    flight = fly_with_fence(plan, tmp_path, params=SLACK)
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
    assert entry_s - 0.3 <= breach_s <= entry_s + 0.5  # PX4's sphere is 0.3 % short east
    assert -0.4 < depth_m < 2.0


def test_certified_plan_flies_clear_of_every_fence(testdata: Path, tmp_path: Path) -> None:
    plan = compile_mission(_mission(testdata))
    assert plan.certificate.ok and plan.certificate.repairs
    [circle] = exclusion_circles_ned(plan)
    assert first_entry_s(plan, circle) != first_entry_s(plan, circle)  # NaN: never enters
    flight = fly_with_fence(plan, tmp_path, params=SLACK)
    summary = flight.summary
    print(f"\n{plan.name} (certified): {summary.headline}; wall {summary.wall_duration_s:.1f} s")
    assert not flight.breached, flight.breach_texts
    assert summary.completed and not summary.failsafes
    assert OFFBOARD in flight.modes and not any(t.text.startswith("Failsafe") for t in flight.texts)
    # report --plan: how close the flown track came to each fence, beside the certificate.
    plan_path = save_plan(plan, tmp_path / "certified.mavplan.json")
    report = build_report(tmp_path / f"{plan.name}-fence.tlog", tmp_path / "report", plan_path,
                          plots_wanted=False)
    fences = {f["fence"]: f for f in report["plan"]["fences"]}
    assert set(fences) == {f.label for f in plan.certificate.fences}
    for f in plan.certificate.fences:
        flown = fences[f.label]
        assert flown["certified_clearance_m"] == pytest.approx(f.clearance_m)
        # The flown track keeps the clearance the plan was certified for, less tracking error.
        assert flown["flown_clearance_m"] > f.clearance_m - 0.5 > 0

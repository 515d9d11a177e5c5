"""Fleet file → FleetPlan: every mission compiled, one frame, a start schedule and the exact
separation certificate of every pair.

Each mission is compiled by `compiler.compile_mission` (so each plan is certified against its
own fences and limits); the same mission file flown by several vehicles is compiled once. The
fleet's frame is the local NED frame of the first vehicle's home (`fleet.frame`); fleet time 0
is the fleet's start, and vehicle i's plan starts at its `start_s`.

Assumption of the certificate: before its start a vehicle is at its plan's first point (the
take-off point above its home, which it holds from take-off until its plan starts) and after
its end at its plan's last point. An end action `land` or `rtl` is flown by the autopilot after
the plan and is not covered (the compile report warns).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mavplan.errors import InfeasibleError
from mavplan.fleet.frame import VehicleFrame, vehicle_frame
from mavplan.fleet.schedule import (FleetConflict, PairSeparations, SeparationRule,
                                    certify_pairs, fleet_tracks, schedule_starts)
from mavplan.fleet.yaml_format import FleetSpec
from mavplan.mission.model import EndAction, GeodeticPoint
from mavplan.plan import Plan
from mavplan.trajectory.fence_pruning import track_boxes
from mavplan.trajectory.quintic import local_to_tau
from mavplan.trajectory.separation import Tracks

FloatArray = NDArray[np.float64]
CLOSE_FACTOR = 2.0  # a pair closer than this × separation_m is "close" (report, plot)


@dataclass(frozen=True, eq=False)
class FleetVehicle:
    """One vehicle: its MAVLink system id, mission file, plan (in its own home's frame), the
    map of that frame into the fleet's, the requested start and the scheduled one (fleet
    time, s; scheduled − requested is the delay the compiler added)."""

    system_id: int
    mission: str
    plan: Plan
    frame: VehicleFrame
    requested_start_s: float
    start_s: float

    @property
    def added_delay_s(self) -> float:
        return self.start_s - self.requested_start_s

    @property
    def end_s(self) -> float:
        return self.start_s + self.plan.duration_s


@dataclass(frozen=True, eq=False)
class FleetPlan:
    """A compiled fleet. `origin`: the fleet frame's origin (the first vehicle's home);
    `separations`: the certificate of every pair i < j (vehicle indices in `vehicles`)."""

    name: str
    source: str | None
    origin: GeodeticPoint
    rule: SeparationRule
    on_conflict: str
    max_delay_s: float
    vehicles: tuple[FleetVehicle, ...]
    separations: PairSeparations

    def tracks(self, starts_s: Sequence[float] | None = None) -> Tracks:
        """Every vehicle's track in the fleet frame and time (`separation.Tracks`), at the
        scheduled starts or at `starts_s` `(N,)`."""
        return fleet_tracks(*fleet_arrays(self.vehicles)[:2],
                            [v.start_s for v in self.vehicles] if starts_s is None
                            else starts_s)

    def close_pairs(self) -> NDArray[np.intp]:
        """Indices into `separations` of the pairs closer than CLOSE_FACTOR × separation_m,
        closest first."""
        sep = self.separations
        close = np.flatnonzero(sep.horizontal_m < CLOSE_FACTOR * self.rule.horizontal_m)
        return close[np.argsort(sep.horizontal_m[close], kind="stable")]

    def warnings(self) -> list[str]:
        return [f"system {v.system_id} ends with {EndAction(v.plan.end_action).value}: its "
                "flight after the plan is the autopilot's and is not covered by the "
                "separation certificate" for v in self.vehicles
                if EndAction(v.plan.end_action) is not EndAction.HOLD]


def fleet_arrays(vehicles: Sequence[FleetVehicle]
                 ) -> tuple[list[FloatArray], list[FloatArray], FloatArray]:
    """Per vehicle: τ-coefficients in the fleet frame, plan breakpoints; residuals `(N,)`."""
    taus, breaks = [], []
    for v in vehicles:
        trajectory = v.plan.trajectory
        taus.append(v.frame.tau_coefficients(local_to_tau(trajectory.coefficients,
                                                          trajectory.durations_s)))
        breaks.append(trajectory.breakpoints_s)
    return taus, breaks, np.array([v.frame.residual_m for v in vehicles])


def frame_of(plan: Plan, origin: GeodeticPoint) -> VehicleFrame:
    """The map of `plan`'s home frame into the frame of `origin` (`fleet.frame`)."""
    boxes = track_boxes(local_to_tau(plan.trajectory.coefficients, plan.trajectory.durations_s))
    return vehicle_frame(plan.home, origin, plan.waypoints_ned_m, boxes.lo.min(axis=0)[:2],
                         boxes.hi.max(axis=0)[:2])


def compile_fleet(spec: FleetSpec) -> FleetPlan:
    """Compile every mission of `spec`, schedule the starts and certify every pair.

    Raises the missions' own errors (InputError, InfeasibleError naming the mission file), and
    InfeasibleError naming the fleet file, the two system ids, the time and the distances when
    a conflict is refused (`on_conflict: refuse`) or no delay up to `max_delay_s` resolves it.
    """
    from mavplan.compiler import compile_mission
    from mavplan.mission.loader import load_mission

    compiled: dict[Path, Plan] = {}
    for vehicle in spec.vehicles:
        key = vehicle.mission_path.resolve()
        if key not in compiled:
            compiled[key] = compile_mission(load_mission(vehicle.mission_path))
    plans = [compiled[v.mission_path.resolve()] for v in spec.vehicles]
    origin = plans[0].home
    frames = {key: frame_of(plan, origin) for key, plan in compiled.items()}
    requested = np.array([v.start_delay_s for v in spec.vehicles])
    drafts = tuple(FleetVehicle(v.system_id, str(v.mission_path), plan,
                                frames[v.mission_path.resolve()], float(start), float(start))
                   for v, plan, start in zip(spec.vehicles, plans, requested))
    taus, breaks, residual = fleet_arrays(drafts)
    rule = SeparationRule(spec.separation_m, spec.separation_vertical_m)
    try:
        starts = schedule_starts(taus, breaks, requested, residual, rule,
                                 spec.on_conflict == "delay", spec.max_delay_s)
    except FleetConflict as conflict:
        raise InfeasibleError(_conflict_text(conflict, drafts, rule),
                              source=spec.source_path) from None
    vehicles = tuple(FleetVehicle(d.system_id, d.mission, d.plan, d.frame,
                                  d.requested_start_s, float(s))
                     for d, s in zip(drafts, starts))
    separations = certify_pairs(taus, breaks, starts, residual, rule)
    remaining = separations.conflicts()
    if remaining.size:  # the schedule checked every pair; this is the independent re-check
        a, b = (int(i) for i in separations.pairs[remaining[0]])
        raise InfeasibleError(f"internal check failed: systems {vehicles[a].system_id} and "
                              f"{vehicles[b].system_id} conflict after scheduling",
                              source=spec.source_path)
    return FleetPlan(spec.name, str(spec.source_path), origin, rule, spec.on_conflict,
                     spec.max_delay_s, vehicles, separations)


def _conflict_text(conflict: FleetConflict, vehicles: tuple[FleetVehicle, ...],
                   rule: SeparationRule) -> str:
    first, later = (vehicles[i] for i in conflict.pair)
    vertical = (f" and {conflict.vertical_m:.2f} m vertically (separation "
                f"{rule.vertical_m:g} m)" if rule.vertical_m is not None else "")
    what = (f"systems {first.system_id} and {later.system_id} conflict: "
            f"{max(conflict.horizontal_m, 0.0):.2f} m apart horizontally (separation "
            f"{rule.horizontal_m:g} m){vertical} at t = {conflict.time_s:.2f} s")
    if conflict.max_delay_s is None:
        return f"{what} (on_conflict: refuse)"
    return (f"{what}, and no start delay of system {later.system_id} up to "
            f"{conflict.max_delay_s:g} s (fleet.max_delay_s) separates it from the vehicles "
            "that start before it")

"""Fly a compiled plan against the built-in simulator with the plan's geofence uploaded, and
read back from the tlog what the vehicle reported about the fence.

This is the shared half of the acceptance test "the uncertified plan breaches and the certified
one does not": `fly_with_fence(plan, tmp_path)` flies any Plan the same way and returns a
`FenceFlight`; a test asserts `breached` (and where) for one plan, `not breached` for another.
The simulator (`python -m sitl`, a child process at `speed`× real time) enforces the fence as
PX4 does (sitl/vehicle/flight/geofence.py, PX4 wording in sitl/px4/geofence.py): with the default GF_ACTION 2 it switches to AUTO.LOITER
at the breach, mavplan's fly sees the uncommanded mode change and stops streaming.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pymavlink import mavutil

from mavplan.demo import start_sitl, vehicle_params_for
from mavplan.link.flight_summary import FlightSummary
from mavplan.link.fly import FlyOptions, fly_plan
from mavplan.link.mission_client import UploadResult
from mavplan.link.session import Session
from mavplan.link.transfer import upload_source
from mavplan.mission.geodesy import geodetic_to_ned

FENCE = 1
AUTO_LOITER = (3 << 24) | (4 << 16)   # PX4 custom_mode of AUTO.LOITER (Hold)
OFFBOARD = 6 << 16
CIRCLE_EXCLUSION = 5004
BREACH_PREFIX = "Geofence: "          # PX4's health-check lines (geofenceCheck.cpp)


@dataclass(frozen=True)
class VehicleText:
    """One STATUSTEXT from the vehicle; `vehicle_s` is the time of the LOCAL_POSITION_NED just
    before it (STATUSTEXT carries no time), `position_ned_m` that position."""

    severity: int
    text: str
    vehicle_s: float
    position_ned_m: tuple[float, float, float]


@dataclass(frozen=True)
class FenceFlight:
    """What one flight with the fence uploaded showed."""

    summary: FlightSummary
    fence_upload: UploadResult               # mavplan's upload of the fence plan
    texts: tuple[VehicleText, ...]           # every STATUSTEXT from the vehicle, in order
    modes: tuple[int, ...]                   # HEARTBEAT custom_mode at each change, in order

    @property
    def breach_texts(self) -> list[VehicleText]:
        return [t for t in self.texts if t.text.startswith(BREACH_PREFIX)]

    @property
    def breached(self) -> bool:
        """The vehicle reported a geofence breach."""
        return bool(self.breach_texts)

    @property
    def held_after_offboard(self) -> bool:
        """The vehicle went from OFFBOARD to AUTO.LOITER (Hold), which fly never commands."""
        return any(a == OFFBOARD and b == AUTO_LOITER for a, b in zip(self.modes, self.modes[1:]))

    def breach_plan_time_s(self) -> float:
        """Plan time of the first breach report."""
        return self.breach_texts[0].vehicle_s - self.summary.plan_start_vehicle_s


def fly_with_fence(plan: Any, out_dir: Path, *, speed: float = 10.0,
                   params: dict[str, float] | None = None) -> FenceFlight:
    """Start the simulator at the plan's home, upload the plan's fence (mission_type 1) with
    mavplan's upload, fly the plan with mavplan's fly (tlog recorded) and read the tlog."""
    assert plan.fence, f"{plan.name} has no fence to enforce"
    sitl = start_sitl(speed=speed, home=plan.home, params={**vehicle_params_for(plan), **(params or {})})
    tlog = out_dir / f"{plan.name}-fence.tlog"
    try:
        with Session(sitl.url) as session:
            session.wait_vehicle(10.0)
            [uploaded] = upload_source(session, plan, types=(FENCE,))
            summary = fly_plan(session, plan, FlyOptions(tlog_path=tlog))
    finally:
        sitl.stop()
    texts, modes = _read_tlog(tlog)
    return FenceFlight(summary, uploaded, tuple(texts), tuple(modes))


def _read_tlog(path: Path) -> tuple[list[VehicleText], list[int]]:
    """The vehicle's (sysid 1) STATUSTEXT and HEARTBEAT mode changes, with pymavlink."""
    log = mavutil.mavlink_connection(str(path), dialect="common")
    texts: list[VehicleText] = []
    modes: list[int] = []
    last_t, last_p = math.nan, (math.nan, math.nan, math.nan)
    while (m := log.recv_match(type=["STATUSTEXT", "HEARTBEAT", "LOCAL_POSITION_NED"])) is not None:
        if m.get_srcSystem() != 1:
            continue
        kind = m.get_type()
        if kind == "LOCAL_POSITION_NED":
            last_t, last_p = m.time_boot_ms / 1000.0, (m.x, m.y, m.z)
        elif kind == "STATUSTEXT":
            text = m.text if isinstance(m.text, str) else m.text.decode("ascii", "replace")
            texts.append(VehicleText(m.severity, text, last_t, last_p))
        elif not modes or modes[-1] != m.custom_mode:
            modes.append(m.custom_mode)
    return texts, modes


def exclusion_circles_ned(plan: Any) -> list[tuple[float, float, float]]:
    """(north m, east m, radius m) of the plan's exclusion circles, in the plan's frame."""
    circles = []
    for item in plan.fence:
        if item.command == CIRCLE_EXCLUSION:
            north, east, _ = geodetic_to_ned(item.x, item.y, plan.home.alt_m, plan.home)
            circles.append((float(north), float(east), float(item.param1)))
    return circles


def first_entry_s(plan: Any, circle: tuple[float, float, float], step_s: float = 0.01) -> float:
    """Plan time at which the plan's trajectory first enters `circle` (dense sampling), NaN if
    it never does."""
    t = np.arange(0.0, plan.duration_s, step_s)
    p = plan.evaluate(t)
    inside = np.hypot(p[:, 0] - circle[0], p[:, 1] - circle[1]) < circle[2]
    return float(t[np.argmax(inside)]) if inside.any() else math.nan

"""Before `mavplan fly` takes off: telemetry present, vehicle fit and free, where home is.

Each function takes the session (and what it needs of the plan) and either returns what it
found or raises LinkError: PreflightError for a vehicle that should not fly the plan.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.autopilot import Autopilot, FlightMode
from mavplan.link.params import get_param
from mavplan.link.pacing import VehicleClock
from mavplan.mission.geodesy import geodetic_to_ned, ground_distance_m
from mavplan.mission.model import GeodeticPoint

_REQUIRED_SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                     | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_GPS
                     | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
DEFAULT_SETPOINT_TIMEOUT_S = 1.0   # PX4's COM_OF_LOSS_T default, for vehicles that do not say

Warn = Callable[[str], None]


class PreflightError(LinkError):
    """The vehicle is not in a state to fly the plan (and --force was not given)."""


def wait_telemetry(session: Any, clock: VehicleClock, timeout_s: float) -> None:
    """Wait (≤ timeout_s wall) for the messages the flight reads and a measured clock."""
    deadline = time.monotonic() + timeout_s
    needed = ("SYS_STATUS", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "HEARTBEAT")
    while True:
        missing = [t for t in needed if session.latest(t) is None]
        if not missing and clock.ready:
            return
        if time.monotonic() > deadline:
            what = ", ".join(missing) if missing else "enough time stamps"
            raise LinkError(f"vehicle {session.vehicle.system_id} on {session.endpoint} "
                            f"sent no {what} within {timeout_s:g} s")
        time.sleep(0.05)


def _unhealthy_sensors(session: Any) -> int:
    status = session.latest("SYS_STATUS")
    return (_REQUIRED_SENSORS & status.onboard_control_sensors_present
            & status.onboard_control_sensors_enabled & ~status.onboard_control_sensors_health)


def check_vehicle(session: Any, autopilot: Autopilot, plan: Any, *, home_range_m: float,
                  health_deadline_wall_s: float, force: bool, warn: Warn) -> None:
    """Refuse (PreflightError) an unhealthy vehicle, one more than `home_range_m` from the
    plan's home or one already flying a mission; with `force`, only warn. A vehicle that
    just booted gets until `health_deadline_wall_s` (monotonic) for its GPS fix and pre-arm
    checks."""
    problems = []
    while (bad := _unhealthy_sensors(session)) and time.monotonic() < health_deadline_wall_s:
        time.sleep(0.05)
    if bad:
        names = [e.name.replace("MAV_SYS_STATUS_", "") for bit, e in
                 mavlink.enums["MAV_SYS_STATUS_SENSOR"].items() if bit & bad]
        problems.append(f"unhealthy: {', '.join(names)}")
    position = session.latest("GLOBAL_POSITION_INT")
    distance = ground_distance_m(position.lat / 1e7, position.lon / 1e7, plan.home)
    if distance > home_range_m:
        problems.append(f"{distance:.0f} m from the plan's home (limit {home_range_m:g} m)")
    mode = autopilot.current_mode()
    if autopilot.is_armed() and mode in (FlightMode.MISSION, FlightMode.OFFBOARD):
        problems.append(f"already flying (armed, mode {mode.value})")
    check_follow_limits(session, autopilot, plan, warn)
    if problems and not force:
        raise PreflightError("refusing to fly: vehicle " + "; ".join(problems)
                             + " (use --force to fly anyway)")
    for problem in problems:
        warn(f"warning (forced): {problem}")


def check_follow_limits(session: Any, autopilot: Autopilot, plan: Any, warn: Warn) -> None:
    """Warn when the vehicle's own speed limits would clip the plan (not fatal)."""
    if not autopilot.follow_limit_params:
        return
    velocity = plan.sample().velocity_ned_m_s
    peaks = {"horizontal": float(np.max(np.hypot(velocity[:, 0], velocity[:, 1]))),
             "up": float(np.max(-velocity[:, 2])), "down": float(np.max(velocity[:, 2]))}
    for name, verb, key in autopilot.follow_limit_params:
        try:
            value = get_param(session, name, timeout_s=0.3, retries=1)
        except LinkError:
            return   # the vehicle does not answer parameter reads: nothing to compare
        if peaks[key] > value + 1e-6:
            warn(f"warning: the plan {verb} at up to {peaks[key]:.2f} m/s but the vehicle's "
                 f"{name} is {value:g} m/s: it will lag the plan")


def setpoint_timeout_s(session: Any, autopilot: Autopilot) -> tuple[float, str]:
    """(seconds, where from): how long the vehicle keeps following a stream that stopped,
    read from its parameter (PX4 COM_OF_LOSS_T, ArduPilot GUID_TIMEOUT, four tries on a
    lossy link); PX4's default when it has none, says 0 or does not answer, and "where
    from" then says so."""
    name = autopilot.setpoint_timeout_param
    if name is None:
        return DEFAULT_SETPOINT_TIMEOUT_S, "PX4's default"
    try:
        value = get_param(session, name, timeout_s=0.5, retries=3)
    except LinkError:
        return DEFAULT_SETPOINT_TIMEOUT_S, f"{name} unreadable: PX4's default assumed"
    if not (math.isfinite(value) and value > 0):
        return DEFAULT_SETPOINT_TIMEOUT_S, f"{name} is {value:g}: PX4's default assumed"
    return float(value), name


def plan_origin_ned(session: Any, autopilot: Autopilot, plan_home: GeodeticPoint,
                    warn: Warn) -> tuple[float, float, float]:
    """The plan's home in the vehicle's local NED frame (m), from HOME_POSITION (asked for if
    not streamed), else from the current position."""
    home = session.latest("HOME_POSITION")
    if home is None:
        try:
            with session.subscribe("HOME_POSITION") as sub:
                autopilot.commands.long(mavlink.MAV_CMD_REQUEST_MESSAGE,
                                        (mavlink.MAVLINK_MSG_ID_HOME_POSITION,),
                                        timeout_s=0.5, retries=2)
                home = sub.get(2.0)
        except LinkError:
            home = None
    if home is not None:
        vehicle_home = GeodeticPoint(home.latitude / 1e7, home.longitude / 1e7,
                                     home.altitude / 1e3)
        local = (home.x, home.y, home.z)
    else:
        position = session.latest("GLOBAL_POSITION_INT")
        here = session.latest("LOCAL_POSITION_NED")
        vehicle_home = GeodeticPoint(position.lat / 1e7, position.lon / 1e7, position.alt / 1e3)
        local = (here.x, here.y, here.z)
        warn("no HOME_POSITION: using the current position as the plan's home")
    north, east, _ = geodetic_to_ned(plan_home.lat_deg, plan_home.lon_deg, vehicle_home.alt_m,
                                     vehicle_home)
    # Heights stay relative to the vehicle's home (missions fly relative altitudes).
    return (local[0] + float(north), local[1] + float(east), local[2])

"""Before `mavplan fly` takes off: telemetry present, vehicle fit and free, its limits (and
the plan fitted to them), where home is.

Each function takes the vehicle (a link.vehicle.Vehicle, or a Session) and what it needs of
the plan, and either returns what it found or raises LinkError: PreflightError for a vehicle that should not fly the plan.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.autopilot import Autopilot, FlightMode
from mavplan.link.params import get_param
from mavplan.link.pacing import VehicleClock
from mavplan.link.subscription import as_vehicle
from mavplan.mission.geodesy import geodetic_to_ned, ground_distance_m
from mavplan.mission.model import GeodeticPoint
from mavplan.plan_retime import FollowLimits, PlanFit, fit_plan

_REQUIRED_SENSORS = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                     | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG | mavlink.MAV_SYS_STATUS_SENSOR_GPS
                     | mavlink.MAV_SYS_STATUS_PREARM_CHECK)
TELEMETRY_REASK_S = 1.0           # how often telemetry is asked for again while missing
DEFAULT_SETPOINT_TIMEOUT_S = 1.0   # PX4's COM_OF_LOSS_T default, for vehicles that do not say

Warn = Callable[[str], None]


class PreflightError(LinkError):
    """The vehicle is not in a state to fly the plan (and --force was not given)."""


def wait_telemetry(vehicle: Any, clock: VehicleClock, timeout_s: float) -> None:
    """Wait (≤ timeout_s on the vehicle's flight clock) for the messages the flight reads
    and a measured clock."""
    vehicle = as_vehicle(vehicle)
    needed = ("SYS_STATUS", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "HEARTBEAT")

    flight_clock = vehicle.flight_clock
    asked_s = flight_clock.now_s()

    def missing() -> list[str]:
        return [t for t in needed if vehicle.latest(t) is None]

    def ready() -> bool:
        nonlocal asked_s
        lacking = missing()
        now_s = flight_clock.now_s()
        if lacking and now_s - asked_s >= TELEMETRY_REASK_S:
            asked_s = now_s                   # the first request may have been lost
            vehicle.autopilot.request_telemetry()
        return not lacking and clock.ready
    if not flight_clock.wait_for(ready, timeout_s, poll_s=0.05):
        what = ", ".join(missing()) or "enough time stamps"
        raise LinkError(f"vehicle {vehicle.system_id} on {vehicle.endpoint} "
                        f"sent no {what} within {timeout_s:g} s")


def unhealthy_sensors(vehicle: Any) -> int:
    """MAV_SYS_STATUS_SENSOR bits of the required sensors that are present, enabled and
    unhealthy in the latest SYS_STATUS (0: healthy)."""
    status = vehicle.latest("SYS_STATUS")
    return (_REQUIRED_SENSORS & status.onboard_control_sensors_present
            & status.onboard_control_sensors_enabled & ~status.onboard_control_sensors_health)


def check_vehicle(vehicle: Any, autopilot: Autopilot, plan: Any, *, home_range_m: float,
                  health_deadline_wall_s: float, force: bool, warn: Warn) -> None:
    """Refuse (PreflightError) an unhealthy vehicle, one more than `home_range_m` from the
    plan's home or one already flying a mission; with `force`, only warn. A vehicle that
    just booted gets until `health_deadline_wall_s` (on the vehicle's flight clock,
    link.clock) for its GPS fix and pre-arm checks."""
    problems = []
    flight_clock = vehicle.flight_clock
    flight_clock.wait_for(lambda: not unhealthy_sensors(vehicle),
                          health_deadline_wall_s - flight_clock.now_s(), poll_s=0.05)
    bad = unhealthy_sensors(vehicle)
    if bad:
        names = [e.name.replace("MAV_SYS_STATUS_", "") for bit, e in
                 mavlink.enums["MAV_SYS_STATUS_SENSOR"].items() if bit & bad]
        problems.append(f"unhealthy: {', '.join(names)}")
    position = vehicle.latest("GLOBAL_POSITION_INT")
    distance = ground_distance_m(position.lat / 1e7, position.lon / 1e7, plan.home)
    if distance > home_range_m:
        problems.append(f"{distance:.0f} m from the plan's home (limit {home_range_m:g} m)")
    mode = autopilot.current_mode()
    if autopilot.is_armed() and mode in (FlightMode.MISSION, FlightMode.OFFBOARD):
        problems.append(f"already flying (armed, mode {mode.value})")
    if problems and not force:
        raise PreflightError("refusing to fly: vehicle " + "; ".join(problems)
                             + " (use --force to fly anyway)")
    for problem in problems:
        warn(f"warning (forced): {problem}")


def read_follow_limits(vehicle: Any, autopilot: Autopilot, warn: Warn) -> FollowLimits:
    """What the vehicle follows at most, in SI units, from its parameters
    (`autopilot.follow_limit_params`, per autopilot in px4.py / ardupilot.py). A limit whose
    parameter is missing, or is not positive (or a tilt not below 90°), is left out and said.
    A vehicle that answers no parameter read at all is not asked further: nothing is known."""
    values: dict[str, float] = {}
    sources: dict[str, str] = {}
    answered = False
    refused: set[str] = set()   # quantities whose value was unusable (already said)
    for param in autopilot.follow_limit_params:
        if param.quantity in values:
            continue   # an earlier name for it was read
        try:
            raw = get_param(vehicle, param.name, timeout_s=0.4, retries=2)
        except LinkError:
            if not answered:
                warn(f"warning: the vehicle did not answer a read of {param.name}: its speed "
                     f"and tilt limits are unknown, the plan is flown as planned")
                return FollowLimits()
            continue
        answered = True
        value = raw * param.to_si
        top = 90.0 if param.quantity == "tilt_deg" else math.inf
        if math.isfinite(value) and 0.0 < value < top:
            values[param.quantity], sources[param.quantity] = value, param.name
        else:
            refused.add(param.quantity)
            warn(f"warning: the vehicle's {param.name} is {raw:g}: that limit is not checked")
    for quantity in dict.fromkeys(p.quantity for p in autopilot.follow_limit_params):
        if quantity not in values and quantity not in refused:
            names = ", ".join(p.name for p in autopilot.follow_limit_params
                              if p.quantity == quantity)
            warn(f"warning: no answer for the vehicle's {names}: that limit is not checked")
    return FollowLimits(values, sources)


def fit_to_vehicle(vehicle: Any, autopilot: Autopilot, plan: Any, *, retime: bool,
                   say: Warn) -> PlanFit:
    """Read the vehicle's limits and fit the plan to them (plan_retime.fit_plan: uniform
    time scaling, the path kept). With `retime`, say in one line what was done and return
    the fit (fly `fit.plan`); without, warn of each limit the plan exceeds and return a fit
    of factor 1 (the plan as it is)."""
    fit = fit_plan(plan, read_follow_limits(vehicle, autopilot, say))
    if retime:
        if fit.retimed:
            say(fit.describe())
        return fit
    for excess in fit.excesses():
        say(f"warning: {excess}: it will lag the plan (not re-timed: --no-retime)")
    return replace(fit, plan=plan, factor=1.0, driver=None, peaks_after=fit.peaks_before)


def setpoint_timeout_s(vehicle: Any, autopilot: Autopilot) -> tuple[float, str]:
    """(seconds, where from): how long the vehicle keeps following a stream that stopped,
    read from its parameter (PX4 COM_OF_LOSS_T, ArduPilot GUID_TIMEOUT, four tries on a
    lossy link); PX4's default when it has none, says 0 or does not answer, and "where
    from" then says so."""
    name = autopilot.setpoint_timeout_param
    if name is None:
        return DEFAULT_SETPOINT_TIMEOUT_S, "PX4's default"
    try:
        value = get_param(vehicle, name, timeout_s=0.5, retries=3)
    except LinkError:
        return DEFAULT_SETPOINT_TIMEOUT_S, f"{name} unreadable: PX4's default assumed"
    if not (math.isfinite(value) and value > 0):
        return DEFAULT_SETPOINT_TIMEOUT_S, f"{name} is {value:g}: PX4's default assumed"
    return float(value), name


def check_stream_timing(rate_hz: float, timeout_s: float, stamp_interval_s: float,
                        warn: Warn) -> None:
    """Refuse (PreflightError) a stream rate too low for the vehicle's setpoint timeout (two
    setpoints at least within it: a single late one must not end the stream); warn when the
    vehicle's time-stamped telemetry (every `stamp_interval_s`) is too seldom for it."""
    if 2.0 / rate_hz > timeout_s:
        raise PreflightError(f"refusing to fly: the plan streams at {rate_hz:g} Hz, too seldom "
                             f"for the vehicle's {timeout_s:g} s setpoint timeout (it needs at "
                             f"least {2.0 / timeout_s:g} Hz)")
    if stamp_interval_s > timeout_s / 3:
        warn(f"warning: the vehicle's time-stamped telemetry comes every "
             f"{stamp_interval_s:.2f} s, too seldom for its {timeout_s:g} s setpoint timeout: "
             f"streaming may stop in mid-flight (raise its LOCAL_POSITION_NED rate)")


def plan_origin_ned(vehicle: Any, autopilot: Autopilot, plan_home: GeodeticPoint,
                    warn: Warn) -> tuple[float, float, float]:
    """The plan's home in the vehicle's local NED frame (m), from HOME_POSITION (asked for if
    not streamed), else from the current position."""
    home = vehicle.latest("HOME_POSITION")
    if home is None:
        try:
            with vehicle.subscribe("HOME_POSITION") as sub:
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
        position = vehicle.latest("GLOBAL_POSITION_INT")
        here = vehicle.latest("LOCAL_POSITION_NED")
        vehicle_home = GeodeticPoint(position.lat / 1e7, position.lon / 1e7, position.alt / 1e3)
        local = (here.x, here.y, here.z)
        warn("no HOME_POSITION: using the current position as the plan's home")
    north, east, _ = geodetic_to_ned(plan_home.lat_deg, plan_home.lon_deg, vehicle_home.alt_m,
                                     vehicle_home)
    # Heights stay relative to the vehicle's home (missions fly relative altitudes).
    return (local[0] + float(north), local[1] + float(east), local[2])

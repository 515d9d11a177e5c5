"""After a plan that ends in LAND or RTL: wait, bounded, until the vehicle has landed and
disarmed, so the flight's tlog holds the landing (not a vehicle left 8 m up).

The wait commands nothing: the vehicle is flying its own landing. It ends when the vehicle
is disarmed and, where it reports EXTENDED_SYS_STATE, on the ground; when the bound passes
(vehicle time: the way home and down at slow speeds plus a margin, unless given); or when
the vehicle falls silent for longer than the link timeout. Whichever it was is returned, in
words, for the flight's summary. A vehicle that restarts meanwhile raises its
VehicleRestartError (fly reports the restart and commands nothing).
"""

from __future__ import annotations

import math
from typing import Any

from mavplan.link._mavlink import mavlink

MARGIN_S = 30.0            # vehicle seconds beyond the way home and down
RETURN_SPEED_M_S = 2.0     # slow: an RTL is usually faster
DESCENT_SPEED_M_S = 0.5    # slow: PX4 and ArduPilot land at 0.5-1 m/s near the ground
MAX_WAIT_S = 600.0         # vehicle seconds, whatever the distance
POLL_S = 0.02              # wall (flight clock)


def landing_bound_s(vehicle: Any) -> float:
    """Vehicle seconds to allow for the landing, from where the vehicle is now."""
    here = vehicle.latest("LOCAL_POSITION_NED")
    home = vehicle.latest("HOME_POSITION")
    if here is None:
        return MAX_WAIT_S
    home_xyz = (home.x, home.y, home.z) if home is not None else (0.0, 0.0, 0.0)
    away_m = math.hypot(here.x - home_xyz[0], here.y - home_xyz[1])
    up_m = max(home_xyz[2] - here.z, 0.0)
    return min(MARGIN_S + away_m / RETURN_SPEED_M_S + up_m / DESCENT_SPEED_M_S, MAX_WAIT_S)


def is_landed(vehicle: Any, autopilot: Any) -> bool:
    """Disarmed, and on the ground where the vehicle says (EXTENDED_SYS_STATE)."""
    if autopilot.is_armed():
        return False
    extended = vehicle.latest("EXTENDED_SYS_STATE")
    return extended is None or extended.landed_state in (mavlink.MAV_LANDED_STATE_ON_GROUND,
                                                         mavlink.MAV_LANDED_STATE_UNDEFINED)


def wait_landed(vehicle: Any, autopilot: Any, clock: Any, watch: Any, *,
                timeout_vehicle_s: float | None, link_timeout_s: float) -> str:
    """Wait until the vehicle has landed and disarmed; returns what happened, in words.

    clock: the flight's VehicleClock (vehicle seconds of a wall time, and its rate);
    watch: its TelemetryWatch (wall seconds of silence). "Wall" is the vehicle's flight
    clock (link.clock): the machine's, or a lockstep simulation's."""
    bound_s = landing_bound_s(vehicle) if timeout_vehicle_s is None else timeout_vehicle_s
    flight_clock = vehicle.flight_clock
    start_wall = flight_clock.now_s()
    start_vehicle = clock.vehicle_s(start_wall)
    # The vehicle clock is estimated from its stamps; the wall bound holds if it stops.
    wall_deadline = start_wall + bound_s / max(clock.rate, 1e-3) + link_timeout_s
    ended: list[str] = []

    def over() -> bool:
        # a rebooted vehicle is disarmed on the ground too: that is a restart, not a landing
        watch.check_restart()
        now = flight_clock.now_s()
        waited_s = clock.vehicle_s(now) - start_vehicle
        if is_landed(vehicle, autopilot):
            ended.append(f"landed and disarmed {waited_s:.1f} s later")
        elif waited_s > bound_s or now > wall_deadline:
            ended.append(f"not landed and disarmed within {bound_s:.0f} s: stopped waiting "
                         f"(and recording)")
        elif watch.silence_wall_s() > link_timeout_s:
            ended.append(f"the vehicle fell silent while landing "
                         f"({watch.silence_wall_s():.1f} s, wall): stopped waiting")
        return bool(ended)
    # over() ends the wait itself; the timeout only backs it up (a clock that stopped)
    flight_clock.wait_for(over, wall_deadline - start_wall + 1.0, poll_s=POLL_S)
    return ended[0] if ended else (f"not landed and disarmed within {bound_s:.0f} s: "
                                   f"stopped waiting (and recording)")

"""Watching the vehicle's time stamps: clock feed, silence and reboots.

Every vehicle message carrying `time_boot_ms` feeds the `VehicleClock`. The watch also
remembers when (wall) the last *fresh* stamp arrived — one newer than any seen before, so a
duplicated or reordered old packet does not end a silence — and the vehicle time it
carried, the latest jump between fresh stamps longer than `report_gap_s` (how long the
vehicle's clock ran while nothing reached us), and whether `time_boot_ms` went back (a
reboot).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

from mavplan.link.pacing import VehicleClock, VehicleRestartError

# A vehicle heard again after a silence has restarted if its clock is behind where it would
# be, had it kept running, by more than this fraction of the silence (in its time): a reboot
# lasting about as long as it had been up never sends time_boot_ms below the old stamps.
CLOCK_RUN_FRACTION = 0.5


def restart_seen_again(rate: float, silent_wall_s: float, elapsed_wall_s: float,
                       ran_s: float) -> VehicleRestartError | None:
    """The restart a vehicle heard again shows, or None. `silent_wall_s`: wall s it was
    silent; `elapsed_wall_s`: wall s from its last stamp before the silence to its newest;
    `ran_s`: vehicle s its clock ran meanwhile; `rate`: vehicle s per wall s."""
    behind_s = rate * elapsed_wall_s - ran_s
    if behind_s > CLOCK_RUN_FRACTION * rate * silent_wall_s:
        return VehicleRestartError(
            f"vehicle restarted: heard again after {silent_wall_s:.1f} s (wall) of silence, "
            f"its clock {behind_s:.1f} s behind where it would be had it kept running")
    return None


# Vehicle messages stamped with time_boot_ms (ms since the vehicle booted).
STAMPED_TYPES = ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                 "SYSTEM_TIME", "SCALED_IMU", "POSITION_TARGET_LOCAL_NED")


class TelemetryWatch:
    """Feeds `clock` from the session's stamped messages until `close()`.

    last_wall_s: wall time (s, `now()`) the last fresh stamp arrived (the creation time
    before any); last_vehicle_s: the vehicle time it carried (s); fresh_stamps: how many;
    first_vehicle_s: the first one's vehicle time; last_gap_vehicle_s: (before, after) vehicle
    times of the latest jump longer than `report_gap_s`, or None. restarted is set once
    `time_boot_ms` went back (stamps are then no longer fed); `restart_error` says how.
    """

    def __init__(self, session: Any, clock: VehicleClock,
                 now: Callable[[], float] = time.monotonic, report_gap_s: float = 0.5) -> None:
        self.clock = clock
        self._now = now
        self.report_gap_s = report_gap_s
        self.last_gap_vehicle_s: tuple[float, float] | None = None
        self.last_wall_s = now()
        self.last_vehicle_s = -math.inf
        self.first_vehicle_s = math.nan
        self.fresh_stamps = 0
        self.restarted = threading.Event()
        self.restart_error: VehicleRestartError | None = None
        self._lock = threading.Lock()
        self._unregister = session.on_message(STAMPED_TYPES, self._on_stamp)

    def close(self) -> None:
        self._unregister()

    def check_restart(self) -> None:
        """Raise the VehicleRestartError once the vehicle has rebooted."""
        if self.restart_error is not None:
            raise self.restart_error

    def silence_wall_s(self, wall_s: float | None = None) -> float:
        """Wall seconds since the last fresh stamp arrived."""
        return (self._now() if wall_s is None else wall_s) - self.last_wall_s

    def stamp_interval_s(self) -> float:
        """Mean vehicle seconds between fresh stamps so far (inf before two)."""
        if self.fresh_stamps < 2:
            return math.inf
        return (self.last_vehicle_s - self.first_vehicle_s) / (self.fresh_stamps - 1)

    def _on_stamp(self, message: Any) -> None:
        stamp_ms = getattr(message, "time_boot_ms", None)
        if self.restarted.is_set() or stamp_ms is None:
            return
        wall_s = self._now()
        with self._lock:
            try:
                self.clock.observe(wall_s, stamp_ms)
            except VehicleRestartError as error:
                self.restart_error = error
                self.restarted.set()
                return
            vehicle_s = stamp_ms / 1000.0
            if vehicle_s > self.last_vehicle_s:
                if self.fresh_stamps == 0:
                    self.first_vehicle_s = vehicle_s
                elif vehicle_s - self.last_vehicle_s > self.report_gap_s:
                    self.last_gap_vehicle_s = (self.last_vehicle_s, vehicle_s)
                self.fresh_stamps += 1
                self.last_vehicle_s = vehicle_s
                self.last_wall_s = wall_s

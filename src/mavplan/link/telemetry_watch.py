"""Watching the vehicle's time stamps: clock feed, silence, telemetry gaps and reboots.

Every vehicle message carrying `time_boot_ms` feeds the `VehicleClock`. The watch also
remembers when (wall) and at what vehicle time the last stamp arrived, the largest jump in
vehicle time between consecutive stamps since `reset_gap()` (how long the vehicle's own
clock ran while nothing reached us), and whether `time_boot_ms` went back (a reboot).

The distinction matters after a silence: a cut link shows a jump as long as the cut in the
vehicle's stamps; a stalled ground station or simulator shows none (the vehicle's messages
queued up, or its clock stood still too).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

from mavplan.link.pacing import VehicleClock, VehicleRestartError

# Vehicle messages stamped with time_boot_ms (ms since the vehicle booted).
STAMPED_TYPES = ("ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
                 "SYSTEM_TIME", "SCALED_IMU", "POSITION_TARGET_LOCAL_NED")


class TelemetryWatch:
    """Feeds `clock` from the session's stamped messages until `close()`.

    last_wall_s: wall time (s, `now()`) the last accepted stamp arrived (the creation time
    before any); last_vehicle_s: the largest vehicle time seen (s); restarted: set once
    `time_boot_ms` went back (stamps are then no longer fed), `restart_error` says how.
    """

    def __init__(self, session: Any, clock: VehicleClock,
                 now: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self._now = now
        self.last_wall_s = now()
        self.last_vehicle_s = -math.inf
        self.largest_gap_vehicle_s = 0.0
        self.restarted = threading.Event()
        self.restart_error: VehicleRestartError | None = None
        self._lock = threading.Lock()
        self._unregister = session.on_message(STAMPED_TYPES, self._on_stamp)

    def close(self) -> None:
        self._unregister()

    def silence_wall_s(self, wall_s: float | None = None) -> float:
        """Wall seconds since the last stamp arrived."""
        return (self._now() if wall_s is None else wall_s) - self.last_wall_s

    def reset_gap(self) -> None:
        """Start measuring the largest stamp-to-stamp jump afresh."""
        with self._lock:
            self.largest_gap_vehicle_s = 0.0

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
                if math.isfinite(self.last_vehicle_s):
                    self.largest_gap_vehicle_s = max(self.largest_gap_vehicle_s,
                                                     vehicle_s - self.last_vehicle_s)
                self.last_vehicle_s = vehicle_s
            self.last_wall_s = wall_s

"""What a flight achieved (`FlightSummary`), how it is going (`FlightProgress`), and the
recorder that collects its track.

`track_figures` turns the recorded arrays into the summary's figures with the pure measures
of `mavplan.report.measures`; `FlightRecorder` collects the arrays from a vehicle during the
flight.
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavplan.report.measures import acceleration_energy, rms, tracking_errors, waypoint_misses

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FlightSummary:
    """The end-of-flight figures.

    outcome: "completed", "interrupted", "link lost", "vehicle restarted", "failsafe" or
    "aborted"; message says what happened in one line. Tracking error compares each
    LOCAL_POSITION_NED sample with the plan's reference at the same plan time (vehicle
    clock); `waypoint_miss_m[i]` is the closest approach of the flown track to waypoint i;
    energy is ∫‖a_commanded‖² dt over the streamed setpoints (m²/s³). All of these are
    against the plan as flown: re-timed `retime_factor`× slower to fit the vehicle's limits
    when that was needed (same path; `duration_s` is then in the re-timed plan's seconds).
    """

    plan_name: str
    mode: str
    outcome: str
    message: str
    duration_s: float
    wall_duration_s: float
    rms_tracking_error_m: float
    max_tracking_error_m: float
    track_samples: int
    waypoint_miss_m: tuple[float, ...]
    energy_m2_s3: float
    setpoints_sent: int
    missed_ticks: int
    vehicle_clock_rate: float
    failsafes: tuple[str, ...] = ()
    replans: tuple[str, ...] = ()
    tlog_path: str | None = None
    plan_start_vehicle_s: float = math.nan   # vehicle time (time_boot_ms / 1000) of plan t = 0
    round_trip_ms: float = math.nan          # link round trip (TIMESYNC median), wall ms
    setpoint_lead_ms: float = math.nan       # how far ahead setpoints were computed, vehicle ms
    retime_factor: float = 1.0               # the plan was flown this many times slower
    retime_note: str = ""                    # why, in one line ("" when not re-timed)
    extra: dict[str, float] = field(default_factory=dict)
    # (N, 4): plan time s, north, east, down m in the plan's frame (not in the JSON).
    track: FloatArray | None = field(default=None, repr=False, compare=False)

    @property
    def completed(self) -> bool:
        return self.outcome == "completed"

    @property
    def max_waypoint_miss_m(self) -> float:
        finite = [m for m in self.waypoint_miss_m if math.isfinite(m)]
        return max(finite) if finite else math.nan

    @property
    def headline(self) -> str:
        """'OUTCOME: MESSAGE', without repeating an outcome the message starts with."""
        if self.message.startswith(self.outcome):
            return self.message
        return f"{self.outcome}: {self.message}"

    def lines(self) -> list[str]:
        """Human-readable summary, one figure per line."""
        misses = ", ".join(f"{m:.3f}" if math.isfinite(m) else "not reached"
                           for m in self.waypoint_miss_m)
        out = [f"flight {self.headline}",
               f"  plan {self.plan_name}, mode {self.mode}, {self.duration_s:.2f} s of plan "
               f"flown in {self.wall_duration_s:.2f} s wall (vehicle clock "
               f"{self.vehicle_clock_rate:.2f}x)",
               f"  tracking error RMS {self.rms_tracking_error_m:.3f} m, max "
               f"{self.max_tracking_error_m:.3f} m over {self.track_samples} samples",
               f"  waypoint miss distance (m): {misses}",
               f"  energy of the commanded acceleration {self.energy_m2_s3:.2f} m^2/s^3",
               f"  setpoints sent {self.setpoints_sent}, ticks missed {self.missed_ticks}"]
        if math.isfinite(self.round_trip_ms) and math.isfinite(self.setpoint_lead_ms):
            out.append(f"  link round trip {self.round_trip_ms:.1f} ms (TIMESYNC, wall); "
                       f"setpoints computed {self.setpoint_lead_ms:.0f} ms of vehicle time "
                       f"ahead")
        if self.retime_note:
            out.append(f"  {self.retime_note}")
        out += [f"  re-planned: {text}" for text in self.replans]
        out += [f"  failsafe/vehicle message: {text}" for text in self.failsafes]
        if self.tlog_path:
            out.append(f"  tlog: {self.tlog_path}")
        return out

    def to_json(self) -> str:
        data = asdict(self)
        data.pop("track", None)
        data["waypoint_miss_m"] = [m if math.isfinite(m) else None for m in self.waypoint_miss_m]
        for key, value in list(data.items()):
            if isinstance(value, float) and not math.isfinite(value):
                data[key] = None
        return json.dumps(data, indent=2)


@dataclass(frozen=True)
class FlightProgress:
    """One live progress reading; times in plan seconds, distances in metres."""

    phase: str
    segment: int
    segments: int
    plan_time_s: float
    duration_s: float
    distance_to_next_m: float
    tracking_error_m: float

    def line(self) -> str:
        shown_s = min(max(self.plan_time_s, 0.0), self.duration_s)
        return (f"{self.phase:8s} segment {self.segment}/{self.segments}  "
                f"t {shown_s:6.1f}/{self.duration_s:.1f} s  next waypoint "
                f"{self.distance_to_next_m:6.2f} m  tracking error {self.tracking_error_m:5.2f} m")


def track_figures(plan: Any, track_vehicle: ArrayLike, origin_ned_m: ArrayLike,
                  start_vehicle_s: float, settle_s: float,
                  commanded: ArrayLike) -> dict[str, Any]:
    """The FlightSummary fields computed from a recorded flight.

    track_vehicle `(N, 7)`: vehicle time s, LOCAL_NED position m, velocity m/s (as
    `FlightRecorder.track_array()`); origin_ned_m `(3,)`: the plan's home in that frame;
    start_vehicle_s: vehicle time of plan t = 0 (inf if the plan never started);
    commanded `(M, 4)`: plan time s and commanded acceleration m/s². The track from
    `settle_s` before the start is kept for the miss distances and `track`."""
    track = np.asarray(track_vehicle, dtype=float).reshape(-1, 7)
    t = track[:, 0] - start_vehicle_s
    p = track[:, 1:4] - np.asarray(origin_ned_m, dtype=float)
    inside = (t >= 0) & (t <= plan.duration_s)
    errors = tracking_errors(t[inside], p[inside], lambda ts: plan.evaluate(ts, 0))
    after_start = t >= -settle_s
    acceleration = np.asarray(commanded, dtype=float).reshape(-1, 4)
    return {
        "duration_s": float(np.clip(t[inside][-1], 0, plan.duration_s)) if inside.any() else 0.0,
        "rms_tracking_error_m": rms(errors),
        "max_tracking_error_m": float(errors.max()) if errors.size else math.nan,
        "track_samples": int(errors.size),
        # The mission's waypoints (knots the compiler put on a leg are not the pilot's).
        "waypoint_miss_m": waypoint_misses(t[after_start], p[after_start],
                                           plan.waypoints_ned_m[plan.mission_waypoint_index],
                                           plan.waypoint_times_s[plan.mission_waypoint_index]),
        "energy_m2_s3": acceleration_energy(acceleration[:, 0], acceleration[:, 1:]),
        "track": np.column_stack([t[after_start], p[after_start]]),
    }


def no_track_figures() -> dict[str, Any]:
    """The `track_figures` fields of a flight whose figures could not be computed."""
    return {"duration_s": 0.0, "rms_tracking_error_m": math.nan,
            "max_tracking_error_m": math.nan, "track_samples": 0, "waypoint_miss_m": (),
            "energy_m2_s3": math.nan, "track": None}


class FlightRecorder:
    """Collects what the summary needs from the vehicle (in the receive thread).

    track: LOCAL_POSITION_NED as (vehicle time s, x, y, z, vx, vy, vz) in the vehicle's
    local frame; messages: STATUSTEXT lines with severity ≤ WARNING; mode changes the
    ground station did not ask for (compare with `expected_modes`, set before commanding).
    `mode_name(base_mode, custom_mode)` names modes for the messages.
    """

    def __init__(self, vehicle: Any, mode_of: Callable[[Any], Any],
                 mode_name: Callable[[int, int], str]) -> None:
        self._mode_of = mode_of
        self._mode_name = mode_name
        self._lock = threading.Lock()
        self.track: list[tuple[float, float, float, float, float, float, float]] = []
        self.failsafes: list[str] = []
        self.expected_modes: set[Any] = set()
        self.uncommanded = threading.Event()
        self._last_mode: Any = None
        self._unregister = [
            vehicle.on_message(("LOCAL_POSITION_NED",), self._on_position),
            vehicle.on_message(("STATUSTEXT",), self._on_text),
            vehicle.on_message(("HEARTBEAT",), self._on_heartbeat),
        ]

    def close(self) -> None:
        for unregister in self._unregister:
            unregister()

    def latest_state(self) -> tuple[float, tuple[float, float, float],
                                    tuple[float, float, float]] | None:
        with self._lock:
            if not self.track:
                return None
            t, x, y, z, vx, vy, vz = self.track[-1]
        return t, (x, y, z), (vx, vy, vz)

    def track_array(self) -> FloatArray:
        with self._lock:
            return np.asarray(self.track, dtype=float).reshape(-1, 7)

    def _on_position(self, m: Any) -> None:
        with self._lock:
            self.track.append((m.time_boot_ms / 1000.0, m.x, m.y, m.z, m.vx, m.vy, m.vz))

    def _on_text(self, m: Any) -> None:
        if m.severity <= 4:  # MAV_SEVERITY_WARNING or worse
            text = m.text if isinstance(m.text, str) else bytes(m.text).decode("ascii", "replace")
            with self._lock:
                self.failsafes.append(text.rstrip("\x00"))

    def _on_heartbeat(self, m: Any) -> None:
        mode = self._mode_of(m)
        if mode == self._last_mode:
            return
        previous, self._last_mode = self._last_mode, mode
        armed = bool(m.base_mode & 128)   # MAV_MODE_FLAG_SAFETY_ARMED
        # A disarmed vehicle's mode is its own business, not a failsafe: PX4 goes to Hold
        # after it has landed and disarmed at the end of a flight.
        if (previous is not None and armed and self.expected_modes
                and mode not in self.expected_modes):
            with self._lock:
                self.failsafes.append(f"mode changed to {self._mode_name(m.base_mode, m.custom_mode)}"
                                      f" (not commanded)")
            self.uncommanded.set()

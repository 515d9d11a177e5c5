"""Setpoint streaming: SET_POSITION_TARGET_LOCAL_NED at a fixed rate on the vehicle clock.

A `SetpointStreamer` runs one thread that, at each deadline of a `DeadlinePacer` (vehicle
time), asks its source for a setpoint and sends it. It stops when the source returns None or
`stop()` is called. On a flight clock that steps (link.clock.LockstepClock) there is no
thread: the clock's advance hook sends every setpoint due by its time (`tick`).

Link loss: the vehicle gives up on an offboard stream after its own setpoint timeout (PX4
COM_OF_LOSS_T, then its offboard-loss failsafe; ArduPilot GUID_TIMEOUT, then it stops). The
stream ends for good, with LinkLostError, once the ground station has been blind that long
(no fresh telemetry for the timeout, in vehicle time) or has itself sent nothing that long
(a stalled ground station): from then on a setpoint could reach a vehicle that has already
failed safe, or move one that stopped to a point far along the plan. Shorter silences are
ridden out, but no setpoint is computed for a vehicle time further than a few stamps
beyond the moment the last one was heard (`LinkLossGuard.heard_limit_s`): a simulator
starved of CPU stops its clock, and would otherwise wake to a setpoint from as far ahead as
it stalled.
A vehicle reboot (`time_boot_ms` going back) ends it with VehicleRestartError.
Downlink silence alone also ends the stream, even if the uplink still works: the ground
station does not fly a vehicle it cannot see.

`time_boot_ms` in each setpoint carries the vehicle-clock time it was computed for, so a tlog
pairs every setpoint with the vehicle's own LOCAL_POSITION_NED stamps.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.clock import WALL_CLOCK, FlightClock
from mavplan.link.pacing import DeadlinePacer, VehicleClock, pace
from mavplan.link.telemetry_watch import TelemetryWatch

NAN = math.nan
Vec3 = tuple[float, float, float]
_NAN3: Vec3 = (NAN, NAN, NAN)

# POSITION_TARGET_TYPEMASK bits: a set bit means "ignore this field".
_POSITION_IGNORE = 1 | 2 | 4
_VELOCITY_IGNORE = 8 | 16 | 32
_ACCELERATION_IGNORE = 64 | 128 | 256
_YAW_IGNORE = 1024
_YAW_RATE_IGNORE = 2048


# How far (vehicle time) beyond the moment the last stamp arrived a setpoint may be computed:
# this many mean stamp intervals, at least HEARD_AHEAD_S, and at least HEARD_AHEAD_WALL_S of
# wall time. The floors keep a real vehicle's stream going through the short gaps of a radio
# link (its clock runs on through them); at `sitl --speed 5` a 0.1 s stall of the simulator
# then wakes to a setpoint 0.2 s ahead instead of 0.5 s.
HEARD_AHEAD_STAMPS = 4
HEARD_AHEAD_S = 0.2
HEARD_AHEAD_WALL_S = 0.02

# How fast the lead may change: vehicle seconds of lead per vehicle second. A step in the
# measured delay then bends the plan's time by at most 10 % instead of jumping the setpoint.
LEAD_SLEW = 0.1


def slew_toward(current: float, wanted: float, max_step: float) -> float:
    """`wanted` if `current` is NaN (the first call), else `current` moved toward `wanted`
    by at most `max_step`."""
    if math.isnan(current):
        return wanted
    return current + min(max(wanted - current, -max_step), max_step)


class LinkLostError(LinkError):
    """The vehicle went unheard, or unserved, for longer than it follows a silent stream."""


@dataclass(frozen=True)
class SetpointNed:
    """One offboard setpoint in the vehicle's LOCAL_NED frame; NaN = not given.

    position_ned_m (m), velocity_ned_m_s (m/s), acceleration_ned_m_s2 (m/s²), yaw_rad
    (0 = north, clockwise), yaw_rate_rad_s. A group (position, velocity, acceleration) is
    sent only if all three axes are finite (ArduPilot ignores a partly given group).
    """

    position_ned_m: Vec3 = _NAN3
    velocity_ned_m_s: Vec3 = _NAN3
    acceleration_ned_m_s2: Vec3 = _NAN3
    yaw_rad: float = NAN
    yaw_rate_rad_s: float = NAN


_isfinite = math.isfinite
_FRAME_LOCAL_NED = mavlink.MAV_FRAME_LOCAL_NED


def _wire_fields(setpoint: SetpointNed) -> tuple[int, tuple[float, ...]]:
    """(POSITION_TARGET_TYPEMASK, the 11 fields x..az, yaw, yaw_rate) of a setpoint: a
    group is ignored unless fully given, and an ignored field is sent as 0."""
    x, y, z = position = setpoint.position_ned_m
    vx, vy, vz = velocity = setpoint.velocity_ned_m_s
    ax, ay, az = acceleration = setpoint.acceleration_ned_m_s2
    yaw, yaw_rate = setpoint.yaw_rad, setpoint.yaw_rate_rad_s
    mask = 0
    # A sum is finite only if every term is (an inf or NaN stays one): the usual setpoint,
    # all three groups given, is told by one test; otherwise each group by its own.
    if not _isfinite(x + y + z + vx + vy + vz + ax + ay + az):
        if not all(map(_isfinite, position)):
            mask |= _POSITION_IGNORE
        if not all(map(_isfinite, velocity)):
            mask |= _VELOCITY_IGNORE
        if not all(map(_isfinite, acceleration)):
            mask |= _ACCELERATION_IGNORE
        x, y, z, vx, vy, vz, ax, ay, az = (v if _isfinite(v) else 0.0 for v in
                                           (x, y, z, vx, vy, vz, ax, ay, az))
    if not _isfinite(yaw):
        mask |= _YAW_IGNORE
        yaw = 0.0
    if not _isfinite(yaw_rate):
        mask |= _YAW_RATE_IGNORE
        yaw_rate = 0.0
    return mask, (x, y, z, vx, vy, vz, ax, ay, az, yaw, yaw_rate)


def type_mask_for(setpoint: SetpointNed) -> int:
    """POSITION_TARGET_TYPEMASK ignoring every group that is not fully given.

    Position + velocity + acceleration + yaw gives 0x0800 (2048), MAVSDK's
    `set_position_velocity_acceleration_ned` mask."""
    return _wire_fields(setpoint)[0]


def encode_setpoint(mav: Any, setpoint: SetpointNed, time_boot_ms: int, target_system: int,
                    target_component: int) -> Any:
    """A SET_POSITION_TARGET_LOCAL_NED message (frame LOCAL_NED); ignored fields are 0."""
    mask, fields = _wire_fields(setpoint)
    return mav.set_position_target_local_ned_encode(
        time_boot_ms & 0xFFFFFFFF, target_system, target_component, _FRAME_LOCAL_NED, mask,
        *fields)


SetpointSource = Callable[[float], "SetpointNed | None"]
"""Maps vehicle time (s since its boot) to the setpoint to send then; None ends the stream."""

Sender = Callable[[Any], None]


class LinkLossGuard:
    """Decides before each setpoint whether the stream may go on (module docstring).

    `check(wall_s)` returns when it may; it raises LinkLostError once the vehicle has been
    silent, or `note_sent` has not been called, for longer than `setpoint_timeout_s` of
    vehicle time (or, whatever the clock's rate, `max_silence_wall_s` of wall time), and
    VehicleRestartError on a reboot. A stream it ended never resumes.
    """

    def __init__(self, watch: TelemetryWatch, clock: VehicleClock, *,
                 setpoint_timeout_s: float, max_silence_wall_s: float = 3.0) -> None:
        self.watch = watch
        self.clock = clock
        self.setpoint_timeout_s = setpoint_timeout_s
        self.max_silence_wall_s = max_silence_wall_s
        self.last_sent_wall_s: float | None = None

    def heard_limit_s(self) -> float:
        """The latest vehicle time (s) a setpoint may be computed for, before the lead: the
        clock's reading when the last fresh stamp arrived (so the link's delay is no gap)
        plus the larger of HEARD_AHEAD_STAMPS intervals, HEARD_AHEAD_S and
        HEARD_AHEAD_WALL_S of wall time; inf until two stamps were heard."""
        watch = self.watch
        interval_s = watch.stamp_interval_s()
        if not math.isfinite(interval_s):
            return math.inf
        clock = self.clock
        return clock.vehicle_s(watch.last_wall_s) + max(
            HEARD_AHEAD_STAMPS * interval_s, HEARD_AHEAD_S, HEARD_AHEAD_WALL_S * clock.rate)

    def note_sent(self, wall_s: float) -> None:
        self.last_sent_wall_s = wall_s

    def check(self, wall_s: float) -> None:
        watch = self.watch
        watch.check_restart()
        rate = self.clock.rate
        timeout_s = self.setpoint_timeout_s
        silent_wall_s = watch.silence_wall_s(wall_s)
        silent_s = silent_wall_s * rate
        if silent_wall_s > self.max_silence_wall_s:
            raise LinkLostError(f"link lost: no telemetry for {silent_wall_s:.1f} s (wall): the "
                                f"stream will not resume")
        if silent_s > timeout_s:
            raise LinkLostError(f"link lost: no telemetry for {silent_s:.1f} s of vehicle time, "
                                f"past its {timeout_s:g} s setpoint timeout: the stream will "
                                f"not resume")
        if self.last_sent_wall_s is not None:
            unsent_s = (wall_s - self.last_sent_wall_s) * rate
            if unsent_s > timeout_s:
                raise LinkLostError(f"link lost: no setpoint sent for {unsent_s:.1f} s of "
                                    f"vehicle time (the ground station stalled), past its "
                                    f"{timeout_s:g} s setpoint timeout: the stream will not "
                                    f"resume")


class SetpointStreamer:
    """Streams `source(vehicle_time_s)` at `rate_hz` (vehicle clock) in a background thread.

    `send` takes a pymavlink message (usually `Session.send`); `mav` is the encoder.
    `watch` (optional) tells the last vehicle stamp, for the link-loss check described in
    the module docstring; `setpoint_timeout_s` is the vehicle's setpoint timeout (vehicle
    seconds), `max_silence_wall_s` a wall-clock bound on the silence whatever the rate. `lead_s()` (vehicle seconds, optional) is how far ahead of the estimated
    vehicle time each setpoint should be computed, so that it is current when it arrives;
    the lead applied (`lead_now_s`) starts there and follows it at most `LEAD_SLEW`.
    After the thread ends, `error` holds
    why, if it was not a normal end.
    """

    def __init__(self, *, mav: Any, send: Sender, clock: VehicleClock, source: SetpointSource,
                 target_system: int, target_component: int = 1, rate_hz: float = 50.0,
                 watch: TelemetryWatch | None = None, setpoint_timeout_s: float = 1.0,
                 max_silence_wall_s: float = 3.0,
                 lead_s: Callable[[], float] | None = None,
                 now: Callable[[], float] | None = None,
                 flight_clock: FlightClock = WALL_CLOCK) -> None:
        self._mav = mav
        self._send = send
        self.clock = clock
        self.source = source
        self.target_system = target_system
        self.target_component = target_component
        self.rate_hz = rate_hz
        self.guard = (LinkLossGuard(watch, clock, setpoint_timeout_s=setpoint_timeout_s,
                                    max_silence_wall_s=max_silence_wall_s)
                      if watch is not None else None)
        self.lead_s = lead_s
        self.lead_now_s = math.nan
        self._flight_clock = flight_clock
        self._now = now if now is not None else flight_clock.now_s
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._unhook: Callable[[], None] | None = None
        self.error: BaseException | None = None
        self.sent = 0
        self.pacer: DeadlinePacer | None = None
        self.last_setpoint: SetpointNed | None = None
        self.last_vehicle_s = NAN

    # ------------------------------------------------------------------ control
    def start(self) -> "SetpointStreamer":
        if not self.clock.ready:
            raise LinkError("cannot stream setpoints: the vehicle clock is not measured yet")
        start_s = self.clock.vehicle_s(self._now())
        self.pacer = DeadlinePacer(1.0 / self.rate_hz, start_s)
        self._unhook = self._flight_clock.on_advance(self._send_due)
        if self._unhook is None:
            self._thread = threading.Thread(target=self._run, name="mavplan-setpoints",
                                            daemon=True)
            self._thread.start()
        return self

    def stop(self, timeout_s: float = 2.0) -> bool:
        """Stop streaming. True when the thread has ended: no further setpoint is sent after
        that (False only if it is stuck in a send for longer than `timeout_s`)."""
        self._stop.set()
        self._unhooked()
        return self.join(timeout_s)

    def join(self, timeout_s: float | None = None) -> bool:
        """Wait for the stream to end; True if it has. On a lockstep clock the wait
        advances it (at most `timeout_s`, 10 s if None: every lockstep wait is bounded)."""
        thread = self._thread
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout_s)
        elif self._unhook is not None:
            self._flight_clock.wait_for(lambda: not self.running,
                                        10.0 if timeout_s is None else timeout_s)
        return not self.running

    @property
    def running(self) -> bool:
        return self._unhook is not None or (self._thread is not None and self._thread.is_alive())

    @property
    def missed(self) -> int:
        return self.pacer.missed if self.pacer else 0

    def tick(self, deadline_s: float) -> bool:
        """Send the setpoint of one deadline (vehicle s) now, as the thread does at each; for
        a lockstep driver that paces the stream itself, with no thread. False when the
        stream is over; raises LinkLostError (VehicleRestartError) as the thread would."""
        return self._tick(deadline_s, 0)

    # ------------------------------------------------------------------ thread
    def _run(self) -> None:
        assert self.pacer is not None
        try:
            pace(self.clock, self.pacer, self._tick, now=self._now, sleep=self._sleep)
        except BaseException as error:  # reported to the caller through .error
            self.error = error

    def _send_due(self, now_s: float) -> None:
        """The lockstep clock's hook: every setpoint whose deadline has come, as `pace`
        sends them (a failure ends the stream with `error`, as in the thread)."""
        pacer, clock = self.pacer, self.clock
        assert pacer is not None
        try:
            # A deadline that falls on a step is due on it, not a period later for a
            # rounding of the clock fit.
            while clock.wall_s(pacer.deadline_s) <= now_s + 1e-9:
                if not self._tick(pacer.deadline_s, pacer.tick, recheck=False):
                    self._unhooked()
                    return
                pacer.advance(clock.vehicle_s(now_s))
        except BaseException as error:  # reported to the caller through .error
            self.error = error
            self._unhooked()

    def _unhooked(self) -> None:
        unhook, self._unhook = self._unhook, None
        if unhook is not None:
            unhook()

    def _sleep(self, seconds: float) -> None:
        # Event.wait so stop() interrupts the sleep at once.
        self._stop.wait(seconds)

    def _lead(self) -> float:
        if self.lead_s is None:
            return 0.0
        self.lead_now_s = slew_toward(self.lead_now_s, max(self.lead_s(), 0.0),
                                      LEAD_SLEW / self.rate_hz)
        return self.lead_now_s

    def _tick(self, deadline_s: float, _k: int, recheck: bool = True) -> bool:
        """Send the setpoint of one deadline. `recheck`: look at the link again before
        sending; the lockstep hook need not, as nothing can arrive nor time pass while it
        runs, so the second look would find what the first did."""
        stopped = self._stop.is_set
        if stopped():
            return False
        now = self._now()
        guard = self.guard
        if guard is not None:
            guard.check(now)
        # Evaluate at the vehicle time of sending (a late wake-up still sends the right point),
        # plus the lead, so the setpoint is current when it reaches the vehicle.
        vehicle_s = max(deadline_s, self.clock.vehicle_s(now))
        if guard is not None:
            vehicle_s = min(vehicle_s, guard.heard_limit_s())
        vehicle_s += self._lead()
        setpoint = self.source(vehicle_s)
        if setpoint is None or stopped():
            return False
        if guard is not None and recheck:   # computing the setpoint may have taken a while
            guard.check(self._now())
        self._send(encode_setpoint(self._mav, setpoint, int(vehicle_s * 1000),
                                   self.target_system, self.target_component))
        self.sent += 1
        if guard is not None:
            guard.note_sent(now)
        self.last_setpoint = setpoint
        self.last_vehicle_s = vehicle_s
        return True

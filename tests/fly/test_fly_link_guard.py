"""The link-loss guard of the setpoint stream on synthetic stamps: a cut that outlasts the
vehicle's setpoint timeout ends the stream for good, a stall (no gap in the vehicle's own
clock) resumes it, a short silence never pauses it, a reboot ends it as a restart."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from mavplan.link.pacing import VehicleClock, VehicleRestartError
from mavplan.link.streamer import LinkLossGuard, LinkLostError
from mavplan.link.telemetry_watch import TelemetryWatch

SPEED = 5.0            # vehicle seconds per wall second, as `sitl --speed 5`
STAMP_PERIOD_S = 0.004  # wall seconds between stamped messages (50 Hz of vehicle time at 5x)
TIMEOUT_S = 1.0        # vehicle's setpoint timeout (COM_OF_LOSS_T), vehicle seconds


class Vehicle:
    """Stands for the session's dispatch: hands stamped messages to the registered watcher,
    on a synthetic wall clock."""

    def __init__(self) -> None:
        self.wall_s = 100.0
        self.vehicle_s = 20.0
        self.callbacks: list = []

    def on_message(self, types, callback):
        assert "LOCAL_POSITION_NED" in types
        self.callbacks.append(callback)
        return lambda: self.callbacks.remove(callback)

    def now(self) -> float:
        return self.wall_s

    def run(self, wall_s: float, *, clock_runs: bool = True, sends: bool = True) -> None:
        """Let `wall_s` pass; the vehicle's clock runs at SPEED (or stands still) and its
        stamps reach us (or not)."""
        for _ in range(round(wall_s / STAMP_PERIOD_S)):
            self.wall_s += STAMP_PERIOD_S
            if clock_runs:
                self.vehicle_s += STAMP_PERIOD_S * SPEED
            if sends:
                stamp = SimpleNamespace(time_boot_ms=int(self.vehicle_s * 1000))
                for callback in list(self.callbacks):
                    callback(stamp)


def guard_for(vehicle: Vehicle, events: list[str]) -> LinkLossGuard:
    clock = VehicleClock()
    watch = TelemetryWatch(vehicle, clock, now=vehicle.now)
    vehicle.run(1.0)
    assert clock.ready and clock.rate == pytest.approx(SPEED, rel=0.01)
    return LinkLossGuard(watch, clock, setpoint_timeout_s=TIMEOUT_S, give_up_wall_s=3.0,
                         on_event=events.append)


def test_silence_shorter_than_the_setpoint_timeout_never_pauses() -> None:
    vehicle, events = Vehicle(), []
    guard = guard_for(vehicle, events)
    vehicle.run(0.15, sends=False)            # 0.75 s of vehicle time
    assert guard.check(vehicle.now())
    vehicle.run(0.1)
    assert guard.check(vehicle.now()) and guard.pauses == 0 and events == []


def test_a_cut_past_the_timeout_pauses_and_never_resumes() -> None:
    vehicle, events = Vehicle(), []
    guard = guard_for(vehicle, events)
    vehicle.run(0.25, sends=False)            # 1.25 s of vehicle time without telemetry
    assert not guard.check(vehicle.now())
    assert guard.pauses == 1 and "streaming paused" in events[0]
    vehicle.run(0.35, sends=False)            # the cut lasts 3 s of vehicle time in all
    assert not guard.check(vehicle.now())
    vehicle.run(0.02)                          # link back: the vehicle's clock jumped 3 s
    with pytest.raises(LinkLostError, match=r"for 3\.0 s of its time.*not resuming"):
        guard.check(vehicle.now())


def test_a_stall_without_a_gap_in_the_vehicle_clock_resumes() -> None:
    vehicle, events = Vehicle(), []
    guard = guard_for(vehicle, events)
    # The simulator stalls: its clock stands still and nothing is sent for 0.4 s wall.
    vehicle.run(0.4, clock_runs=False, sends=False)
    assert not guard.check(vehicle.now())
    vehicle.run(0.02)
    assert guard.check(vehicle.now())
    assert guard.paused_since_wall_s is None and "streaming resumed" in events[-1]
    assert "0.02 s without reaching us" in events[-1]


def test_a_vehicle_that_stays_silent_ends_the_stream_after_the_give_up_time() -> None:
    vehicle, events = Vehicle(), []
    guard = guard_for(vehicle, events)
    vehicle.run(0.3, sends=False)
    assert not guard.check(vehicle.now())
    vehicle.run(2.6, sends=False)
    assert not guard.check(vehicle.now())     # 2.9 s wall: still waiting
    vehicle.run(0.2, sends=False)
    with pytest.raises(LinkLostError, match=r"no telemetry from the vehicle for 3\.1 s"):
        guard.check(vehicle.now())


def test_a_reboot_during_the_silence_ends_the_stream_as_a_restart() -> None:
    vehicle, events = Vehicle(), []
    guard = guard_for(vehicle, events)
    vehicle.run(0.3, sends=False)
    assert not guard.check(vehicle.now())
    vehicle.vehicle_s = 0.5                    # the new vehicle's clock starts again
    vehicle.run(0.05)
    with pytest.raises(VehicleRestartError, match="time_boot_ms went back"):
        guard.check(vehicle.now())

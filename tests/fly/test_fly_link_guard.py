"""The link-loss guard of the setpoint stream, on synthetic stamps and a synthetic wall clock:
a silence or a stalled ground station longer than the vehicle's setpoint timeout ends the
stream; shorter ones and stale packets do not; a reboot ends it as a restart, and so does a vehicle heard again whose clock did not run
through the silence. A real
streamer on real time sends nothing more once its stream ended, even when the link returns.
And the lead's slew limit."""

from __future__ import annotations

import math
import re
import threading
import time
from types import SimpleNamespace

import pytest

from mavplan.link._mavlink import mavlink
from mavplan.link.clock import WALL_CLOCK
from mavplan.link.fly import Flight, FlyOptions
from mavplan.link.pacing import VehicleClock, VehicleRestartError
from mavplan.link.streamer import (LinkLossGuard, LinkLostError, SetpointNed, SetpointStreamer,
                                   slew_toward)
from mavplan.link.telemetry_watch import TelemetryWatch

SPEED = 5.0              # vehicle seconds per wall second, as `sitl --speed 5`
STAMP_PERIOD_S = 0.004   # wall seconds between stamped messages (50 Hz of vehicle time at 5x)
TIMEOUT_S = 1.0          # vehicle's setpoint timeout (COM_OF_LOSS_T), vehicle seconds


class Vehicle:
    """Stands in for the session's dispatch: hands stamped messages to the registered
    watcher on a synthetic wall clock; the guard's ground station sends at each stamp."""

    def __init__(self) -> None:
        self.wall_s = 100.0
        self.vehicle_s = 20.0
        self.callbacks: list = []
        self.guard: LinkLossGuard | None = None

    def on_message(self, types, callback):
        assert "LOCAL_POSITION_NED" in types
        self.callbacks.append(callback)
        return lambda: self.callbacks.remove(callback)

    def now(self) -> float:
        return self.wall_s

    def stamp(self, vehicle_s: float) -> None:
        message = SimpleNamespace(time_boot_ms=int(round(vehicle_s * 1000)))
        for callback in list(self.callbacks):
            callback(message)

    def run(self, wall_s: float, *, sends: bool = True, ground_sends: bool = True) -> None:
        """Let `wall_s` pass at SPEED; the vehicle's stamps reach us (or not); the ground
        station checks and sends a setpoint each period (or is stalled)."""
        for _ in range(round(wall_s / STAMP_PERIOD_S)):
            self.wall_s += STAMP_PERIOD_S
            self.vehicle_s += STAMP_PERIOD_S * SPEED
            if sends:
                self.stamp(self.vehicle_s)
            if ground_sends and self.guard is not None:
                self.guard.check(self.wall_s)
                self.guard.note_sent(self.wall_s)


def guard_for(vehicle: Vehicle) -> LinkLossGuard:
    clock = VehicleClock()
    watch = TelemetryWatch(vehicle, clock, now=vehicle.now)
    vehicle.run(1.0)
    assert clock.ready and clock.rate == pytest.approx(SPEED, rel=0.01)
    vehicle.guard = LinkLossGuard(watch, clock, setpoint_timeout_s=TIMEOUT_S)
    vehicle.guard.note_sent(vehicle.now())    # the stream's first setpoint
    return vehicle.guard


def test_a_silence_shorter_than_the_setpoint_timeout_is_ridden_out() -> None:
    vehicle = Vehicle()
    guard = guard_for(vehicle)
    vehicle.run(0.19, sends=False)            # 0.95 s of vehicle time without telemetry
    vehicle.run(0.5)
    guard.check(vehicle.now())                # still streaming


def test_a_cut_past_the_timeout_ends_the_stream() -> None:
    vehicle = Vehicle()
    guard_for(vehicle)
    with pytest.raises(LinkLostError, match=r"no telemetry for 1\.0 s of vehicle time, past "
                                            r"its 1 s setpoint timeout: the stream will not resume"):
        vehicle.run(0.6, sends=False)         # the 3 s cut (vehicle time)


class StampFeeder:
    """A real-time stand-in for the vehicle's stamped telemetry (rate 1), which can be cut."""

    flight_clock = WALL_CLOCK   # a link's clock: this one runs in real time

    def __init__(self) -> None:
        self.callbacks: list = []
        self.cut = threading.Event()
        self.stop = threading.Event()
        self.t0 = time.monotonic()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def on_message(self, types, callback):
        self.callbacks.append(callback)
        return lambda: self.callbacks.remove(callback)

    def _run(self) -> None:
        while not self.stop.wait(0.005):
            if not self.cut.is_set():
                stamp = SimpleNamespace(time_boot_ms=int((time.monotonic() - self.t0) * 1000))
                for callback in list(self.callbacks):
                    callback(stamp)


def test_a_streamer_sends_nothing_after_its_stream_ended_even_when_the_link_returns() -> None:
    feeder = StampFeeder()
    clock = VehicleClock()
    watch = TelemetryWatch(feeder, clock)
    sent: list[tuple[float, object]] = []
    feeder.thread.start()
    try:
        deadline = time.monotonic() + 2.0
        while not (clock.ready and clock.span_s > 0.3) and time.monotonic() < deadline:
            time.sleep(0.01)
        streamer = SetpointStreamer(mav=mavlink.MAVLink(None, srcSystem=255), send=lambda m:
                                    sent.append((time.monotonic(), m)), clock=clock,
                                    source=lambda t: SetpointNed((1.0, 2.0, -3.0)),
                                    target_system=1, rate_hz=50.0, watch=watch,
                                    setpoint_timeout_s=0.2).start()
        time.sleep(0.3)
        cut_at = time.monotonic()
        feeder.cut.set()
        assert streamer.join(2.0), "the stream did not end"
        count = len(sent)
        feeder.cut.clear()                    # the link returns
        time.sleep(0.3)
    finally:
        feeder.stop.set()
        feeder.thread.join(1.0)
    assert isinstance(streamer.error, LinkLostError)
    assert 10 < count == len(sent) == streamer.sent
    # the last setpoint left within the timeout (plus a tick) of the last stamp
    assert sent[-1][0] - cut_at < 0.2 + 0.05
    assert watch.silence_wall_s() < 0.05     # telemetry is back, the stream is not


def test_stale_packets_during_a_cut_do_not_end_the_silence() -> None:
    vehicle = Vehicle()
    guard = guard_for(vehicle)
    newest_s = vehicle.vehicle_s
    vehicle.run(0.1, sends=False)
    vehicle.stamp(newest_s)                   # a duplicate of the last packet before the cut
    vehicle.stamp(newest_s - 0.3)             # and a reordered older one
    assert guard.watch.silence_wall_s(vehicle.now()) == pytest.approx(0.1)
    with pytest.raises(LinkLostError, match="no telemetry"):
        vehicle.run(0.15, sends=False)        # 1.25 s in all: past the timeout


def test_a_stalled_ground_station_ends_the_stream_even_when_the_stamps_look_fresh() -> None:
    vehicle = Vehicle()
    guard = guard_for(vehicle)
    # The ground station sends nothing for 0.3 s wall (1.5 s of vehicle time) while the
    # vehicle's messages keep arriving: the vehicle went past its timeout without a setpoint.
    vehicle.run(0.3, ground_sends=False)
    assert guard.watch.silence_wall_s(vehicle.now()) < 0.01
    with pytest.raises(LinkLostError, match=r"no setpoint sent for 1\.5 s .*stalled"):
        guard.check(vehicle.now())


def test_a_reboot_ends_the_stream_as_a_restart() -> None:
    vehicle = Vehicle()
    guard = guard_for(vehicle)
    vehicle.run(0.1, sends=False)
    vehicle.vehicle_s = 0.5                   # the new vehicle's clock starts again
    with pytest.raises(VehicleRestartError, match="time_boot_ms went back"):
        vehicle.run(0.05)
    assert guard.watch.restarted.is_set()


def test_stamp_interval_counts_fresh_stamps_only() -> None:
    vehicle = Vehicle()
    guard = guard_for(vehicle)
    vehicle.stamp(vehicle.vehicle_s)          # duplicates do not count
    assert guard.watch.stamp_interval_s() == pytest.approx(STAMP_PERIOD_S * SPEED, rel=1e-3)


def test_the_lead_starts_at_its_value_then_moves_at_most_one_step_per_tick() -> None:
    assert slew_toward(math.nan, 0.35, 0.002) == 0.35
    assert slew_toward(0.35, 0.5, 0.002) == pytest.approx(0.352)
    assert slew_toward(0.35, 0.349, 0.002) == pytest.approx(0.349)
    assert slew_toward(0.35, 0.0, 0.002) == pytest.approx(0.348)


class RebootingFeeder(StampFeeder):
    """StampFeeder whose vehicle, once the link returns, may have rebooted: its clock then
    resumes `set_back_s` below where it was, so time_boot_ms never goes back far enough to
    read as a reboot (a reboot lasting about as long as the vehicle had been up)."""

    def __init__(self) -> None:
        super().__init__()
        self.offset_s = 0.0
        self.queue_while_cut = False   # a stalled ground station: the stamps wait, then burst
        self.flush = threading.Event()  # deliver the backlog now, the link staying cut
        self._backlog: list[SimpleNamespace] = []

    def _run(self) -> None:
        while not self.stop.wait(0.005):
            now_s = time.monotonic() - self.t0 - self.offset_s
            stamp = SimpleNamespace(time_boot_ms=int(now_s * 1000))
            if self.cut.is_set():
                if self.queue_while_cut:
                    self._backlog.append(stamp)
                if self.flush.is_set():            # the backlog arrives late, then silence
                    self.flush.clear()
                    for queued in self._backlog:
                        for callback in list(self.callbacks):
                            callback(queued)
                    self._backlog = []
                    self.queue_while_cut = False
                continue
            for queued in self._backlog + [stamp]:
                for callback in list(self.callbacks):
                    callback(queued)
            self._backlog = []


@pytest.mark.parametrize("case", ["kept running", "rebooted", "stalled ground station"])
def test_a_vehicle_heard_again_is_a_restart_only_when_its_clock_did_not_run(case) -> None:
    rebooted = case == "rebooted"
    feeder = RebootingFeeder()
    clock = VehicleClock()
    watch = TelemetryWatch(feeder, clock)
    feeder.thread.start()
    try:
        deadline = time.monotonic() + 2.0
        while not (clock.ready and clock.span_s > 0.3) and time.monotonic() < deadline:
            time.sleep(0.01)
        feeder.queue_while_cut = case == "stalled ground station"
        feeder.cut.set()
        time.sleep(0.6)
        if rebooted:     # the new clock resumes just above the old one: not "went back"
            feeder.offset_s = 0.55
        feeder.cut.clear()
        flight = Flight(feeder, plan=None, options=FlyOptions(link_timeout_s=2.0))
        flight.clock, flight.watch, flight.setpoint_timeout_s = clock, watch, 0.2
        error = flight.explain_failure(LinkLostError("link lost: no telemetry"))
    finally:
        feeder.stop.set()
        feeder.thread.join(1.0)
    if rebooted:
        assert isinstance(error, VehicleRestartError)
        assert re.search(r"heard again after 0\.[6-9] s \(wall\) of silence, its clock "
                         r"0\.[4-6] s behind where it would be", str(error)), error
    elif case == "kept running":   # its clock jumped by the silence
        assert type(error) is LinkLostError and "heard again after 0." in str(error), error
    else:                          # the backlog shows no jump: the silence was ours
        assert type(error) is LinkLostError and str(error).endswith("; heard again"), error


def test_a_late_backlog_then_silence_then_a_reboot_is_a_restart() -> None:
    """The old vehicle's last stamps reach us late in one burst (a relay starved of CPU) and
    it falls silent again; then the rebooted vehicle is heard. The burst is not the vehicle
    heard again: the reboot it was hiding is reported."""
    feeder = RebootingFeeder()
    clock = VehicleClock()
    watch = TelemetryWatch(feeder, clock)
    feeder.thread.start()
    timers: list[threading.Timer] = []
    try:
        deadline = time.monotonic() + 2.0
        while not (clock.ready and clock.span_s > 0.3) and time.monotonic() < deadline:
            time.sleep(0.01)
        feeder.queue_while_cut = True
        feeder.cut.set()
        time.sleep(0.9)

        def reboot() -> None:           # the new clock starts near 0: it went back
            feeder.offset_s = time.monotonic() - feeder.t0 - 0.05
            feeder.cut.clear()
        timers = [threading.Timer(0.05, feeder.flush.set), threading.Timer(0.8, reboot)]
        for timer in timers:
            timer.start()
        flight = Flight(feeder, plan=None, options=FlyOptions(link_timeout_s=3.0))
        flight.clock, flight.watch, flight.setpoint_timeout_s = clock, watch, 0.2
        error = flight.explain_failure(LinkLostError("link lost: no telemetry"))
    finally:
        for timer in timers:
            timer.cancel()
        feeder.stop.set()
        feeder.thread.join(1.0)
    assert isinstance(error, VehicleRestartError), error
    assert "time_boot_ms went back" in str(error), error


def test_setpoints_go_no_further_than_a_few_stamps_beyond_the_last_one_heard() -> None:
    """A silence shorter than the timeout is ridden out, but the setpoints stop advancing
    past the last stamp heard + max(4 stamp intervals, 0.2 s, 20 ms of wall time): a simulator
    that stalled (its clock stopped) wakes up to a setpoint 0.2 s ahead, not 0.5 s."""
    vehicle = Vehicle()
    clock = VehicleClock()
    watch = TelemetryWatch(vehicle, clock, now=vehicle.now)
    vehicle.run(1.0)
    sent: list = []
    streamer = SetpointStreamer(mav=mavlink.MAVLink(None, srcSystem=255), send=sent.append,
                                clock=clock, source=lambda t: SetpointNed((t, 0.0, 0.0)),
                                target_system=1, watch=watch, setpoint_timeout_s=TIMEOUT_S,
                                now=vehicle.now)
    assert streamer.tick(clock.vehicle_s(vehicle.now()))
    assert sent[-1].time_boot_ms / 1000 == pytest.approx(vehicle.vehicle_s, abs=0.003)
    last_heard_s = vehicle.vehicle_s
    vehicle.run(0.1, sends=False)              # 0.5 s of vehicle time unheard
    assert clock.vehicle_s(vehicle.now()) == pytest.approx(last_heard_s + 0.5, abs=0.003)
    assert streamer.tick(clock.vehicle_s(vehicle.now()))
    limit_s = last_heard_s + max(4 * STAMP_PERIOD_S * SPEED, 0.2, 0.02 * SPEED)   # 0.2 s
    assert sent[-1].time_boot_ms / 1000 == pytest.approx(limit_s, abs=0.002)
    assert sent[-1].x == pytest.approx(limit_s, abs=0.002)
    vehicle.run(0.02)                          # heard again: back on the vehicle's clock
    assert streamer.tick(clock.vehicle_s(vehicle.now()))
    assert sent[-1].time_boot_ms / 1000 == pytest.approx(vehicle.vehicle_s, abs=0.003)

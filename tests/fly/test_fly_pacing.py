"""Pacing on the vehicle clock, driven by synthetic clocks (no real sleeps)."""

from __future__ import annotations

import numpy as np
import pytest

from mavplan.link.pacing import DeadlinePacer, VehicleClock, VehicleRestartError, pace


class SyntheticWorld:
    """A wall clock, a vehicle clock running `speed`× faster (plus a crystal skew), and a
    telemetry stream whose stamps arrive with random delay and occasional large spikes.

    `sleep(d)` advances the wall clock by `d` plus a random oversleep and delivers every
    stamp that arrived meanwhile to `clock`.
    """

    def __init__(self, clock: VehicleClock, speed: float, seed: int,
                 telemetry_hz: float = 50.0, skew_ppm: float = 40.0) -> None:
        self.clock = clock
        self.rate = speed * (1 + skew_ppm * 1e-6)
        self.rng = np.random.default_rng(seed)
        self.wall_s = 1000.0
        self.vehicle0_s = 12.345
        self.telemetry_period_s = 1.0 / telemetry_hz
        self.next_emit_wall_s = self.wall_s
        self._oversleep: list[float] = []

    def vehicle_s(self, wall_s: float) -> float:
        return self.vehicle0_s + self.rate * (wall_s - 1000.0)

    def _delay_s(self) -> float:
        delay = 0.0002 + self.rng.exponential(0.001)
        if self.rng.random() < 0.02:
            delay += self.rng.uniform(0.02, 0.08)  # a busy machine
        return delay

    def advance_to(self, wall_s: float) -> None:
        pending = []
        while self.next_emit_wall_s <= wall_s:
            emitted = self.next_emit_wall_s
            stamp_ms = int(self.vehicle_s(emitted) * 1000)  # time_boot_ms truncates
            pending.append((emitted + self._delay_s(), stamp_ms))
            self.next_emit_wall_s += self.telemetry_period_s
        for arrival, stamp_ms in sorted(pending):
            self.clock.observe(arrival, stamp_ms)
        self.wall_s = wall_s

    def now(self) -> float:
        return self.wall_s

    def sleep(self, seconds: float) -> None:
        if not self._oversleep:   # drawn in blocks: scalar draws would dominate the run time
            block = self.rng.uniform(0.0, 0.002, 4096)
            block[self.rng.random(4096) < 0.01] += 0.010
            self._oversleep = block.tolist()
        self.advance_to(self.wall_s + seconds + self._oversleep.pop())


@pytest.mark.parametrize("speed", [1.0, 5.0, 20.0])
def test_rate_estimate_within_one_percent(speed: float) -> None:
    clock = VehicleClock()
    world = SyntheticWorld(clock, speed, seed=int(speed))
    world.advance_to(world.wall_s + 1.0)
    assert clock.ready
    assert clock.rate == pytest.approx(world.rate, rel=0.01)
    world.advance_to(world.wall_s + 5.0)
    assert clock.rate == pytest.approx(world.rate, rel=0.002)
    # The current vehicle time is known to within a few ms of wall time, times the speed.
    error_wall_s = abs(clock.vehicle_s(world.wall_s) - world.vehicle_s(world.wall_s)) / speed
    assert error_wall_s < 0.003


@pytest.mark.parametrize("speed", [5.0, 20.0])
def test_deadline_pacing_has_no_drift_over_1e5_ticks(speed: float) -> None:
    clock = VehicleClock()
    world = SyntheticWorld(clock, speed, seed=7, telemetry_hz=10.0)
    world.advance_to(world.wall_s + 1.0)
    period_s = 0.02
    pacer = DeadlinePacer(period_s, start_s=clock.vehicle_s(world.now()) + 0.1)
    n_ticks = 100_000
    lateness = np.empty(n_ticks)
    indices = np.empty(n_ticks, dtype=np.int64)
    count = 0

    def tick(deadline_s: float, k: int) -> bool:
        nonlocal count
        lateness[count] = world.vehicle_s(world.now()) - deadline_s
        indices[count] = k
        count += 1
        return count < n_ticks

    pace(clock, pacer, tick, now=world.now, sleep=world.sleep)
    lateness = lateness[:count]
    # Vehicle-time lateness stays bounded by the wake-up jitter (× speed) and does not grow.
    # (1 % of the wake-ups oversleep by 10 ms: they set the tail.)
    assert np.percentile(np.abs(lateness), 95) < 0.004 * speed
    assert np.max(np.abs(lateness)) < 0.020 * speed
    assert abs(np.mean(lateness[-1000:]) - np.mean(lateness[1000:2000])) < 0.001 * speed
    # Every tick index is there once; at 20× some are skipped (a 10 ms oversleep is 0.2 s
    # of vehicle time), never doubled.
    assert np.all(np.diff(indices[:count]) >= 1)
    assert clock.steps == 0 and pacer.rewound == 0   # delay spikes are not slips
    last_deadline = pacer.start_s + indices[count - 1] * period_s
    assert world.vehicle_s(world.now()) - last_deadline < 0.004 * speed + period_s
    if speed == 5.0:   # a 10 ms oversleep is 50 ms of vehicle time: 1-2 ticks skipped
        assert pacer.missed < 0.02 * n_ticks


def test_pacer_skips_instead_of_bursting() -> None:
    pacer = DeadlinePacer(0.02, start_s=10.0)
    pacer.advance(10.005)          # on time: next tick
    assert pacer.tick == 1 and pacer.missed == 0
    pacer.advance(10.131)          # woke 0.111 s after tick 1's deadline (10.02)
    # Ticks 2..5 are dropped; tick 6 (10.12) is less than a period late and runs now.
    assert pacer.missed == 4 and pacer.tick == 6
    assert pacer.deadline_s == pytest.approx(10.0 + pacer.tick * 0.02)


def test_restart_is_detected_and_reordering_is_not() -> None:
    clock = VehicleClock()
    for i in range(100):
        clock.observe(100.0 + i * 0.02, 50_000 + i * 20)
    clock.observe(102.01, 51_950)  # a stamp 30 ms late: reordering, fine
    with pytest.raises(VehicleRestartError, match="time_boot_ms went back"):
        clock.observe(102.02, 120)


def test_estimate_follows_a_vehicle_that_stalls_and_catches_up() -> None:
    """A simulator starved of CPU stops for 0.3 s and then carries on from where it was
    (its clock now 1.5 s behind the old line): "vehicle now" must follow within a fraction
    of a second, and the rate stay right."""
    clock = VehicleClock()
    rng = np.random.default_rng(3)
    speed, wall, period = 5.0, 0.0, 0.004
    vehicle = 0.0
    errors = []
    while wall < 8.0:
        stalled = 3.0 <= wall < 3.3
        if not stalled:
            target = speed * wall - (0.0 if wall < 3.0 else 0.3 * speed)
            vehicle = max(vehicle, target)
            clock.observe(wall + 0.0002 + rng.exponential(0.0005), int(vehicle * 1000))
        if wall > 1.0 and not 3.0 <= wall < 3.6:
            errors.append(abs(clock.vehicle_s(wall) - vehicle))
        wall += period
    assert max(errors) < 0.05 * speed            # < 50 ms of wall time, outside the event
    assert clock.rate == pytest.approx(speed, rel=0.01)


def _fly_stall(*, vehicle_stalls: bool, stall_s: float = 0.1, speed: float = 5.0,
               drain_s: float = 0.0):
    """300 Hz of stamps at `speed`×; at wall 3.0 s either the vehicle stops for `stall_s`
    (a simulator starved of CPU: its clock slips) or the ground station does (the stamps
    queue, then are handled one by one over `drain_s` of wall time). Returns the clock and,
    per stamp handled after the event, (wall s since the event ended, |estimate − vehicle|
    in wall s)."""
    clock = VehicleClock()
    rng = np.random.default_rng(11)
    wall, period = 0.0, 1.0 / 300.0
    queued: list[int] = []
    after: list[tuple[float, float]] = []

    def truth_s(at_wall_s: float) -> float:
        slipped = vehicle_stalls and at_wall_s >= 3.0 + stall_s
        return speed * (at_wall_s - (stall_s if slipped else 0.0))

    while wall < 5.0:
        in_stall = 3.0 <= wall < 3.0 + stall_s
        if in_stall and not vehicle_stalls:
            queued.append(int(truth_s(wall) * 1000))
        elif not in_stall:
            if queued:                           # the backlog, handled one by one
                for k, stamp_ms in enumerate(queued):
                    handled_s = wall + k * drain_s / len(queued)
                    clock.observe(handled_s, stamp_ms)
                    after.append((handled_s - 3.0 - stall_s,
                                  abs(clock.vehicle_s(handled_s) - truth_s(handled_s)) / speed))
                queued.clear()
                wall += drain_s
            clock.observe(wall + 0.0002 + rng.exponential(0.0003), int(truth_s(wall) * 1000))
            if wall >= 3.0 + stall_s:
                after.append((wall - 3.0 - stall_s,
                              abs(clock.vehicle_s(wall) - truth_s(wall)) / speed))
        wall += period
    return clock, np.asarray(after)


def test_a_vehicle_clock_slip_is_followed_within_a_few_stamps() -> None:
    """A 0.1 s simulator stall at 5× puts its clock 0.5 s behind the old line. The estimate
    re-anchors once stamps over 12 ms show it (it used to take the 0.3 s window)."""
    clock, after = _fly_stall(vehicle_stalls=True)
    assert clock.steps == 1
    assert after[after[:, 0] < 0.012][:, 1].max() == pytest.approx(0.1, abs=0.01)
    settled = after[(after[:, 0] >= 0.02) & (after[:, 0] < 0.5)]
    assert settled[:, 1].max() < 0.001                    # < 1 ms of wall time off
    # The rate's median still sees the step for a window (3 s): off by < 5 ms meanwhile.
    assert after[after[:, 0] >= 0.02][:, 1].max() < 0.005


@pytest.mark.parametrize("drain_s", [0.0, 0.03, 0.045])
def test_a_ground_station_stall_is_not_taken_for_a_slip(drain_s: float) -> None:
    """The same 0.1 s stall on the ground station's side: the backlog is old, its stamps
    run faster than the clock while it drains (at once, or slowly on a loaded machine, down
    to twice the clock's rate), so the vehicle clock did not move and neither does the
    estimate (a false slip would send the setpoints 0.5 s back along the plan)."""
    clock, after = _fly_stall(vehicle_stalls=False, drain_s=drain_s)
    assert clock.steps == 0
    assert after[:, 1].max() < 0.002


def test_a_slip_sends_the_pacer_back_to_the_present() -> None:
    pacer = DeadlinePacer(0.02, start_s=10.0)
    pacer.tick = 50                                   # deadline 11.0
    pacer.advance(10.55)                              # no slip: only forward
    assert pacer.tick == 51 and pacer.rewound == 0
    pacer.advance(10.55, slipped=True)                # the vehicle is 0.47 s behind tick 52
    assert pacer.tick == 28 and pacer.rewound == 24
    assert 0 <= pacer.deadline_s - 10.55 < 0.02

"""The flight clock: the lockstep clock's waits advance the world, bounded; the setpoint
streamer runs from its hook with no thread; the wall clock waits as before."""

from __future__ import annotations

import math
import queue
import threading
import time

import pytest

from mavplan.link._mavlink import mavlink
from mavplan.link.clock import WALL_CLOCK, LockstepClock, SimulatedTimeSpent
from mavplan.link.pacing import VehicleClock
from mavplan.link.streamer import SetpointNed, SetpointStreamer


def test_lockstep_waits_step_the_world_then_run_the_hooks_in_order() -> None:
    calls: list[tuple[str, float]] = []
    clock = LockstepClock(lambda: calls.append(("world", clock.now_s())), period_s=0.01)
    clock.on_advance(lambda now: calls.append(("a", now)))
    remove_b = clock.on_advance(lambda now: calls.append(("b", now)))
    clock.sleep_s(0.03)
    assert clock.periods == 3 and math.isclose(clock.now_s(), 0.03)
    # the world sees the time before its period, the hooks the time after it
    assert calls[:3] == [("world", 0.0), ("a", 0.01), ("b", 0.01)]
    remove_b()
    clock.sleep_s(0.01)
    assert [name for name, _ in calls[-2:]] == ["world", "a"]


def test_lockstep_wait_for_returns_as_soon_as_ready_and_is_bounded() -> None:
    clock = LockstepClock(lambda: None, period_s=0.01)
    assert clock.wait_for(lambda: clock.now_s() >= 0.25, timeout_s=1.0)
    assert clock.periods == 25
    assert not clock.wait_for(lambda: False, timeout_s=0.5)
    assert clock.periods == 75                       # exactly the timeout, then False
    assert clock.wait_for(lambda: True, timeout_s=0.0) and clock.periods == 75
    with pytest.raises(ValueError):
        clock.wait_for(lambda: False, timeout_s=math.inf)


def test_lockstep_take_receives_what_a_hook_delivers_meanwhile() -> None:
    clock = LockstepClock(lambda: None, period_s=0.01)
    items: queue.Queue[float] = queue.Queue()
    clock.on_advance(lambda now: items.put(now) if clock.periods == 40 else None)
    assert math.isclose(clock.take(items, timeout_s=1.0), 0.4)
    with pytest.raises(queue.Empty):
        clock.take(items, timeout_s=0.2)
    assert clock.periods == 60


def test_a_hook_may_not_wait_and_simulated_time_is_bounded() -> None:
    clock = LockstepClock(lambda: None, period_s=0.01, max_s=1.0)
    unhook = clock.on_advance(lambda now: clock.sleep_s(0.01))
    with pytest.raises(RuntimeError, match="may not wait"):
        clock.sleep_s(0.01)
    unhook()
    with pytest.raises(SimulatedTimeSpent):
        clock.wait_for(lambda: False, timeout_s=5.0)
    assert math.isclose(clock.now_s(), 1.0)


def test_the_streamer_sends_from_the_lockstep_hook_at_its_rate_without_a_thread() -> None:
    clock = LockstepClock(lambda: None, period_s=0.01)
    vehicle_clock = VehicleClock()
    for k in range(5):                    # a vehicle whose clock is 100 s ahead, rate 1
        vehicle_clock.observe(k * 0.1, 100_000 + k * 100)
    clock.sleep_s(0.4)
    sent: list = []
    evaluated: list[float] = []

    def source(vehicle_s: float) -> SetpointNed:
        evaluated.append(vehicle_s)
        return SetpointNed(position_ned_m=(0.0, 0.0, -5.0))
    streamer = SetpointStreamer(mav=mavlink.MAVLink(None, srcSystem=255), send=sent.append,
                                clock=vehicle_clock, source=source, target_system=1,
                                rate_hz=50.0, flight_clock=clock)
    threads = threading.active_count()
    streamer.start()
    assert streamer.running and threading.active_count() == threads
    clock.sleep_s(1.0)
    # the first at the start (due on the first step), then one every 20 ms up to 1 s on
    assert len(sent) == 51 and streamer.missed == 0
    # the start (100.40 s) is sent on the next step, for the vehicle time then; after it,
    # one setpoint per 20 ms of vehicle time, stamped with it
    assert math.isclose(evaluated[0], 100.41, abs_tol=1e-6)
    steps = [b - a for a, b in zip(evaluated[1:], evaluated[2:])]
    assert all(math.isclose(step, 0.02, abs_tol=1e-6) for step in steps)
    assert sent[-1].time_boot_ms == int(evaluated[-1] * 1000)
    assert streamer.stop() and not streamer.running
    clock.sleep_s(0.5)
    assert len(sent) == 51                 # nothing after stop


def test_the_wall_clock_waits_in_real_time_and_has_no_advance_hook() -> None:
    assert WALL_CLOCK.on_advance(lambda now: None) is None
    started = time.monotonic()
    assert not WALL_CLOCK.wait_for(lambda: False, timeout_s=0.05, poll_s=0.01)
    assert 0.05 <= time.monotonic() - started < 1.0
    items: queue.Queue[int] = queue.Queue()
    items.put(7)
    assert WALL_CLOCK.take(items, 0.1) == 7
    with pytest.raises(queue.Empty):
        WALL_CLOCK.take(items, 0.01)

"""The ground station's clock: what every wait of a flight waits on.

A `FlightClock` tells the time (`now_s`, monotonic seconds) and does the waiting: `sleep_s`,
`wait_for(ready, timeout_s)` (True once `ready()` holds, False when the timeout passed),
`take(queue, timeout_s)` (the next item, queue.Empty after the timeout). Every wait is
bounded by its timeout.

- `WallClock` (`WALL_CLOCK`, the default everywhere) is the machine's monotonic clock;
  background threads (the receive loop, the setpoint streamer, the TIMESYNC meter) do the
  work while the caller sleeps. This is how `mavplan fly` runs.
- `LockstepClock` is simulated time for one thread that runs both ends of a simulated link
  (a campaign run). Its time moves only when something waits: each wait advances the world
  one control period at a time (`advance_world()`: the simulated vehicle handles the
  packets due and steps its physics, a period of `period_s`), then runs the advance hooks
  (`on_advance`: the polled Connection receiving, the streamer and the meter doing what is
  due), until the wait is over. Nothing reads the wall clock, so a seed flies the same
  flight, to the bit, on any machine. A hook must not wait (it runs inside a wait); the
  total simulated time is bounded (`max_s`), so no flight can run for ever.

Who runs a periodic duty asks `on_advance(hook)`: the lockstep clock calls `hook(now_s)`
after every period and returns the function that unregisters it; the wall clock returns
None, and the duty runs its own thread as it always has.
"""

from __future__ import annotations

import math
import queue
import time
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

from mavplan.errors import LinkError

__all__ = ["FlightClock", "LockstepClock", "SimulatedTimeSpent", "WALL_CLOCK", "WallClock"]

Hook = Callable[[float], None]


@runtime_checkable
class FlightClock(Protocol):
    """Time and waiting for the ground station (module docstring). Seconds throughout."""

    def now_s(self) -> float:
        """Monotonic seconds (an arbitrary origin)."""

    def now_ns(self) -> int:
        """The same time in integer nanoseconds (TIMESYNC stamps)."""

    def sleep_s(self, seconds: float) -> None:
        """Let `seconds` pass."""

    def wait_for(self, ready: Callable[[], bool], timeout_s: float, *,
                 poll_s: float = 0.02) -> bool:
        """Until `ready()` (True) or `timeout_s` has passed (False); the wall clock looks
        every `poll_s`."""

    def take(self, items: "queue.Queue[Any]", timeout_s: float) -> Any:
        """The next item of `items`; queue.Empty after `timeout_s`."""

    def on_advance(self, hook: Hook) -> Callable[[], None] | None:
        """Call `hook(now_s)` after each step of simulated time (the unregister function),
        or None when time moves by itself (run a thread)."""


class WallClock:
    """The machine's monotonic clock; waits sleep (or block on the queue)."""

    def now_s(self) -> float:
        return time.monotonic()

    def now_ns(self) -> int:
        return time.monotonic_ns()

    def sleep_s(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)

    def wait_for(self, ready: Callable[[], bool], timeout_s: float, *,
                 poll_s: float = 0.02) -> bool:
        deadline = time.monotonic() + timeout_s
        while not ready():
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            time.sleep(min(poll_s, left))
        return True

    def take(self, items: "queue.Queue[Any]", timeout_s: float) -> Any:
        return items.get(timeout=max(timeout_s, 0.0))

    def on_advance(self, hook: Hook) -> None:
        return None


WALL_CLOCK = WallClock()
"""The default clock of every Connection (stateless: one is enough)."""


class SimulatedTimeSpent(LinkError):
    """A lockstep flight reached its clock's `max_s` of simulated time."""


class LockstepClock:
    """Simulated time advanced by waiting (module docstring).

    advance_world(): one period of the far end (called before the time moves on);
    period_s: the step (the simulator's control period); max_s: the most simulated time
    this clock may reach (SimulatedTimeSpent past it).
    """

    def __init__(self, advance_world: Callable[[], None], *, period_s: float = 0.01,
                 max_s: float = 3600.0) -> None:
        if not (period_s > 0 and math.isfinite(period_s)) or not max_s > 0:
            raise ValueError("period_s must be positive and finite, max_s positive")
        self._advance_world = advance_world
        self.period_s = period_s
        self.max_s = max_s
        self.periods = 0
        # Replaced, never changed in place: a step runs the hooks of the tuple it began with
        # (one added meanwhile waits for the next step) without copying it every period.
        self._hooks: tuple[Hook, ...] = ()
        self._in_step = False

    def now_s(self) -> float:
        # From the period count, not by repeated addition: exact to one rounding.
        return self.periods * self.period_s

    def now_ns(self) -> int:
        return int(round(self.now_s() * 1e9))

    def on_advance(self, hook: Hook) -> Callable[[], None]:
        self._hooks = (*self._hooks, hook)

        def unregister() -> None:
            hooks = list(self._hooks)
            if hook in hooks:
                hooks.remove(hook)
                self._hooks = tuple(hooks)
        return unregister

    def step(self) -> None:
        """One period: the world, then the time, then every hook (in registration order)."""
        self._run_periods(1)

    def _run_periods(self, count: int) -> None:
        """`count` steps in a row (none if `count` ≤ 0): nothing else runs between them."""
        if count <= 0:
            return
        if self._in_step:
            raise RuntimeError("a lockstep hook may not wait: it runs inside a wait")
        self._in_step = True
        try:
            for _ in range(count):
                if self.periods * self.period_s >= self.max_s:   # now_s()
                    raise SimulatedTimeSpent(f"simulated time ran out ({self.max_s:g} s)")
                self._advance_world()
                self.periods += 1
                now = self.periods * self.period_s   # now_s()
                hooks = self._hooks
                for hook in hooks:
                    # One an earlier hook removed does not run (the tuple is new once one was).
                    if self._hooks is hooks or hook in self._hooks:
                        hook(now)
        finally:
            self._in_step = False

    def _periods_in(self, seconds: float) -> int:
        if not math.isfinite(seconds):
            raise ValueError(f"a lockstep wait needs a finite time, got {seconds!r}")
        return max(0, math.ceil(seconds / self.period_s - 1e-9))

    def sleep_s(self, seconds: float) -> None:
        self._run_periods(self._periods_in(seconds))

    def wait_for(self, ready: Callable[[], bool], timeout_s: float, *,
                 poll_s: float = 0.02) -> bool:
        end = self.periods + self._periods_in(timeout_s)
        while not ready():
            if self.periods >= end:
                return False
            self.step()
        return True

    def take(self, items: "queue.Queue[Any]", timeout_s: float) -> Any:
        if not self.wait_for(lambda: not items.empty(), timeout_s):
            raise queue.Empty
        return items.get_nowait()

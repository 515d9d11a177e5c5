"""Pacing on the vehicle's clock: a wall-to-vehicle clock estimator and a deadline pacer.

The vehicle stamps its telemetry with `time_boot_ms` on its own clock. A `sitl --speed K`
vehicle runs K times faster than the wall clock, and a real autopilot's crystal drifts a
little. `VehicleClock` fits `vehicle_s = intercept_s + rate · (wall_s - wall_ref_s)` to the
stamps it sees; `DeadlinePacer` schedules ticks at `start + k·period` in vehicle time and
turns each into a wall-clock deadline through the current fit. Deadlines come from the tick
index, never from the time a tick actually ran, so late wake-ups never accumulate as drift.

Everything here is pure: callers pass wall times in; `pace()` takes injectable `now`/`sleep`
so tests can drive it with synthetic clocks.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mavplan.errors import LinkError


class VehicleRestartError(LinkError):
    """The vehicle's `time_boot_ms` went back: it rebooted mid-flight."""


@dataclass(frozen=True)
class ClockFit:
    """`vehicle_s = intercept_s + rate · (wall_s - wall_ref_s)`; rate is vehicle s per wall s."""

    wall_ref_s: float
    intercept_s: float
    rate: float

    def vehicle_s(self, wall_s: float) -> float:
        return self.intercept_s + self.rate * (wall_s - self.wall_ref_s)

    def wall_s(self, vehicle_s: float) -> float:
        return self.wall_ref_s + (vehicle_s - self.intercept_s) / self.rate


class VehicleClock:
    """Estimates the vehicle's clock from (wall receive time, vehicle stamp) pairs.

    A stamp arrives after it was made (transport and scheduling delay ≥ 0), so every
    observation lies on or below the true line in the (wall, vehicle) plane. The fit uses,
    per wall-time bucket, only the observation with the least delay (the upper envelope):
    - the rate is the median of the slopes between envelope points a few buckets apart, so
      delay spikes from a busy machine do not bias it; a step in the vehicle's clock (a
      simulator that stalled) bends it while the step is in the window (a 0.5 s slip at
      5×: about 5 % for 3 s), and the offset's refits absorb that;
    - the offset is anchored on the least-delayed stamp of the last `recent_s` seconds, so
      "vehicle time now" follows such a step within a fraction of a second;
    - a step back is followed sooner: once `step_samples` stamps in a row, spread over at
      least `step_wall_s`, all lie further below the fit than the stamps' usual scatter
      (`step_scatter_factor` × the median delay, at least `step_floor_wall_s` and at most
      `step_cap_wall_s`), the vehicle has slipped (a simulator starved of CPU): the offset
      is re-anchored on the latest stamp, and the stamps after it raise it at once (a stamp
      above the fit refits at once). Acting on a false slip would send the setpoints back
      along the plan, so a ground station's backlog must not pass for one: while it is
      drained its stamps advance faster than the clock (a run advancing more than twice
      the rate is not a slip), and its last stamp is fresh. The floor (5 ms of wall time)
      is above the hiccups a simulator catches up on by itself (`sitl` bursts up to 10 ms of
      wall time at 5×).

    `window_s` (wall seconds) bounds memory and lets a rate change be followed;
    `restart_tolerance_s` is how late (wall seconds, so scaled by the rate in vehicle
    seconds) a stamp may be before going back counts as a reboot rather than a delay.
    """

    def __init__(self, window_s: float = 3.0, bucket_s: float = 0.1, recent_s: float = 0.3,
                 restart_tolerance_s: float = 1.0, initial_rate: float = 1.0,
                 refit_interval_s: float = 0.05, step_samples: int = 3,
                 step_wall_s: float = 0.012, step_scatter_factor: float = 4.0,
                 step_floor_wall_s: float = 0.005, step_cap_wall_s: float = 0.03) -> None:
        self.window_s = window_s
        self.bucket_s = bucket_s
        self.recent_s = recent_s
        self.restart_tolerance_s = restart_tolerance_s
        self.refit_interval_s = refit_interval_s
        self.step_samples = step_samples
        self.step_wall_s = step_wall_s
        self.step_scatter_factor = step_scatter_factor
        self.step_floor_wall_s = step_floor_wall_s
        self.step_cap_wall_s = step_cap_wall_s
        self._scatter_s = 0.0             # median delay below the fit, vehicle seconds
        self._anchor_wall_s = -math.inf   # the offset uses no stamp received before this
        self._low_run: list[tuple[float, float]] = []   # (wall, vehicle) s of the low run
        self.steps = 0                    # slips re-anchored on
        # The window's stamps, oldest first: receive (wall) and vehicle seconds, side by side
        # (two flat deques: an array is made of each in one go at a refit).
        self._walls: deque[float] = deque()
        self._vehicles: deque[float] = deque()
        self._rate = initial_rate
        self._fit: ClockFit | None = None
        self._last_fit_wall_s = -math.inf
        self._max_vehicle_s = -math.inf
        self.count = 0

    # -- input -----------------------------------------------------------------------------
    def observe(self, wall_s: float, time_boot_ms: int | float) -> None:
        """Add one stamp received at `wall_s`. Raises VehicleRestartError on a reboot."""
        vehicle_s = float(time_boot_ms) / 1000.0
        rate, max_vehicle_s = self._rate, self._max_vehicle_s
        # (`a if a > b else b`: max() without its call, NaN included: max(1.0, nan) is 1.0)
        tolerance_s = self.restart_tolerance_s * (rate if rate > 1.0 else 1.0)
        if vehicle_s < max_vehicle_s - tolerance_s:
            raise VehicleRestartError(
                f"vehicle restarted: time_boot_ms went back from "
                f"{max_vehicle_s * 1000:.0f} to {time_boot_ms:.0f}")
        if vehicle_s > max_vehicle_s:
            self._max_vehicle_s = vehicle_s
        walls, vehicles = self._walls, self._vehicles
        walls.append(wall_s)
        vehicles.append(vehicle_s)
        self.count += 1
        horizon_s = wall_s - self.window_s
        while walls and walls[0] < horizon_s:
            walls.popleft()
            vehicles.popleft()
        if self._fit is None or wall_s - self._last_fit_wall_s >= self.refit_interval_s \
                or self._stepped(wall_s, vehicle_s):
            self._refit()
            self._last_fit_wall_s = wall_s

    def _stepped(self, wall_s: float, vehicle_s: float) -> bool:
        """Whether this stamp shows the fit is off now: above it, or ending a run of
        stamps below it that a delay cannot explain (then the offset is re-anchored)."""
        fit = self._fit
        assert fit is not None
        below_s = fit.vehicle_s(wall_s) - vehicle_s
        rate = fit.rate
        # Capped: stamps falling ever further below (a simulator running slower than its
        # speed) widen the scatter, which must not hide the slip it is.
        tolerance_s = min(max(self.step_scatter_factor * self._scatter_s,
                              self.step_floor_wall_s * rate), self.step_cap_wall_s * rate)
        run = self._low_run
        if below_s < -tolerance_s:           # the vehicle is ahead of the fit: refit now
            run.clear()
            return True
        if below_s <= tolerance_s:
            if run:
                run.clear()
            return False
        run.append((wall_s, vehicle_s))
        span_wall_s = wall_s - run[0][0]
        if len(run) < self.step_samples or span_wall_s < self.step_wall_s:
            return False
        if vehicle_s - run[0][1] > 2.0 * rate * span_wall_s:
            # The stamps run faster than the clock: a backlog being drained (a ground
            # station starved of CPU), not a vehicle that slipped. Its last stamp decides.
            del run[:-1]
            return False
        # From this stamp on: the first of the run may be a stamp merely delayed before the
        # slip, and would hold the offset on the old line.
        self._anchor_wall_s = wall_s
        self._low_run.clear()
        self.steps += 1
        return True

    # -- output ----------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        """True once the stamps span at least two buckets, so the rate is measured."""
        return len(self._walls) >= 4 and self.span_s >= 2 * self.bucket_s

    @property
    def span_s(self) -> float:
        walls = self._walls
        return walls[-1] - walls[0] if walls else 0.0

    @property
    def rate(self) -> float:
        """Vehicle seconds per wall second (≈ K for `sitl --speed K`)."""
        fit = self._fit
        return (fit if fit is not None else self.fit).rate

    @property
    def fit(self) -> ClockFit:
        if self._fit is None:
            raise LinkError("no vehicle time stamps received yet")
        return self._fit

    # Read several times a control period (the streamer, the flight's monitor): the fit is
    # taken straight, the property only raises when there is none.
    def vehicle_s(self, wall_s: float) -> float:
        fit = self._fit
        return (fit if fit is not None else self.fit).vehicle_s(wall_s)

    def wall_s(self, vehicle_s: float) -> float:
        fit = self._fit
        return (fit if fit is not None else self.fit).wall_s(vehicle_s)

    # -- fitting ---------------------------------------------------------------------------
    def _refit(self) -> None:
        count = len(self._walls)
        wall = np.fromiter(self._walls, dtype=float, count=count)
        vehicle = np.fromiter(self._vehicles, dtype=float, count=count)
        wall_ref = float(wall[-1])
        dw = wall - wall_ref
        rate = self._rate
        if self.ready:
            rate = self._fit_rate(wall, vehicle, dw, rate)
            self._rate = rate
        residual = vehicle - rate * dw
        recent = (dw >= -self.recent_s) & (wall >= self._anchor_wall_s)
        if not recent.any():
            recent = dw >= -self.recent_s
        residual = residual[recent]
        intercept = float(residual.max())
        self._scatter_s = _median(intercept - residual)
        self._fit = ClockFit(wall_ref_s=wall_ref, intercept_s=intercept, rate=rate)

    def _fit_rate(self, wall: np.ndarray, vehicle: np.ndarray, dw: np.ndarray,
                  rate: float) -> float:
        """Median slope between upper-envelope points a third of the buckets apart (wall,
        vehicle, dw: (N,) seconds). All the window's stamps count, slips or not: a simulator
        short of CPU slips again and again, and its rate must be followed, not held."""
        bucket = np.floor((wall - wall[0]) / self.bucket_s).astype(np.int64)
        changed = bucket[1:] != bucket[:-1]
        starts = np.concatenate(([0], np.flatnonzero(changed) + 1))
        bucket = np.concatenate(([0], np.cumsum(changed)))  # 0, 1, 2... per bucket
        for _ in range(2):  # the envelope depends on the rate: iterate once more
            picks = _envelope(vehicle - rate * dw, bucket, starts)
            if len(picks) < 2:
                break
            gap = max(1, len(picks) // 3)
            picked_vehicle, picked_wall = vehicle[picks], wall[picks]
            slopes = ((picked_vehicle[gap:] - picked_vehicle[:-gap])
                      / (picked_wall[gap:] - picked_wall[:-gap]))
            slope = _median(slopes)
            if not slope > 0 or slope == rate:
                break    # the rate stays: once more would find the same envelope and slope
            rate = slope
        return rate


def _envelope(residual: np.ndarray, bucket: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Index of the largest residual in each bucket (first one on ties); `bucket` (N,)
    holds consecutive bucket numbers 0..B-1, `starts` (B,) where each bucket begins."""
    top = np.maximum.reduceat(residual, starts)
    hits = np.flatnonzero(residual == top[bucket])
    hit_buckets = bucket[hits]
    first = np.concatenate(([True], hit_buckets[1:] != hit_buckets[:-1]))
    return hits[first]


def _median(values: np.ndarray) -> float:
    """`float(np.median(values))` of a non-empty (N,) array, to the bit, by one sort (a
    tenth of np.median's cost on the few dozen values of a refit): the middle value, or the
    mean of the middle two; NaN if any value is NaN (a sort puts NaN last). The sums start
    from 0.0, as numpy's mean does, so a zero's sign comes out as numpy's too."""
    ordered = np.sort(values)
    size = len(ordered)
    half = size // 2
    if ordered[-1] != ordered[-1]:
        return math.nan
    if size % 2:
        return float(0.0 + ordered[half])
    return float((0.0 + ordered[half - 1] + ordered[half]) / 2.0)


class DeadlinePacer:
    """Ticks at `start_s + k · period_s` (vehicle time), skipping ticks that are over a
    period late instead of bursting to catch up. `missed` counts the skipped ticks. When the
    clock estimate stepped back (the vehicle slipped: `VehicleClock.steps`), the next tick
    may lie far ahead of the vehicle: it goes back to the present instead of waiting for the
    vehicle to catch up, and `rewound` counts the ticks run again."""

    def __init__(self, period_s: float, start_s: float) -> None:
        if not period_s > 0:
            raise ValueError("period must be positive")
        self.period_s = period_s
        self.start_s = start_s
        self.tick = 0
        self.missed = 0
        self.rewound = 0

    @property
    def deadline_s(self) -> float:
        # From the index, not by repeated addition: exact to one rounding at any k.
        return self.start_s + self.tick * self.period_s

    def advance(self, now_s: float, *, slipped: bool = False) -> None:
        """Move to the next tick; if `now_s` is already past it by a period, skip ahead; if
        the vehicle `slipped` and the tick is still over a period ahead, go back to now."""
        self.tick += 1
        behind = math.floor((now_s - self.deadline_s) / self.period_s)
        if behind >= 1:
            self.tick += behind
            self.missed += behind
        elif slipped and self.deadline_s - now_s > self.period_s:
            back = min(math.floor((self.deadline_s - now_s) / self.period_s), self.tick)
            self.tick -= back
            self.rewound += back


def pace(clock: VehicleClock, pacer: DeadlinePacer,
         tick: Callable[[float, int], bool], *,
         now: Callable[[], float] = time.monotonic,
         sleep: Callable[[float], None] = time.sleep) -> None:
    """Call `tick(vehicle_deadline_s, k)` at each deadline until it returns False.

    The wall deadline is recomputed from the clock fit before each sleep, so a rate or
    offset correction moves future ticks but never the vehicle-time schedule; only a slip of
    the vehicle's clock (`clock.steps` counted one) sends the schedule back to the present.
    """
    steps_seen = clock.steps
    while True:
        wall_deadline = clock.wall_s(pacer.deadline_s)
        delay = wall_deadline - now()
        if delay > 0:
            sleep(delay)
        if not tick(pacer.deadline_s, pacer.tick):
            return
        pacer.advance(clock.vehicle_s(now()), slipped=clock.steps != steps_seen)
        steps_seen = clock.steps

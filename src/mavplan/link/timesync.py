"""The link's round-trip delay, measured with MAVLink TIMESYNC, and the setpoint lead it implies.

Protocol (MAVLink devguide, "Time Synchronization Protocol v2"; PX4 and the built-in simulator
answer it): a request has `tc1 = 0` and the requester's nanosecond stamp in `ts1`; the reply
mirrors `ts1` and puts the responder's stamp in `tc1` (≠ 0). The round trip is
"wall time the reply arrived − wall time the request left".

`RoundTripMeter` sends requests at a modest rate from its own daemon thread. Each request's
`ts1` is `time.monotonic_ns()` at sending (made unique), which identifies it: a reply counts
only if its `ts1` matches a request of this meter still outstanding, and is removed from
the outstanding set on its first match. So lost replies are simply never counted, and
duplicates, replies to other ground stations' (or other meters') requests, the vehicle's own
requests (`tc1 = 0`) and garbage values are ignored. The round trip is computed from the
meter's own record of the send time, never from the (untrusted) echoed value. Requests
unanswered after `timeout_s` are forgotten, so a reply from a stalled link never counts.

Why the lead is `(min + median) / 2` of the window's round trips: `pacing.VehicleClock` reads
"vehicle time now" off the least-delayed telemetry stamps, so it lags the vehicle by about
the *least* downlink delay; a setpoint then needs a *typical* uplink delay to arrive. On a
link that is symmetric on average, the least downlink delay ≈ min RTT / 2 and the typical
uplink delay ≈ median RTT / 2. The median (not the mean) keeps a few delayed replies from
a busy machine out of the figure. The lead is capped at `max_lead_s` so a stalled machine
cannot make the planner leap ahead, and is `None` (0 in vehicle seconds) until
`min_samples` replies arrived.

Typical use::

    with RoundTripMeter(session, rate_hz=4.0) as meter:
        ...
        t_vehicle = clock.vehicle_s(now) + meter.lead_vehicle_s(clock.rate)
"""

from __future__ import annotations

import inspect
import math
import statistics
import threading
from collections import OrderedDict, deque
from collections.abc import Callable
from typing import Any

from mavplan.errors import LinkError
from mavplan.link.subscription import as_vehicle

__all__ = ["RoundTripMeter"]

_INT64_MAX = 2**63 - 1


def _encoder_has_targets(mav: Any) -> bool:
    """True when the dialect's TIMESYNC has target_system/target_component (newer MAVLink)."""
    try:
        return "target_system" in inspect.signature(mav.timesync_encode).parameters
    except (TypeError, ValueError, AttributeError):
        return False


class RoundTripMeter:
    """Measures the round-trip delay of a `Session`'s link with TIMESYNC.

    Arguments:
        vehicle: the link.vehicle.Vehicle (or a Session's); replies are taken from its
            autopilot component only (the connection routes them).
        rate_hz: requests per wall second (2–5 Hz is plenty; tests use more to be quick).
        window: how many recent round trips the figures use.
        min_samples: replies needed before any figure is reported.
        timeout_s: wall seconds after which an unanswered request is forgotten (its reply,
            if it ever comes, is ignored).
        max_lead_s: cap on `lead_wall_s` (wall seconds).
        clock_ns: the wall clock, monotonic nanoseconds (injectable for tests); default:
            the vehicle's flight clock (link.clock).

    On a flight clock that steps (link.clock.LockstepClock) `start` polls from the clock's
    advance hook, every `1 / rate_hz` of its seconds, instead of a thread.

    Thread safety: the figures may be read from any thread; replies are handled in the
    connection's receive thread.
    """

    def __init__(self, vehicle: Any, *, rate_hz: float = 4.0, window: int = 20,
                 min_samples: int = 3, timeout_s: float = 1.0, max_lead_s: float = 0.5,
                 clock_ns: Callable[[], int] | None = None) -> None:
        if not (rate_hz > 0 and math.isfinite(rate_hz)):
            raise ValueError(f"rate_hz must be positive, got {rate_hz!r}")
        if window < 1 or min_samples < 1 or min_samples > window:
            raise ValueError(f"need 1 <= min_samples <= window, got {min_samples}, {window}")
        if not (timeout_s > 0 and max_lead_s >= 0):
            raise ValueError("timeout_s must be positive and max_lead_s non-negative")
        self.vehicle = as_vehicle(vehicle)
        self.period_s = 1.0 / rate_hz
        self.min_samples = min_samples
        self.timeout_s = timeout_s
        self.max_lead_s = max_lead_s
        self._flight_clock = self.vehicle.flight_clock
        self._clock_ns = clock_ns if clock_ns is not None else self._flight_clock.now_ns
        self._unhook: Callable[[], None] | None = None
        self._next_poll_s = -math.inf
        self._rtts_s: deque[float] = deque(maxlen=window)
        self._pending: OrderedDict[int, int] = OrderedDict()   # ts1 → send time, ns
        self._max_pending = max(4, int(math.ceil(timeout_s * rate_hz)) + 2)
        self._last_stamp_ns = 0
        self._last_reply_ns: int | None = None
        self._lead_wall_s: float | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._unregister: Callable[[], None] | None = None
        self._with_targets: bool | None = None
        self.requests_sent = 0
        self.replies_counted = 0
        self.replies_ignored = 0       # not ours, duplicate, late or malformed
        self.send_errors = 0

    # ---------------------------------------------------------------- lifecycle
    def start(self) -> "RoundTripMeter":
        """Listen for replies and start sending requests (idempotent)."""
        if self._thread is not None or self._unhook is not None:
            return self
        self._stop.clear()
        self._unregister = self.vehicle.on_message(["TIMESYNC"], self.handle_message)
        self._unhook = self._flight_clock.on_advance(self._poll_due)
        if self._unhook is None:
            self._thread = threading.Thread(target=self._run, name="mavplan-timesync",
                                            daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stop sending and stop listening; the figures stay readable. Safe to call twice."""
        self._stop.set()
        unhook, self._unhook = self._unhook, None
        if unhook is not None:
            unhook()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=2.0)
        unregister, self._unregister = self._unregister, None
        if unregister is not None:
            unregister()

    def __enter__(self) -> "RoundTripMeter":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.poll()
            self._stop.wait(self.period_s)

    def _poll_due(self, now_s: float) -> None:
        """The lockstep clock's hook: a request every `period_s` of its time."""
        if now_s >= self._next_poll_s:
            self._next_poll_s = max(self._next_poll_s + self.period_s, now_s)
            self.poll()

    # ------------------------------------------------------------------ sending
    def poll(self) -> None:
        """Send one request and forget requests older than `timeout_s`. Called by the
        meter's thread; callers that drive the meter themselves (no `start`) may call it."""
        with self._lock:
            now_ns = self._clock_ns()
            stamp_ns = max(now_ns, self._last_stamp_ns + 1)   # unique even if the clock is coarse
            self._last_stamp_ns = stamp_ns
            self._expire(now_ns)
            self._pending[stamp_ns] = now_ns
            while len(self._pending) > self._max_pending:
                self._pending.popitem(last=False)
        try:
            self.vehicle.send(self._request(stamp_ns))
        except (LinkError, OSError):
            self.send_errors += 1     # closed or failing transport: the next poll retries
            with self._lock:
                self._pending.pop(stamp_ns, None)
            return
        self.requests_sent += 1

    def _request(self, stamp_ns: int) -> Any:
        mav = self.vehicle.mav
        if self._with_targets is None:
            self._with_targets = _encoder_has_targets(mav)
        if self._with_targets:
            vehicle = self.vehicle
            return mav.timesync_encode(tc1=0, ts1=stamp_ns, target_system=vehicle.system_id,
                                       target_component=vehicle.component_id)
        return mav.timesync_encode(tc1=0, ts1=stamp_ns)

    def _expire(self, now_ns: int) -> None:
        horizon_ns = now_ns - int(self.timeout_s * 1e9)
        while self._pending:
            stamp_ns, sent_ns = next(iter(self._pending.items()))
            if sent_ns >= horizon_ns:
                break
            del self._pending[stamp_ns]

    # ------------------------------------------------------------------ replies
    def handle_message(self, message: Any) -> None:
        """Take one TIMESYNC from the vehicle (registered with `vehicle.on_message`)."""
        now_ns = self._clock_ns()
        tc1 = getattr(message, "tc1", None)
        ts1 = getattr(message, "ts1", None)
        if not isinstance(tc1, int) or not isinstance(ts1, int):
            self.replies_ignored += 1
            return
        if tc1 == 0:
            return   # the vehicle's own request (PX4 sends them), not a reply
        if not 0 < tc1 <= _INT64_MAX or not self._addressed_to_us(message):
            self.replies_ignored += 1
            return
        with self._lock:
            sent_ns = self._pending.pop(ts1, None)
            if sent_ns is None or now_ns < sent_ns or now_ns - sent_ns > self.timeout_s * 1e9:
                self.replies_ignored += 1
                return
            self._rtts_s.append((now_ns - sent_ns) / 1e9)
            # The streamer reads the lead every tick; the window only changes here.
            self._lead_wall_s = self._lead_of(list(self._rtts_s))
            self._last_reply_ns = now_ns
            self.replies_counted += 1

    def _addressed_to_us(self, message: Any) -> bool:
        """Newer dialects address the reply to the requester; 0/0 is an old responder."""
        target_system = getattr(message, "target_system", 0)
        target_component = getattr(message, "target_component", 0)
        if target_system == 0 and target_component == 0:
            return True
        return (target_system == self.vehicle.gcs_system_id
                and target_component in (0, self.vehicle.gcs_component_id))

    # ------------------------------------------------------------------ figures
    def round_trips_s(self) -> tuple[float, ...]:
        """The window's round trips, oldest first (wall seconds)."""
        with self._lock:
            return tuple(self._rtts_s)

    @property
    def samples(self) -> int:
        """Round trips in the window."""
        with self._lock:
            return len(self._rtts_s)

    @property
    def ready(self) -> bool:
        return self.samples >= self.min_samples

    def _figure(self, pick: Callable[[list[float]], float]) -> float | None:
        rtts = list(self.round_trips_s())
        return pick(rtts) if len(rtts) >= self.min_samples else None

    @property
    def round_trip_s(self) -> float | None:
        """Median round trip over the window (wall seconds); None until `min_samples`."""
        return self._figure(statistics.median)

    @property
    def min_round_trip_s(self) -> float | None:
        """Least round trip over the window (wall seconds); None until `min_samples`."""
        return self._figure(min)

    @property
    def lead_wall_s(self) -> float | None:
        """How far ahead of `VehicleClock`'s "now" a setpoint should be, in wall seconds:
        (min + median round trip) / 2, capped at `max_lead_s`; None until `min_samples`."""
        return self._lead_wall_s

    def _lead_of(self, rtts: list[float]) -> float | None:
        if len(rtts) < self.min_samples:
            return None
        return min(self.max_lead_s, 0.5 * (min(rtts) + statistics.median(rtts)))

    def lead_vehicle_s(self, rate: float) -> float:
        """The lead in vehicle seconds for a vehicle clock running `rate` vehicle s per
        wall s (`VehicleClock.rate`); 0.0 while there is no measurement or the rate is not
        a positive finite number."""
        lead = self.lead_wall_s
        if lead is None or not (rate > 0 and math.isfinite(rate)):
            return 0.0
        return lead * rate

    def last_reply_age_s(self) -> float:
        """Wall seconds since the last counted reply (inf before the first)."""
        last = self._last_reply_ns
        return math.inf if last is None else (self._clock_ns() - last) / 1e9

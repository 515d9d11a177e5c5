"""A retransmit timeout that adapts to the round trip measured on the link (as TCP's RTO,
RFC 6298), never longer than the protocol's default.

The mission protocol's devguide timeouts (1.5 s for a transaction's first answer, 0.25 s
per item) are fixed for slow radio links; on a link whose round trip is a few milliseconds
a lost packet then costs 0.25 s of idle waiting. `RetransmitTimer` keeps a smoothed round
trip `srtt` and its mean deviation `rttvar` from samples of unambiguous exchanges (Karn's
rule: an answer to a request sent more than once is never a sample) and gives the wait

    timeout = clamp(srtt + max(4 * rttvar, granularity_s), floor_s, ceiling_s)

with `ceiling_s` the devguide default, so a wait is never longer than the default and the
protocol's guarantees (what retries and cancels when) are unchanged; only how soon a lost
packet is re-sent changes. Until the first sample the wait is the default. Each timeout of
a stage doubles the next wait of that stage (`backoff_s`), so a vehicle that is slow for a
moment is not flooded, and the last wait of a stage is always the full default.

Seeding from TIMESYNC: `timer.observe(meter.round_trip_s)` with a
`mavplan.link.timesync.RoundTripMeter`'s figure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["RetransmitTimer", "TimerReport", "DEFAULT_FLOOR_S"]

DEFAULT_FLOOR_S = 0.05
"""Shortest wait: scheduling delays on a loaded machine reach tens of milliseconds."""

_ALPHA = 1 / 8     # RFC 6298 gains
_BETA = 1 / 4


@dataclass(frozen=True)
class TimerReport:
    """What the timer measured and chose, for a transfer's result (seconds)."""

    round_trip_s: float | None      # smoothed round trip; None: no sample yet
    round_trip_var_s: float | None  # its mean deviation
    timeout_s: float                # the per-item wait in use at the end
    samples: int                    # round trips measured
    timeouts: int                   # waits that ran out (each followed by a re-send)


class RetransmitTimer:
    """Adaptive wait of one request/answer exchange, at most `ceiling_s` (the protocol's
    default) and at least `min(floor_s, ceiling_s)` (seconds)."""

    def __init__(self, ceiling_s: float, *, floor_s: float = DEFAULT_FLOOR_S,
                 granularity_s: float = 0.01) -> None:
        if not (ceiling_s > 0 and math.isfinite(ceiling_s)) or not floor_s >= 0:
            raise ValueError(f"need ceiling_s > 0 and floor_s >= 0, got {ceiling_s}, {floor_s}")
        self.ceiling_s = ceiling_s
        self.floor_s = min(floor_s, ceiling_s)
        self.granularity_s = granularity_s
        self.srtt_s: float | None = None
        self.rttvar_s: float | None = None
        self.samples = 0
        self.timeouts = 0

    def observe(self, round_trip_s: float | None) -> None:
        """Take one round-trip sample (ignored when None, negative or not finite)."""
        if round_trip_s is None or not (round_trip_s >= 0 and math.isfinite(round_trip_s)):
            return
        if self.srtt_s is None or self.rttvar_s is None:
            self.srtt_s, self.rttvar_s = round_trip_s, round_trip_s / 2
        else:
            self.rttvar_s += _BETA * (abs(self.srtt_s - round_trip_s) - self.rttvar_s)
            self.srtt_s += _ALPHA * (round_trip_s - self.srtt_s)
        self.samples += 1

    @property
    def timeout_s(self) -> float:
        """The first wait of an item exchange: the default until a round trip is known."""
        return self.wait_s(0, 1)

    def wait_s(self, retry: int, retries: int, ceiling_s: float | None = None) -> float:
        """The wait after re-send number `retry` (0: the first send) of a stage that allows
        `retries` re-sends, at most `ceiling_s` (default: the item ceiling; a transaction's
        first answer passes its own default): the adaptive timeout doubled per timeout, the
        full default until a round trip is known and for the stage's last wait."""
        ceiling_s = self.ceiling_s if ceiling_s is None else ceiling_s
        if self.srtt_s is None or self.rttvar_s is None or (retry > 0 and retry >= retries):
            return ceiling_s
        rto = self.srtt_s + max(4 * self.rttvar_s, self.granularity_s)
        return min(ceiling_s, max(min(self.floor_s, ceiling_s), rto) * 2.0 ** retry)

    def timed_out(self) -> None:
        """Count one wait that ran out."""
        self.timeouts += 1

    def report(self) -> TimerReport:
        return TimerReport(self.srtt_s, self.rttvar_s, self.timeout_s, self.samples,
                           self.timeouts)

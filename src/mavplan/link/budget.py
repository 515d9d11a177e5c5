"""A bound on the total work of one protocol transaction, not only on each wait.

Each wait of a protocol loop has a timeout and a retry count, but a hostile or broken peer
can keep every wait short (ask for item 0 for ever, flood stale ACKs, report IN_PROGRESS
for ever) so that no timeout ever fires. A `WorkBudget` counts what the loop does (packets
sent, messages handled) and the wall time it has taken, and ends the transaction with a
LinkError naming the stage once any of them is spent.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from mavplan.errors import LinkError


class BudgetSpent(LinkError):
    """A transaction's total bound is spent (the peer kept it busy without finishing)."""


class WorkBudget:
    """At most `max_sends` sends, `max_messages` messages handled and `deadline_s` wall
    seconds for one transaction (`what` names it in the error)."""

    def __init__(self, what: str, *, max_sends: int, max_messages: int, deadline_s: float,
                 endpoint: object = "", clock: Callable[[], float] = time.monotonic) -> None:
        self.what = what
        self.max_sends = max_sends
        self.max_messages = max_messages
        self.deadline_s = deadline_s
        self.endpoint = endpoint
        self._clock = clock
        self._started = clock()
        self.sends = 0
        self.messages = 0

    def _fail(self, why: str) -> BudgetSpent:
        where = f" (on {self.endpoint})" if self.endpoint else ""
        return BudgetSpent(f"{self.what}: gave up after {why}{where}")

    def elapsed_s(self) -> float:
        return self._clock() - self._started

    def remaining_s(self) -> float:
        """Wall seconds left; LinkError once none are."""
        left = self.deadline_s - self.elapsed_s()
        if left <= 0:
            raise self._fail(f"{self.deadline_s:.1f} s, the most this transaction may take")
        return left

    def wait_s(self, wanted_s: float) -> float:
        """`wanted_s`, shortened to the time left."""
        return min(wanted_s, self.remaining_s())

    def send(self, count: int = 1) -> None:
        """Count `count` packets about to be sent; LinkError past the bound."""
        self.sends += count
        if self.sends > self.max_sends:
            raise self._fail(f"{self.max_sends} packets sent, the most this transaction needs")
        self.remaining_s()

    def message(self) -> None:
        """Count one message handled; LinkError past the bound."""
        self.messages += 1
        if self.messages > self.max_messages:
            raise self._fail(f"{self.max_messages} messages from the vehicle, more than this "
                             f"transaction can need")
        self.remaining_s()

"""The MAVLink mission protocol, ground-station side: upload, download, clear.

Timeouts and retries follow the devguide: 1.5 s for the transaction's first answer,
0.25 s per item, at most 5 retries of a stage, a stage being "waiting for the next
thing from the vehicle". Progress resets the retry budget. Duplicated, reordered and
legacy (MISSION_REQUEST) requests are answered; stale or foreign messages are ignored.
When the budget runs out the client cancels the transaction (MISSION_ACK
OPERATION_CANCELLED) and raises LinkError naming the stage, so a partial upload is never
reported as success. Each transaction also has a bound on its total work (`transfer_budget`):
packets sent, messages handled and wall time, so a vehicle that keeps every wait short
(asking for item 0 for ever, flooding stale ACKs) cannot keep it going. A timeout means the link is losing packets, so retry k is sent
min(k, 3) times: duplicates are harmless (the protocol ignores out-of-sequence copies)
and a lost retry becomes much less likely. Verification downloads the stored items and compares them at wire
precision; any difference is a LinkError.

The waits adapt to the link (`mavplan.link.retransmit.RetransmitTimer`): the round trip of
each unambiguous exchange (an item or the count requested and answered, an item answered
by the next request, each sent once: Karn's rule) is measured, and the wait is the smoothed
round trip plus four deviations, at least 50 ms and never more than the devguide's default
(0.25 s per item, 1.5 s for a transaction's first answer), doubled per timeout of a stage,
the stage's last wait the full default. Until a round trip is known the waits are the
defaults. Only how soon a lost packet is re-sent changes: the retries, the cancels and the
total bounds are the same. The client keeps its timer across transfers, so a verification
starts from what the upload measured; the results report it (`timer`). `adaptive=False`
gives the fixed devguide waits.

ArduPilot keeps home in mission item 0: the autopilot module inserts it on upload and
strips it on download, so callers always see their own items from seq 0.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.budget import BudgetSpent, WorkBudget
from mavplan.link.mission_wire import MISSION_TYPE_NAMES, decode_item, differences, encode_item
from mavplan.link.retransmit import DEFAULT_FLOOR_S, RetransmitTimer, TimerReport
from mavplan.link.subscription import LinkTimeout, as_vehicle
from mavplan.mission.model import GeodeticPoint, MissionItem

_log = logging.getLogger(__name__)

ProgressCallback = Callable[[str, int, int], None]
"""Called as progress(stage, done, total), stage "upload" | "verify" (the read-back of an
upload) | "download"."""

ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
CANCELLED = mavlink.MAV_MISSION_OPERATION_CANCELLED


class _FinalAckLost(LinkError):
    """All items were sent but no MISSION_ACK arrived within the retry budget."""


def _copies(retry: int) -> int:
    """How many copies retry number `retry` sends (the first send is retry 0)."""
    return max(1, min(retry, 3))


def _retry_sends(retries: int) -> int:
    """Packets all the retries of one stage send."""
    return sum(_copies(k) for k in range(1, retries + 1))


def transfer_budget(what: str, count: int, *, timeout_s: float, item_timeout_s: float,
                    retries: int, endpoint: object = "") -> WorkBudget:
    """The total bound of a transfer of `count` items: three sends per item plus one
    stage's retries, ten messages per item, and twice the time of every wait of every stage
    timing out (`retries` + 1 times the first answer's and each item's timeout) plus 1 s, so
    that a silent vehicle still ends by its retries, with the stage named."""
    return WorkBudget(what, max_sends=3 * (count + 1) + _retry_sends(retries),
                      max_messages=10 * (count + 1) + 50,
                      deadline_s=2.0 * (timeout_s + item_timeout_s * count) * (retries + 1) + 1.0,
                      endpoint=endpoint)


def mission_result_name(code: int) -> str:
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(code)
    return entry.name if entry is not None else f"result {code}"


@dataclass(frozen=True)
class DownloadResult:
    """Items as the caller uploaded them (seq from 0); `home` is ArduPilot's item 0."""

    mission_type: int
    items: tuple[MissionItem, ...]
    home: MissionItem | None = None
    timer: TimerReport | None = None   # the adaptive wait after the transfer (None: fixed)


@dataclass(frozen=True)
class UploadResult:
    mission_type: int
    item_count: int         # items on the wire, including an ArduPilot home item
    verified: bool
    timer: TimerReport | None = None   # the adaptive wait after upload and verification


class MissionClient:
    """Mission transfers with a vehicle (component 1): a link.vehicle.Vehicle, or a
    Session's vehicle."""

    def __init__(self, vehicle: Any, *, timeout_s: float = 1.5, item_timeout_s: float = 0.25,
                 retries: int = 5, adaptive: bool = True,
                 floor_s: float = DEFAULT_FLOOR_S) -> None:
        self.vehicle = as_vehicle(vehicle)
        self.timeout_s = timeout_s
        self.item_timeout_s = item_timeout_s
        self.retries = retries
        self.timer = RetransmitTimer(item_timeout_s, floor_s=floor_s) if adaptive else None

    def _report(self) -> TimerReport | None:
        return self.timer.report() if self.timer is not None else None

    def _wait_s(self, retries_used: int, *, first_answer: bool = False) -> float:
        """The wait after `retries_used` re-sends of a stage: an item's, or with
        `first_answer` the transaction's first (at most `timeout_s`)."""
        default_s = self.timeout_s if first_answer else self.item_timeout_s
        if self.timer is None:
            return default_s
        return self.timer.wait_s(retries_used, self.retries, default_s)

    def _timed_out(self) -> None:
        if self.timer is not None:
            self.timer.timed_out()

    # ---------------------------------------------------------------- helpers
    def _for_us(self, mission_type: int) -> Callable[[Any], bool]:
        own = (self.vehicle.gcs_system_id, self.vehicle.gcs_component_id)

        def check(message: Any) -> bool:
            return (message.target_system in (0, own[0])
                    and message.target_component in (0, own[1])
                    and getattr(message, "mission_type", 0) == mission_type)
        return check

    def _target(self) -> tuple[int, int]:
        vehicle = self.vehicle
        return vehicle.system_id, vehicle.component_id

    def _send_ack(self, result: int, mission_type: int) -> None:
        self.vehicle.send(self.vehicle.mav.mission_ack_encode(*self._target(), result,
                                                              mission_type))

    # ----------------------------------------------------------------- upload
    def upload(self, items: list[MissionItem] | tuple[MissionItem, ...], *, mission_type: int = 0,
               home: GeodeticPoint | None = None, verify: bool = True,
               progress: ProgressCallback | None = None) -> UploadResult:
        """Upload `items` (their mission_type is set to `mission_type`, seq renumbered),
        then by default download and compare. Raises LinkError on any failure."""
        from dataclasses import replace
        kind = MISSION_TYPE_NAMES.get(mission_type, f"type {mission_type}")
        own = [replace(item, seq=index, mission_type=mission_type)
               for index, item in enumerate(items)]
        wire = self.vehicle.autopilot.mission_items_for_upload(own, home) if own else []
        try:
            self._transfer_up(wire, mission_type, kind, progress)
        except _FinalAckLost:
            # Every item went out but the ACK never came back: the stored mission decides.
            if not verify or differences(own, list(self.download(mission_type=mission_type)
                                                   .items)):
                raise
        if verify:
            def verify_progress(stage: str, done: int, total: int) -> None:
                if progress is not None:
                    progress("verify", done, total)
            try:
                stored = self.download(mission_type=mission_type, progress=verify_progress)
            except LinkError as error:
                # The vehicle accepted the upload; only reading it back failed.
                raise LinkError(f"{kind} upload accepted by the vehicle but not verified: "
                                f"{error}") from None
            problems = differences(own, list(stored.items))
            if problems:
                raise LinkError(f"{kind} upload verification failed: " + "; ".join(problems[:3])
                                + (f" (and {len(problems) - 3} more)" if len(problems) > 3 else ""))
        return UploadResult(mission_type, len(wire), verify, self._report())

    def _transfer_up(self, wire: list[MissionItem], mission_type: int, kind: str,
                     progress: ProgressCallback | None) -> None:
        session, count = self.vehicle, len(wire)
        budget = transfer_budget(f"{kind} upload", count, timeout_s=self.timeout_s,
                                 item_timeout_s=self.item_timeout_s, retries=self.retries,
                                 endpoint=session.endpoint)
        try:
            self._upload_loop(wire, mission_type, kind, progress, budget)
        except BudgetSpent:
            self._send_ack(CANCELLED, mission_type)
            raise

    def _upload_loop(self, wire: list[MissionItem], mission_type: int, kind: str,
                     progress: ProgressCallback | None, budget: WorkBudget) -> None:
        session, count = self.vehicle, len(wire)
        target = self._target()
        types = ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")

        def send(message: Any) -> None:
            budget.send()
            session.send(message)

        with session.subscribe(*types, condition=self._for_us(mission_type)) as inbox:
            def send_count() -> None:
                send(session.mav.mission_count_encode(*target, count, mission_type))
            send_count()
            highest_requested, last_sent, retries_used = -1, -1, 0
            # Karn's rule: an item's first send time, dropped once it is sent again
            first_sent_at: dict[int, float] = {}
            resent: set[int] = set()

            def sample(answered: int) -> None:
                sent_at = first_sent_at.get(answered)
                if self.timer is not None and sent_at is not None and answered not in resent:
                    self.timer.observe(time.monotonic() - sent_at)

            while True:
                wait_s = self._wait_s(retries_used, first_answer=highest_requested < 0)
                try:
                    message = inbox.get(budget.wait_s(wait_s))
                except LinkTimeout:
                    budget.remaining_s()   # the wait was cut short by the total bound
                    self._timed_out()
                    if retries_used >= self.retries:
                        final = highest_requested == count - 1
                        if not final:
                            self._send_ack(CANCELLED, mission_type)
                        raise (_FinalAckLost if final else LinkError)(
                                        f"{kind} upload failed: "
                                        f"{self._upload_stage(highest_requested, count)} "
                                        f"after {self.retries} retries "
                                        f"(on {session.endpoint})") from None
                    retries_used += 1
                    _log.debug("%s upload: no answer, retry %d of %d", kind, retries_used,
                               self.retries)
                    for _ in range(_copies(retries_used)):
                        if highest_requested < 0:
                            send_count()
                        else:   # answer the newest request again, not a late duplicate
                            send(encode_item(session.mav, wire[highest_requested], *target))
                            resent.add(highest_requested)
                    continue
                budget.message()
                if message.get_type() == "MISSION_ACK":
                    if message.type != ACCEPTED:
                        where = (f"item {last_sent} of {count}" if last_sent >= 0
                                 else "MISSION_COUNT")
                        raise LinkError(f"{kind} upload rejected by the vehicle "
                                        f"({mission_result_name(message.type)}) after {where}")
                    if count == 0 or highest_requested == count - 1:
                        sample(count - 1)
                        if progress is not None:
                            progress("upload", count, count)
                        return
                    continue   # a stale ACK from an earlier transaction
                seq = message.seq
                if not 0 <= seq < count:
                    continue
                if seq > highest_requested:
                    sample(seq - 1)
                send(encode_item(session.mav, wire[seq], *target))
                if seq in first_sent_at:
                    resent.add(seq)
                else:
                    first_sent_at[seq] = time.monotonic()
                last_sent = seq
                if seq > highest_requested:
                    highest_requested, retries_used = seq, 0
                    if progress is not None:
                        progress("upload", seq, count)

    @staticmethod
    def _upload_stage(highest_requested: int, count: int) -> str:
        if highest_requested < 0:
            return "no MISSION_REQUEST for item 0 after MISSION_COUNT"
        if highest_requested == count - 1:
            return f"no MISSION_ACK after the last item ({count})"
        return f"no request for item {highest_requested + 1} of {count}"

    # --------------------------------------------------------------- download
    def download(self, *, mission_type: int = 0,
                 progress: ProgressCallback | None = None) -> DownloadResult:
        """Read the vehicle's stored items of one type (home stripped for ArduPilot)."""
        kind = MISSION_TYPE_NAMES.get(mission_type, f"type {mission_type}")
        session, target = self.vehicle, self._target()
        types = ("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK")
        with session.subscribe(*types, condition=self._for_us(mission_type)) as inbox:
            # until the count is known: the budget of an empty transfer
            budget = transfer_budget(f"{kind} download", 0, timeout_s=self.timeout_s,
                                     item_timeout_s=self.item_timeout_s, retries=self.retries,
                                     endpoint=session.endpoint)
            count = self._exchange(
                inbox, lambda: session.send(session.mav.mission_request_list_encode(
                    *target, mission_type)),
                lambda m: m.count if m.get_type() == "MISSION_COUNT" else None,
                f"{kind} download: no MISSION_COUNT after MISSION_REQUEST_LIST",
                mission_type, budget, first_answer=True)
            budget = transfer_budget(f"{kind} download", count, timeout_s=self.timeout_s,
                                     item_timeout_s=self.item_timeout_s, retries=self.retries,
                                     endpoint=session.endpoint)
            items: list[MissionItem] = []
            for seq in range(count):
                message = self._exchange(
                    inbox, lambda s=seq: session.send(session.mav.mission_request_int_encode(
                        *target, s, mission_type)),
                    lambda m, s=seq: m if m.get_type().startswith("MISSION_ITEM")
                    and m.seq == s else None,
                    f"{kind} download: no item {seq} of {count}", mission_type, budget)
                items.append(decode_item(message))
                if progress is not None:
                    progress("download", seq + 1, count)
            self._send_ack(ACCEPTED, mission_type)
        if progress is not None and count == 0:
            progress("download", 0, 0)
        home, own = self.vehicle.autopilot.mission_items_from_download(items)
        return DownloadResult(mission_type, tuple(own), home, self._report())

    def _exchange(self, inbox: Any, send: Callable[[], None], accept: Callable[[Any], Any],
                  stage: str, mission_type: int, budget: WorkBudget, *,
                  first_answer: bool = False) -> Any:
        """Send, wait for an acceptable answer, re-send on timeout up to the retries; the
        whole transfer's `budget` bounds the messages handled and the time. The waits are
        an item's, or with `first_answer` the transaction's first answer's (`_wait_s`)."""
        try:
            return self._exchange_loop(inbox, send, accept, stage, mission_type, budget,
                                       first_answer)
        except BudgetSpent:
            self._send_ack(CANCELLED, mission_type)
            raise

    def _exchange_loop(self, inbox: Any, send: Callable[[], None], accept: Callable[[Any], Any],
                       stage: str, mission_type: int, budget: WorkBudget,
                       first_answer: bool) -> Any:
        send()
        sent_at = time.monotonic()
        retries_used = 0
        while True:
            wait_s = self._wait_s(retries_used, first_answer=first_answer)
            try:
                message = inbox.get(budget.wait_s(wait_s))
            except LinkTimeout:
                budget.remaining_s()   # the wait was cut short by the total bound
                self._timed_out()
                if retries_used >= self.retries:
                    self._send_ack(CANCELLED, mission_type)
                    raise LinkError(f"{stage} after {self.retries} retries "
                                    f"(on {self.vehicle.endpoint})") from None
                retries_used += 1
                _log.debug("%s: no answer, retry %d of %d", stage, retries_used, self.retries)
                for _ in range(_copies(retries_used)):
                    send()
                continue
            budget.message()
            if message.get_type() == "MISSION_ACK":
                if message.type != ACCEPTED:
                    raise LinkError(f"{stage}: vehicle answered "
                                    f"{mission_result_name(message.type)}")
                continue
            answer = accept(message)
            if answer is not None:
                if retries_used == 0 and self.timer is not None:   # Karn's rule
                    self.timer.observe(time.monotonic() - sent_at)
                return answer

    # ------------------------------------------------------------------ clear
    def clear(self, *, mission_type: int = 0) -> None:
        """MISSION_CLEAR_ALL → MISSION_ACK(ACCEPTED); LinkError otherwise."""
        kind = MISSION_TYPE_NAMES.get(mission_type, f"type {mission_type}")
        session, target = self.vehicle, self._target()
        with session.subscribe("MISSION_ACK", condition=self._for_us(mission_type)) as inbox:
            self._clear_wait(inbox, target, mission_type, kind)

    def _clear_wait(self, inbox: Any, target: tuple[int, int], mission_type: int,
                    kind: str) -> Any:
        session = self.vehicle
        for attempt in range(self.retries + 1):
            for _ in range(_copies(attempt)):
                session.send(session.mav.mission_clear_all_encode(*target, mission_type))
            try:
                ack = inbox.get(self.timeout_s)
            except LinkTimeout:
                continue
            if ack.type != ACCEPTED:
                raise LinkError(f"{kind} clear refused by the vehicle "
                                f"({mission_result_name(ack.type)})")
            return ack
        raise LinkError(f"{kind} clear: no MISSION_ACK after {self.retries} retries "
                        f"(on {session.endpoint})")

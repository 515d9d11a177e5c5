"""An in-memory MAVLink transport on simulated time, with seeded latency, jitter and loss.

A campaign flies the ground station and an in-process simulated vehicle in one thread, in
lockstep: nothing here reads the wall clock. `DelayLine` is one direction of the link: a
packet put at simulated time t is lost with probability `loss`, else delivered at
t + latency (± uniform jitter), never before a packet put earlier (a serial or radio link
keeps order). An `OutageSchedule` (optional, shared by both directions) adds bursts: the
link alternates between up and down (a two-state Gilbert–Elliott channel in continuous
time), going down at `rate_per_s` (exponential up times) for exponential spells of mean
`mean_s`; while it is down every packet both ways is lost, while up only the i.i.d. `loss`
applies. `MemoryTransport` is the ground-station end in the shape the `Connection`
takes as its transport (pymavlink's mavfile: `mav`, `recv_msg`, `select`, `close`): what
it sends goes into `uplink`, what it receives comes out of `downlink`. `parse_packet` is
how either end reads a packet: what its parser's `parse_buffer` gives, cheaper for the one
whole frame a packet is.

When both ends are in this process a line may carry, instead of a packet's bytes, the
message the receiving parser would have decoded from them (link.handover: `put_message`,
the same draws of loss and delay as `put`); `receive` is how an end reads either. Given
the vehicle end's parser (`peer_parser`), a MemoryTransport hands its messages over so.

    clock = lambda: simulated_time_s
    up, down = DelayLine(rng, 0.05, 0.01, 0.02), DelayLine(rng, 0.05, 0.01, 0.02)
    transport = MemoryTransport(clock, uplink=up, downlink=down)
    connection = Connection(MEMORY_ENDPOINT, transport=transport)   # no thread: poll()
"""

from __future__ import annotations

import sys
from collections import deque
from collections.abc import Callable
from typing import Any

import numpy as np

from mavplan.link._mavlink import mavlink
from mavplan.link.endpoints import Endpoint
from mavplan.link.handover import FRAME_V2_OVERHEAD_BYTES, HandoverEncoder, count_received

__all__ = ["DelayLine", "MEMORY_ENDPOINT", "MemoryTransport", "OutageSchedule", "parse_packet",
           "receive"]

MEMORY_ENDPOINT = Endpoint("memory", "in-process", 0)
"""How a Connection over a MemoryTransport names its endpoint in messages."""


class OutageSchedule:
    """When a simulated link is down (module docstring). Times are simulated seconds.

    rng: its own seeded generator (the spells do not depend on the packets sent);
    rate_per_s ≥ 0: how often the link goes down while up (0: never); mean_s > 0: the mean
    length of a spell down. The spells are drawn in order as time is asked about, so they
    are the same whoever asks when.
    """

    def __init__(self, rng: np.random.Generator, rate_per_s: float, mean_s: float) -> None:
        if not (rate_per_s >= 0 and mean_s > 0) or not np.isfinite([rate_per_s, mean_s]).all():
            raise ValueError("the outage rate must be finite and ≥ 0, its mean length > 0")
        self.rng, self.rate_per_s, self.mean_s = rng, rate_per_s, mean_s
        self.spells: list[tuple[float, float]] = []   # (start, end) drawn so far, in order
        self._next_start_s = self._up_time_s(0.0)

    def _up_time_s(self, after_s: float) -> float:
        if self.rate_per_s == 0:
            return np.inf
        return after_s + float(self.rng.exponential(1.0 / self.rate_per_s))

    def down(self, now_s: float) -> bool:
        """Is the link down at `now_s` (asked in non-decreasing order, or about the past)?"""
        while self._next_start_s <= now_s:
            start = self._next_start_s
            end = start + float(self.rng.exponential(self.mean_s))
            self.spells.append((start, end))
            self._next_start_s = self._up_time_s(end)
        return bool(self.spells) and self.spells[-1][0] <= now_s < self.spells[-1][1]

    def spells_until(self, end_s: float) -> list[tuple[float, float]]:
        """Every spell down that starts before `end_s`: (start, end) pairs."""
        self.down(end_s)
        return [spell for spell in self.spells if spell[0] < end_s]


class DelayLine:
    """One direction of a simulated link. Times are simulated seconds.

    rng: the seeded generator that draws losses and jitter (one per run, so a seed gives
    the same link everywhere); latency_s ≥ 0 one-way delay; jitter_s ≥ 0 half-width of the
    uniform spread around it (a delay is never below 0); loss in [0, 1) the probability a
    packet is dropped; outages: when the link is down (every packet then lost), or None.
    """

    def __init__(self, rng: np.random.Generator, latency_s: float = 0.0, jitter_s: float = 0.0,
                 loss: float = 0.0, outages: OutageSchedule | None = None) -> None:
        if not (latency_s >= 0 and jitter_s >= 0 and 0 <= loss < 1):
            raise ValueError("latency and jitter must be ≥ 0 and loss in [0, 1)")
        self.rng = rng
        self.latency_s, self.jitter_s, self.loss = latency_s, jitter_s, loss
        self.outages = outages
        # (due, packet): the due times never decrease (a packet never overtakes an earlier
        # one), so arrival order is queue order and a deque is the whole schedule. A packet
        # is its bytes or the message handed over in its place (put_message).
        self._queue: deque[tuple[float, Any]] = deque()
        self._last_due_s = 0.0
        self.sent = 0
        self.dropped = 0

    def put(self, data: bytes, now_s: float) -> None:
        """Send one packet at `now_s`."""
        self._put(bytes(data), now_s)

    def put_message(self, message: Any, now_s: float) -> None:
        """Send at `now_s` one packet as the message its receiver decodes from it
        (link.handover.hand_over): lost or delayed as its bytes would be."""
        self._put(message, now_s)

    def _put(self, packet: Any, now_s: float) -> None:
        self.sent += 1
        if self.outages is not None and self.outages.down(now_s):
            self.dropped += 1
            return
        if self.loss and self.rng.random() < self.loss:
            self.dropped += 1
            return
        delay_s = self.latency_s
        if self.jitter_s:
            delay_s = max(0.0, delay_s + self.jitter_s * (2.0 * self.rng.random() - 1.0))
        due_s = max(now_s + delay_s, self._last_due_s)   # in order, as a serial link is
        self._last_due_s = due_s
        self._queue.append((due_s, packet))

    def take(self, now_s: float) -> list[Any]:
        """Every packet due by `now_s`, in order: bytes, or a message put as one (`receive`
        reads either)."""
        queue = self._queue
        if not queue or queue[0][0] > now_s:
            return []
        due = []
        while queue and queue[0][0] <= now_s:
            due.append(queue.popleft()[1])
        return due


_MARKER_V2 = mavlink.PROTOCOL_MARKER_V2
_SIGNED = mavlink.MAVLINK_IFLAG_SIGNED
_SIGNATURE_LEN = mavlink.MAVLINK_SIGNATURE_BLOCK_LEN


def parse_packet(parser: Any, packet: bytes) -> list[Any]:
    """The messages of `packet` exactly as `parser.parse_buffer(packet)` gives them (a
    pymavlink MAVLink parser of any dialect; its counters, signing state and errors alike).

    What a DelayLine carries is one whole MAVLink 2 frame per packet (a pymavlink encoder
    writes each frame at once), so such a packet is decoded in one go instead of through
    the parser's byte-at-a-time state machine, which costs as much again as the decode.
    Anything else (a MAVLink 1 or partial frame, or bytes the parser still holds, or a
    parser with a callback) goes through `parse_buffer`.
    """
    size = len(packet)
    if (size >= FRAME_V2_OVERHEAD_BYTES and packet[0] == _MARKER_V2 and parser.callback is None
            and len(parser.buf) == parser.buf_index):
        flags = packet[2]
        if packet[1] + FRAME_V2_OVERHEAD_BYTES + (_SIGNATURE_LEN if flags & _SIGNED else 0) == size:
            dialect = sys.modules[type(parser).__module__]   # its own MAVError
            parser.total_bytes_received += size
            parser.have_prefix_error = False
            parser.expected_length = FRAME_V2_OVERHEAD_BYTES
            if parser.buf_index:
                parser.buf, parser.buf_index = bytearray(), 0
            try:
                if flags & ~_SIGNED:
                    raise dialect.MAVError(f"invalid incompat_flags 0x{flags:x} "
                                           f"0x{_MARKER_V2:x} {FRAME_V2_OVERHEAD_BYTES}")
                message = parser.decode(bytearray(packet))
            except dialect.MAVError as reason:
                if not parser.robust_parsing:
                    raise
                message = dialect.MAVLink_bad_data(bytearray(packet), reason.message)
                parser.total_receive_errors += 1
            parser.total_packets_received += 1
            return [message]
    return parser.parse_buffer(packet) or []


def receive(parser: Any, packet: Any) -> list[Any]:
    """The messages `parser` gets from one packet a DelayLine delivered: its bytes parsed
    (`parse_packet`), or the message handed over in its place, counted on the parser as
    its frame would have been."""
    if isinstance(packet, bytes):
        return parse_packet(parser, packet)
    count_received(parser, packet)
    return [packet]


class MemoryTransport:
    """The ground-station end of an in-memory link (the `Connection`'s transport).

    clock(): simulated seconds now; uplink: where sent packets go; downlink: where received
    ones come from. `recv_msg()` returns the next decoded message due, or None.
    peer_parser: the pymavlink parser that reads the uplink at the other end, when it is in
    this process: what `mav` sends is then handed over to it as the message it would decode
    (link.handover), else (and when signing) sent as bytes. `parser` reads the downlink.
    """

    def __init__(self, clock: Callable[[], float], *, uplink: DelayLine, downlink: DelayLine,
                 source_system: int = 255, source_component: int = 190,
                 peer_parser: Any = None) -> None:
        self.clock = clock
        self.uplink, self.downlink = uplink, downlink
        self.mav = HandoverEncoder(self, self._put_message, srcSystem=source_system,
                                   srcComponent=source_component, peer=peer_parser)
        self.mav.robust_parsing = True
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self._received: deque[Any] = deque()
        self.closed = False

    # the encoder's file
    def write(self, data: bytes) -> None:
        if not self.closed:
            self.uplink.put(data, self.clock())

    def _put_message(self, message: Any) -> None:
        if not self.closed:
            self.uplink.put_message(message, self.clock())

    def recv_msg(self) -> Any | None:
        if not self._received:
            for packet in self.downlink.take(self.clock()):
                self._received.extend(receive(self.parser, packet))
        return self._received.popleft() if self._received else None

    def select(self, timeout_s: float) -> bool:
        """Nothing to wait for in lockstep: the caller advances the clock."""
        return bool(self._received)

    def close(self) -> None:
        self.closed = True

"""A seeded, lossy UDP relay on loopback for link-reliability tests.

    GCS  --udpout-->  relay.front_port  [impairments]  -->  vehicle (HOST:PORT)
    GCS  <----------  relay             [impairments]  <--  vehicle

Impairments, per direction (`Impairment`): uniform loss, bursty loss (Gilbert-Elliott:
a good and a bad state with their own loss rates), duplication, reordering (a packet is
held back `reorder_delay_s` so later ones overtake it), latency with uniform jitter, the loss
of every datagram carrying given MAVLink message ids (`drop_message_ids`), and a
bandwidth cap (bytes per second; packets queue behind each other and are dropped when the
queue holds more than `max_backlog_s` of traffic). `cut(seconds)` drops everything in both
directions for that long. All randomness comes from one seeded `random.Random`, so the drop
pattern depends only on the seed and the packet order.

With `record=True` every datagram is logged (`PacketRecord`: wall time, direction, MAVLink
message ids, whether it was forwarded), and `cuts` lists the (start, end) wall times of
each cut, so tests can check what a ground station sent during and after a cut.
"""

from __future__ import annotations

import heapq
import random
import select
import socket
import threading
import time
from dataclasses import dataclass


@dataclass
class Impairment:
    """What happens to packets going one way. Probabilities are per packet, in [0, 1]."""

    loss: float = 0.0
    burst_enter: float = 0.0     # P(good → bad) per packet; 0 disables bursts
    burst_exit: float = 0.3      # P(bad → good) per packet
    burst_loss: float = 0.9      # loss probability while in the bad state
    duplicate: float = 0.0
    reorder: float = 0.0
    latency_s: float = 0.0
    jitter_s: float = 0.0
    reorder_delay_s: float = 0.03   # extra delay of a reordered packet
    drop_message_ids: frozenset[int] = frozenset()   # datagrams carrying these always lost
    bandwidth_bytes_s: float = 0.0  # 0: unlimited
    max_backlog_s: float = 1.0      # with a bandwidth cap: drop when the queue is longer


@dataclass
class DirectionStats:
    received: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    throttled: int = 0   # dropped by the bandwidth cap (also counted in `dropped`)
    sent: int = 0


@dataclass(frozen=True)
class PacketRecord:
    """One datagram seen by the relay (wall time from time.monotonic())."""

    wall_s: float
    direction: str                  # "up" (GCS → vehicle) or "down"
    message_ids: tuple[int, ...]    # MAVLink message ids of the packets in the datagram
    system_id: int                  # sender's system id of the first packet (-1: unknown)
    forwarded: bool                 # False when dropped (loss, cut, bandwidth cap)


def mavlink_ids(datagram: bytes) -> tuple[tuple[int, ...], int]:
    """(message ids, first sender system id) of the MAVLink 1/2 packets in a datagram."""
    ids: list[int] = []
    system_id = -1
    i = 0
    while i + 8 <= len(datagram):
        magic, length = datagram[i], datagram[i + 1]
        if magic == 0xFD and i + 10 <= len(datagram):
            signed = datagram[i + 2] & 0x01
            msgid = datagram[i + 7] | datagram[i + 8] << 8 | datagram[i + 9] << 16
            sysid, size = datagram[i + 5], 12 + length + (13 if signed else 0)
        elif magic == 0xFE:
            msgid, sysid, size = datagram[i + 5], datagram[i + 3], 8 + length
        else:
            break
        ids.append(msgid)
        if system_id < 0:
            system_id = sysid
        i += size
    return tuple(ids), system_id


class LossyRelay:
    """Relay between a GCS (sends to `front_port`) and a UDP vehicle at `vehicle_addr`."""

    def __init__(self, vehicle_addr: tuple[str, int], *, up: Impairment | None = None,
                 down: Impairment | None = None, seed: int = 0, record: bool = False) -> None:
        self.vehicle_addr = vehicle_addr
        self.up = up or Impairment()      # GCS → vehicle
        self.down = down or Impairment()  # vehicle → GCS
        self.stats = {"up": DirectionStats(), "down": DirectionStats()}
        self._rng = random.Random(seed)
        self._front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._front.bind(("127.0.0.1", 0))
        self._back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._back.bind(("127.0.0.1", 0))
        self.front_port = self._front.getsockname()[1]
        self._gcs_addr: tuple[str, int] | None = None
        self._bad = {"up": False, "down": False}
        self._queue: list[tuple[float, int, str, bytes]] = []
        self._counter = 0
        self._cut_until = 0.0
        self._link_free_at = {"up": 0.0, "down": 0.0}   # bandwidth cap: when the wire is idle
        self.record = record
        self.log: list[PacketRecord] = []
        self.cuts: list[tuple[float, float]] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lossy-relay", daemon=True)

    def __enter__(self) -> "LossyRelay":
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._front.close()
        self._back.close()

    def cut(self, duration_s: float) -> None:
        """Drop every packet, both ways, for the next `duration_s` seconds."""
        with self._lock:
            now = time.monotonic()
            self._cut_until = now + duration_s
            self.cuts.append((now, now + duration_s))

    def retarget(self, vehicle_addr: tuple[str, int]) -> None:
        """Forward the uplink to another vehicle address from now on."""
        with self._lock:
            self.vehicle_addr = vehicle_addr

    # ------------------------------------------------------------------
    def _impair(self, direction: str, packet: bytes, now: float) -> None:
        forwarded = self._impair_one(direction, packet, now)
        if self.record:
            ids, system_id = mavlink_ids(packet)
            self.log.append(PacketRecord(now, direction, ids, system_id, forwarded))

    def _impair_one(self, direction: str, packet: bytes, now: float) -> bool:
        rule = self.up if direction == "up" else self.down
        stats = self.stats[direction]
        stats.received += 1
        rng = self._rng
        if now < self._cut_until:
            stats.dropped += 1
            return False
        if rule.burst_enter > 0:
            if self._bad[direction]:
                self._bad[direction] = rng.random() >= rule.burst_exit
            else:
                self._bad[direction] = rng.random() < rule.burst_enter
        loss = rule.burst_loss if self._bad[direction] else rule.loss
        if rule.drop_message_ids and rule.drop_message_ids.intersection(mavlink_ids(packet)[0]):
            loss = 1.0
        if rng.random() < loss:
            stats.dropped += 1
            return False
        copies = [packet]
        if rng.random() < rule.duplicate:
            copies.append(packet)
            stats.duplicated += 1
        queued = False
        for copy in copies:
            delay = rule.latency_s + (rng.uniform(0, rule.jitter_s) if rule.jitter_s else 0.0)
            if rng.random() < rule.reorder:
                delay += rule.reorder_delay_s   # packets sent after it overtake it
                stats.reordered += 1
            if rule.bandwidth_bytes_s > 0:
                # The packet goes on the wire once the ones before it have left.
                start = max(now, self._link_free_at[direction])
                if start - now > rule.max_backlog_s:
                    stats.throttled += 1
                    stats.dropped += 1
                    continue
                self._link_free_at[direction] = start + len(copy) / rule.bandwidth_bytes_s
                delay += self._link_free_at[direction] - now
            self._counter += 1
            heapq.heappush(self._queue, (now + delay, self._counter, direction, copy))
            queued = True
        return queued

    def _flush(self, now: float) -> None:
        while self._queue and self._queue[0][0] <= now:
            _, _, direction, packet = heapq.heappop(self._queue)
            try:
                if direction == "up":
                    self._back.sendto(packet, self.vehicle_addr)  # as of now (retarget)
                elif self._gcs_addr is not None:
                    self._front.sendto(packet, self._gcs_addr)
                else:
                    continue
                self.stats[direction].sent += 1
            except OSError:
                pass

    def _run(self) -> None:
        sockets = [self._front, self._back]
        while not self._stop.is_set():
            now = time.monotonic()
            wait = 0.02
            if self._queue:
                wait = max(0.0, min(wait, self._queue[0][0] - now))
            try:
                readable, _, _ = select.select(sockets, [], [], wait)
            except (OSError, ValueError):
                return
            now = time.monotonic()
            with self._lock:
                for sock in readable:
                    try:
                        packet, addr = sock.recvfrom(65535)
                    except OSError:
                        continue
                    if sock is self._front:
                        self._gcs_addr = addr
                        self._impair("up", packet, now)
                    else:
                        self._impair("down", packet, now)
                self._flush(now)

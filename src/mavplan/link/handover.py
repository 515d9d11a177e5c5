"""Handing a MAVLink message to a parser in the same process without the wire in between.

A campaign run flies the ground station and the simulated vehicle in one thread: whatever
one end sends, the other end's pymavlink parser decodes from the bytes. Packing a frame
(header, x25 CRC) and decoding it again (CRC, unpack, a new object) cost ~12 µs a message;
`hand_over` gives the receiver the very object its `decode` would have made, for ~3 µs:

- the payload is packed by the message's own `pack` (so a value that does not fit raises
  struct.error there, as a send does) and unpacked with the receiving class's format, in
  `decode`'s field order, strings cut at their trailing NULs: floats come out rounded to
  float32, ints and char arrays as the wire carries them, extension fields as MAVLink 2 does;
- its header is what the sender's encoder would have stamped (seq, source system and
  component, the MAVLink 2 payload length without its trailing zeros); the encoder's
  sequence and counters advance and its send callback runs, as `MAVLink.send` does them.

What is not made is the frame itself: `wire_frame(message)` rebuilds it when something asks
for the bytes (a raw hook: the tlog), identical to the one that would have been sent. A
message that cannot be handed over faithfully is not (`hand_over` returns False; the caller
sends its bytes): a signing sender or a receiver that checks signatures, or a message the
receiver's dialect does not define the same way (it would decode as UNKNOWN or a CRC error).
"""

from __future__ import annotations

import operator
import sys
from collections.abc import Callable
from typing import Any

from mavplan.link._mavlink import mavlink

__all__ = ["FRAME_V2_OVERHEAD_BYTES", "HandoverEncoder", "count_received", "hand_over", "wire_frame"]

FRAME_V2_OVERHEAD_BYTES = mavlink.HEADER_LEN_V2 + 2   # an unsigned MAVLink 2 frame's header and CRC


def _payload_only(mav: Any, crc_extra: int, payload: bytes, force_mavlink1: bool = False) -> bytes:
    return payload


class _Plan:
    """How one sender class becomes the receiving dialect's object, as `decode` makes it."""

    __slots__ = ("msg_id", "cls", "unpack", "reorder", "strings", "arrays", "sender_header")

    def __init__(self, sender_cls: type, receiver_cls: type) -> None:
        self.msg_id = receiver_cls.id
        self.cls = receiver_cls
        self.unpack = receiver_cls.unpacker.unpack
        self.sender_header = sys.modules[sender_cls.__module__].MAVLink_header
        orders, lengths = receiver_cls.orders, receiver_cls.lengths
        sample = self.unpack(bytes(receiver_cls.unpacker.size))   # the types each slot has
        # decode: no arrays → field i is slot orders[i]; with arrays a field of L > 1 slots
        # is their list (unless a char array, one bytes slot), starting at sum(lengths[:order])
        self.arrays: tuple[tuple[int, int], ...] | None = None
        if sum(lengths) == len(lengths):
            self.reorder = (operator.itemgetter(*orders) if len(orders) > 1
                            else lambda t, i=orders[0]: (t[i],))
            fields = [sample[i] for i in orders]
        else:
            starts = [sum(lengths[:order]) for order in orders]
            self.arrays = tuple((start, 0 if isinstance(sample[start], bytes) else lengths[order])
                                for start, order in zip(starts, orders))
            self.reorder = None
            fields = [sample[start] for start in starts]
        self.strings = tuple(i for i, value in enumerate(fields) if isinstance(value, bytes))

    def fields(self, payload: bytes) -> Any:
        """The constructor arguments `decode` gives for this full payload."""
        t = self.unpack(payload)
        if self.arrays is None:
            values = self.reorder(t)
        else:
            values = [t[start] if length <= 1 else list(t[start:start + length])
                      for start, length in self.arrays]
        if self.strings:
            values = list(values)
            for i in self.strings:
                values[i] = values[i].rstrip(b"\x00")
        return values


# A memo of `_plan`, a pure function of two message classes (as functools.cache would keep):
# nothing a caller does changes what it holds.
_PLANS: dict[tuple[type, type], _Plan | None] = {}


def _plan(sender_cls: type, receiver_cls: type) -> _Plan | None:
    module = sys.modules[receiver_cls.__module__]
    made = module.mavlink_map.get(getattr(sender_cls, "id", None))
    same = (made is not None and made.crc_extra == sender_cls.crc_extra
            and made.unpacker.format == sender_cls.unpacker.format
            and float(module.WIRE_PROTOCOL_VERSION) == 2.0
            and float(sys.modules[sender_cls.__module__].WIRE_PROTOCOL_VERSION) == 2.0)
    plan = _PLANS[sender_cls, receiver_cls] = _Plan(sender_cls, made) if same else None
    return plan


def hand_over(sender: Any, message: Any, receiver: Any, deliver: Callable[[Any], None]) -> bool:
    """Send `message` from the encoder `sender` (a pymavlink MAVLink) to the parser
    `receiver` (a pymavlink MAVLink of any MAVLink 2 dialect): `deliver(received)` gets what
    `receiver.decode` would have made of the frame `sender.send(message)` writes, and
    `sender` advances as that send does (module docstring). Raises what the send raises for
    a value that does not fit. False, with nothing done, when it cannot be faithful: then
    send the bytes (`sender.send`)."""
    if sender.signing.sign_outgoing or receiver.signing.secret_key is not None:
        return False
    key = (type(message), type(receiver))
    plan = _PLANS[key] if key in _PLANS else _plan(*key)
    if plan is None:
        return False
    message._pack = _payload_only          # its own pack, stopped where it would frame (_pack)
    try:
        payload = message.pack(None)      # the full payload, before MAVLink 2 cuts its zeros
    finally:
        del message._pack
    size = len(payload.rstrip(b"\x00")) or min(1, len(payload))   # MAVLink 2's cut
    received = plan.cls(*plan.fields(payload))
    seq, system, component = sender.seq, sender.srcSystem, sender.srcComponent
    header = received._header             # the receiving module's, as decode makes it
    header.mlen, header.seq, header.srcSystem, header.srcComponent = size, seq, system, component
    # the sent message as `_pack` leaves it, but for its frame (wire_frame makes it if asked)
    message._header = plan.sender_header(plan.msg_id, 0, 0, size, seq, system, component)
    message._payload = payload[:size]
    message._msgbuf = bytearray()
    message._crc = None
    deliver(received)
    sender.seq = (seq + 1) % 256
    sender.total_packets_sent += 1
    sender.total_bytes_sent += size + FRAME_V2_OVERHEAD_BYTES
    if (sender.send_callback is not None and sender.send_callback_args is not None
            and sender.send_callback_kwargs is not None):
        sender.send_callback(message, *sender.send_callback_args, **sender.send_callback_kwargs)
    return True


def count_received(parser: Any, message: Any) -> None:
    """Count a handed-over `message` on the `parser` it was handed to, as receiving its
    frame would have (packets, bytes), and run the parser's callback if it has one."""
    parser.total_packets_received += 1
    parser.total_bytes_received += message._header.mlen + FRAME_V2_OVERHEAD_BYTES
    if (parser.callback is not None and parser.callback_args is not None
            and parser.callback_kwargs is not None):
        parser.callback(message, *parser.callback_args, **parser.callback_kwargs)


class _Stamp:
    """What a message's `pack` reads of its encoder: the header's ids, no signing."""

    class _Unsigned:
        sign_outgoing = False

    signing = _Unsigned()

    def __init__(self, seq: int, system: int, component: int) -> None:
        self.seq, self.srcSystem, self.srcComponent = seq, system, component


def wire_frame(message: Any) -> bytearray:
    """The bytes of `message` on the wire: a received or sent message's own frame, or, for
    one handed over (`hand_over`, on either side), the frame its send would have written,
    made now (and kept) from its header and fields."""
    frame = message.get_msgbuf()
    if frame:
        return frame
    header = message.get_header()
    received = message.get_payload() is None     # made by hand_over as a decode
    message.pack(_Stamp(header.seq, header.srcSystem, header.srcComponent))
    if received:
        message._payload = message._msgbuf[6:-2]   # as decode keeps it
    return message._msgbuf


class HandoverEncoder(mavlink.MAVLink):
    """The ground station's encoder on an in-memory link: pymavlink's (this dialect), whose
    `send` hands each message to `peer` (the other end's parser) through `deliver` when
    `hand_over` can, and writes its bytes to `file` otherwise (or while `peer` is None)."""

    def __init__(self, file: Any, deliver: Callable[[Any], None], *, srcSystem: int,
                 srcComponent: int, peer: Any = None) -> None:
        super().__init__(file, srcSystem=srcSystem, srcComponent=srcComponent, use_native=False)
        self.peer = peer
        self._deliver = deliver

    def send(self, mavmsg: Any, force_mavlink1: bool = False) -> None:
        peer = self.peer
        if peer is None or force_mavlink1 or not hand_over(self, mavmsg, peer, self._deliver):
            super().send(mavmsg, force_mavlink1=force_mavlink1)

"""The in-memory handover (link.handover): what the receiver gets is, attribute for attribute
and bit for bit, what decoding the sent frame gives; the sender advances as a send does; a
raw hook sees the very bytes the link would have carried."""

from __future__ import annotations

import copy
import math
import struct
import sys
from typing import Any

import numpy as np
import pytest

from pymavlink.dialects.v20 import ardupilotmega, common

import mavplan.campaign.run as campaign_run
import mavplan.link.handover as handover
from mavplan.campaign.conditions import Conditions
from mavplan.campaign.run import _SimulatedVehicle, run_options
from mavplan.link.fly import Flight
from mavplan.link.handover import count_received, hand_over, wire_frame
from mavplan.link.memory_transport import receive

_FRAME = ("_msgbuf", "_payload", "_crc", "_header")


def _bits(value: Any) -> Any:
    """A value as comparable bits: floats by their IEEE bytes (NaN, -0.0), lists item-wise."""
    if isinstance(value, float):
        return ("float", struct.pack("<d", value))
    if isinstance(value, (list, tuple)):
        return (type(value).__name__, tuple(_bits(v) for v in value))
    return (type(value).__name__, value)


def _attributes(message: Any, *, frame: bool = True) -> dict[str, Any]:
    found = {name: _bits(value) for name, value in vars(message).items()
             if frame or name not in _FRAME}
    if frame:
        found["_header"] = vars(message._header)
        found["_msgbuf"] = bytes(message._msgbuf)
        found["_payload"] = bytes(message._payload)
    return found


def _reference(sender_module: Any, ids: tuple[int, int, int], message: Any,
               receiver_type: type) -> tuple[bytes, Any, Any, Any]:
    """The bytes path: (frame, the sent message as packed, the decoded message, parser)."""
    frames: list[bytes] = []

    class File:
        def write(self, data: bytes) -> None:
            frames.append(bytes(data))

    seq, system, component = ids
    encoder = sender_module.MAVLink(File(), srcSystem=system, srcComponent=component)
    encoder.seq = seq
    sent = copy.copy(message)
    encoder.send(sent)
    parser = receiver_type(None)
    parser.robust_parsing = True
    decoded = parser.parse_buffer(frames[0])
    assert decoded is not None and len(decoded) == 1
    assert encoder.seq == (seq + 1) % 256 and encoder.total_bytes_sent == len(frames[0])
    return frames[0], sent, decoded[0], parser


def _assert_handed_over_as_decoded(sender: Any, message: Any, receiver: Any) -> Any:
    """Hand `message` over and check it against the bytes path; returns what was delivered."""
    ids = (sender.seq, sender.srcSystem, sender.srcComponent)
    packets, sent_bytes = sender.total_packets_sent, sender.total_bytes_sent
    frame, sent, decoded, parser = _reference(sys.modules[type(message).__module__], ids,
                                              message, type(receiver))
    delivered: list[Any] = []
    assert hand_over(sender, message, receiver, delivered.append)
    (got,) = delivered
    assert type(got) is type(decoded)
    assert _attributes(got, frame=False) == _attributes(decoded, frame=False)
    assert vars(got._header) == vars(decoded._header)
    assert (sender.seq, sender.total_packets_sent, sender.total_bytes_sent) == \
        ((ids[0] + 1) % 256, packets + 1, sent_bytes + len(frame))
    assert vars(message._header) == vars(sent._header)      # stamped as the send stamps it
    fresh = type(receiver)(None)
    assert receive(fresh, got) == [got]
    assert (fresh.total_packets_received, fresh.total_bytes_received) == \
        (parser.total_packets_received, parser.total_bytes_received)
    # the frames, made when asked for, are the sent one, on both sides
    assert bytes(wire_frame(copy.copy(message))) == frame
    assert bytes(wire_frame(got)) == frame
    assert _attributes(got) == _attributes(decoded)           # now to the last attribute
    return got


def _edge_messages(mav: Any) -> list[Any]:
    """Messages whose values the wire changes: float64 → float32, NaN, ±inf, -0.0,
    denormals, numpy scalars, bools, strings with NULs inside and at full length, arrays,
    extension fields, a payload of zeros (cut to one byte)."""
    tiny, huge = 1e-45, 3.4e38
    return [
        mav.attitude_encode(4_000_000_000, 0.1, -0.0, math.nan, math.inf, -math.inf, tiny),
        mav.attitude_encode(0, huge, 1.0 / 3.0, np.float64(2.0 / 3.0), np.float32(0.7), 5, True),
        mav.system_time_encode(0, 0),
        mav.heartbeat_encode(2, 12, 1, 0, 3),
        mav.statustext_encode(4, b"abc\x00def", 0, 0),
        mav.statustext_encode(6, b"x" * 50, 7, 2),
        mav.statustext_encode(6, b"\xffnot ascii", 0, 0),
        mav.param_value_encode(b"MPC_XY_VEL_MAX", 12.345678, 9, 900, 17),
        mav.battery_status_encode(0, 1, 1, 32767, [11100, 12000] + [65535] * 8, -1, -1, -1,
                                  87, 0, 1, [0, 4000, 0, 0], 2, 5),
        mav.attitude_quaternion_encode(7, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3,
                                       [math.nan, 0.0, 0.0, 1.0]),
        mav.command_long_encode(1, 1, 400, 0, 1.0, 21196.0, math.nan, math.nan, 0.0, 0.0, 0.0),
        mav.command_ack_encode(176, 4, 255, -123456, 255, 190),
        mav.set_position_target_local_ned_encode(
            np.uint32(123456), 1, 1, 1, np.uint16(0x0DC0), np.float64(1.2345678901),
            np.float64(-2.5e-8), -8.0, 0.25, 0.0, 0.0, 0.0, 0.0, 0.0, math.nan, 0.0),
        mav.global_position_int_encode(9, -473977420, 85455940, -1000, 8000, -1, 2, -3, 359),
        mav.timesync_encode(-2**63, 2**63 - 1),
        mav.autopilot_version_encode(0xFFFF, 2**32 - 1, 0, 0, 0, [1, 2, 3, 4, 5, 6, 7, 8],
                                     [0] * 8, [9] * 8, 0, 0, 2**64 - 1, list(range(18))),
    ]


@pytest.mark.parametrize("sender_dialect, receiver_dialect",
                         [(common, ardupilotmega), (ardupilotmega, common),
                          (ardupilotmega, ardupilotmega)])
def test_a_handed_over_message_is_what_decoding_its_frame_gives(sender_dialect,
                                                                 receiver_dialect) -> None:
    class Discard:
        def write(self, data: bytes) -> None:
            pass

    sender = sender_dialect.MAVLink(Discard(), srcSystem=1, srcComponent=1)
    receiver = receiver_dialect.MAVLink(None)
    sender.seq = 245                                # the sequence wraps on the way
    for message in _edge_messages(sender):
        _assert_handed_over_as_decoded(sender, message, receiver)
        sender.send(message)                        # as bytes, and then again handed over
        _assert_handed_over_as_decoded(sender, message, receiver)  # (a command re-sent)
    assert sender.seq == (245 + 3 * len(_edge_messages(sender))) % 256


def test_what_cannot_be_handed_over_faithfully_is_left_to_the_bytes() -> None:
    receiver = common.MAVLink(None)
    sender = ardupilotmega.MAVLink(None, srcSystem=1, srcComponent=1)
    nothing: list[Any] = []
    # a message the receiver's dialect lacks (it decodes as UNKNOWN)
    assert not hand_over(sender, sender.meminfo_encode(1, 2, 3), receiver, nothing.append)
    signing = ardupilotmega.MAVLink(None, srcSystem=1, srcComponent=1)
    signing.signing.secret_key, signing.signing.sign_outgoing = b"k" * 32, True
    assert not hand_over(signing, signing.heartbeat_encode(2, 12, 1, 0, 3), receiver,
                         nothing.append)
    checking = common.MAVLink(None)
    checking.signing.secret_key = b"k" * 32
    assert not hand_over(sender, sender.heartbeat_encode(2, 12, 1, 0, 3), checking,
                         nothing.append)
    assert nothing == [] and (sender.seq, sender.total_packets_sent, signing.seq) == (0, 0, 0)
    # a value that does not fit raises what the send raises, and nothing is sent
    with pytest.raises(struct.error):
        hand_over(sender, sender.heartbeat_encode(2, 12, 1, 2**40, 3), receiver, nothing.append)
    with pytest.raises(struct.error):
        sender.send(sender.heartbeat_encode(2, 12, 1, 2**40, 3))
    assert nothing == [] and sender.seq == 0
    # the receiving parser's callback runs, as parsing the frame runs it
    heard: list[str] = []
    receiver.set_callback(lambda message: heard.append(message.get_type()))
    count_received(receiver, ardupilotmega.MAVLink_heartbeat_message(2, 12, 1, 0, 3, 3))
    assert heard == ["HEARTBEAT"]


def _spy_on_hand_over(monkeypatch: pytest.MonkeyPatch) -> list[tuple]:
    """Record every hand_over of a run, both ways: (sender ids, the message as given, the
    receiver's type, the message delivered), the real hand_over doing the work."""
    real = handover.hand_over
    records: list[tuple] = []

    def recording(sender: Any, message: Any, receiver: Any, deliver: Any) -> bool:
        ids = (sender.seq, sender.srcSystem, sender.srcComponent)
        given = copy.copy(message)
        delivered: list[Any] = []

        def keep(received: Any) -> None:
            delivered.append(copy.copy(received))
            deliver(received)

        done = real(sender, message, receiver, keep)
        records.append((ids, given, type(receiver), delivered[0] if done else None))
        return done

    monkeypatch.setattr(handover, "hand_over", recording)          # the ground station's
    monkeypatch.setattr(campaign_run, "hand_over", recording)      # the vehicle's
    return records


DOWNLINK_TYPES = {"HEARTBEAT", "SYS_STATUS", "SYSTEM_TIME", "GPS_RAW_INT", "GLOBAL_POSITION_INT",
                  "LOCAL_POSITION_NED", "ATTITUDE", "HOME_POSITION", "BATTERY_STATUS", "VFR_HUD",
                  "TIMESYNC", "COMMAND_ACK", "PARAM_VALUE", "MISSION_CURRENT",
                  "NAV_CONTROLLER_OUTPUT", "RC_CHANNELS", "SERVO_OUTPUT_RAW"}
OWN_DOWNLINK_TYPES = {"px4": {"ATTITUDE_QUATERNION", "EXTENDED_SYS_STATE", "STATUSTEXT",
                              "POSITION_TARGET_LOCAL_NED"},
                      "ardupilot": {"EKF_STATUS_REPORT", "MEMINFO", "POWER_STATUS"}}
UPLINK_TYPES = {"HEARTBEAT", "SET_POSITION_TARGET_LOCAL_NED", "TIMESYNC", "COMMAND_LONG",
                "PARAM_REQUEST_READ"}


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_every_message_of_a_run_is_handed_over_as_its_frame_decodes(
        short_plan, monkeypatch, autopilot) -> None:
    records = _spy_on_hand_over(monkeypatch)
    result = campaign_run.fly_run(short_plan, Conditions(seed=2, wind_ned_m_s=(3.0, 1.0, 0.0),
                                                         jitter_ms=10.0, loss=0.02),
                                  autopilot=autopilot)
    assert result.outcome == "completed"
    kinds = {"down": set(), "up": set()}
    for (seq, system, component), given, receiver_type, got in records:
        assert got is not None, f"{given.get_type()} went as bytes"
        frame, _sent, decoded, _parser = _reference(sys.modules[type(given).__module__],
                                                    (seq, system, component), given,
                                                    receiver_type)
        assert type(got) is type(decoded)
        assert _attributes(got, frame=False) == _attributes(decoded, frame=False), \
            got.get_type()
        assert vars(got._header) == vars(decoded._header)
        assert bytes(wire_frame(got)) == frame
        kinds["down" if system == 1 else "up"].add(got.get_type())
    assert DOWNLINK_TYPES | OWN_DOWNLINK_TYPES[autopilot] <= kinds["down"]
    assert UPLINK_TYPES | ({"REQUEST_DATA_STREAM"} if autopilot == "ardupilot" else set()) \
        <= kinds["up"]
    assert len(records) > 2000


def _fly_recording(plan: Any, conditions: Conditions, hand_over_messages: bool
                   ) -> tuple[list[tuple[str, bytes]], Any]:
    world = _SimulatedVehicle(plan, conditions, hand_over_messages=hand_over_messages)
    world.vehicle.unix_start_s = 1.7e9   # SYSTEM_TIME's clock: the same for both flights
    connection = world.connect()
    packets: list[tuple[str, bytes]] = []
    connection.add_raw_hook(lambda packet, direction: packets.append((direction, packet)))
    try:
        summary = Flight(connection, plan, run_options()).run()
    finally:
        connection.close()
    return packets, summary


def test_a_raw_hook_sees_the_bytes_the_link_would_have_carried(short_plan) -> None:
    conditions = Conditions(seed=3, wind_ned_m_s=(2.0, 0.0, 0.0), gusts_w20_m_s=1.0,
                            jitter_ms=20.0, loss=0.03)
    objects, flown = _fly_recording(short_plan, conditions, hand_over_messages=True)
    frames, flown_as_bytes = _fly_recording(short_plan, conditions, hand_over_messages=False)
    assert flown.outcome == flown_as_bytes.outcome == "completed"
    assert len(objects) > 2000 and {d for d, _ in objects} == {"in", "out"}
    assert objects == frames
    assert flown.rms_tracking_error_m == flown_as_bytes.rms_tracking_error_m

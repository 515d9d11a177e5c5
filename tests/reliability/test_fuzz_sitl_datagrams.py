"""Structure-aware fuzzing of the simulated vehicle's datagram handler (`Sitl.feed`, one
datagram at a time, in-process with the control loop stepped by hand).

Where tests/sitl/test_ap_robustness.py blasts 100 000 random and bit-flipped datagrams,
these are valid MAVLink 2 frames with correct CRCs whose *fields* are hostile: enum values
out of range, NaN/inf/huge floats in commands and setpoints, MISSION_COUNT of 65 535,
sequence numbers out of range, mission types that do not exist, and frames whose payload
length lies (MAVLink 2 trims trailing zeros, so short payloads are legal). Properties: no
handler or telemetry exception, the loop keeps stepping with a finite state, nothing is
stored beyond the vehicle's limits, and everything the vehicle sends back decodes.
"""

from __future__ import annotations

import math
import socket
import struct
import time
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink2

from sitl.server import Sitl, SitlConfig
from sitl.vehicle.mission import MAX_ITEMS
from sitl.server import CONTROL_DT_S

SECONDS_PER_EXAMPLE = 5.0
NASTY = [math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e-45, 0.0, -0.0, 1.0, -1.0,
         21196.0, 1e7, 5.0, 2.0, 4.0, 65535.0, 2**31]
floats = st.sampled_from(NASTY) | st.floats(-1e9, 1e9, width=32)
u8, u16 = st.integers(0, 255), st.integers(0, 65535)
i32 = st.sampled_from([0, 1, -1, 2**31 - 1, -2**31, 473977420, 85455940, 900_000_001]) | \
    st.integers(-2**31, 2**31 - 1)
targets = st.sampled_from([(1, 1), (0, 0), (1, 0)])
commands = st.sampled_from([400, 400, 400, 400, 22, 22, 176, 176, 21, 20, 17, 300, 193, 224, 192, 178, 179, 511, 510,
                            512, 520, 246, 3000, 31000, 0, 65535])
mission_types = st.sampled_from([0, 1, 2, 3, 255, 7])
counts = st.sampled_from([0, 1, 2, 3, MAX_ITEMS, MAX_ITEMS + 1, 65535]) | u16
seqs = st.sampled_from([0, 1, 2, 3, 65535, MAX_ITEMS]) | u16
param_names = st.sampled_from([b"MIS_TAKEOFF_ALT", b"COM_OF_LOSS_T", b"MPC_XY_VEL_MAX",
                               b"NAV_ACC_RAD", b"MPC_TILTMAX_AIR", b"MAV_SYS_ID", b"X" * 16,
                               b"\xff\xfe", b""])


@st.composite
def hostile_upload(draw: Any, mav: Any) -> list[Any]:
    """A whole mission upload in protocol order whose items are near-valid: storable
    commands and frames around home, with hostile params, altitudes and coordinates."""
    ts, tc = draw(targets)
    mtype = draw(st.sampled_from([0, 0, 1, 2]))
    n = draw(st.integers(1, 5))
    out = [mav.mission_count_encode(ts, tc, n, mtype)]
    for seq in range(n):
        command = draw(st.sampled_from({0: [16, 22, 17, 20, 21, 178, 19], 1: [5001, 5003, 5004],
                                        2: [5100]}[mtype]))
        lat = draw(st.sampled_from([473977420, 473987420, 900_000_000, -900_000_000]) | i32)
        lon = draw(st.sampled_from([85455940, 85465940, 1_800_000_000]) | i32)
        out.append(mav.mission_item_int_encode(ts, tc, draw(st.sampled_from([seq, seq, seq + 1])),
                                               draw(st.sampled_from([3, 6, 0, 2])), command,
                                               0, 1, draw(floats), draw(floats), draw(floats),
                                               draw(floats), lat, lon,
                                               draw(st.sampled_from([10.0, 50.0]) | floats), mtype))
    return out


@st.composite
def hostile_messages(draw: Any, mav: Any) -> list[Any]:
    """Usually one well-formed message of a kind the vehicle acts on with hostile field
    values; sometimes a whole near-valid upload or a forced arm."""
    choice = draw(st.integers(0, 9))
    if choice == 0:
        return draw(hostile_upload(mav))
    if choice == 1:   # a clean forced arm, so the hostile fields also meet a flying vehicle
        return [mav.command_long_encode(1, 1, 400, 0, 1, 21196, 0, 0, 0, 0, 0)]
    return [draw(hostile_message(mav))]


@st.composite
def hostile_message(draw: Any, mav: Any) -> Any:
    """One well-formed message of a kind the vehicle acts on, with hostile field values."""
    ts, tc = draw(targets)
    kind = draw(st.integers(0, 12))
    f = [draw(floats) for _ in range(7)]
    f[0] = draw(st.sampled_from([1.0, 0.0]) | floats)    # arm/disarm and mode flags too
    if kind == 0:
        return mav.command_long_encode(ts, tc, draw(commands), draw(u8), *f)
    if kind == 1:
        return mav.command_int_encode(ts, tc, draw(u8), draw(commands), draw(u8), draw(u8),
                                      *f[:4], draw(i32), draw(i32), f[6])
    if kind == 2:
        return mav.set_position_target_local_ned_encode(draw(st.integers(0, 2**32 - 1)), ts, tc,
                                                        draw(u8), draw(u16), *f[:3], *f[3:6],
                                                        *f[:3], f[6], f[0])
    if kind == 3:
        return mav.set_position_target_global_int_encode(0, ts, tc, draw(u8), draw(u16),
                                                         draw(i32), draw(i32), *f[:7], f[0],
                                                         f[1])
    if kind == 4:
        return mav.mission_count_encode(ts, tc, draw(counts), draw(mission_types))
    if kind == 5:
        return mav.mission_item_int_encode(ts, tc, draw(seqs), draw(u8), draw(commands | u16),
                                           draw(u8), draw(u8), *f[:4], draw(i32), draw(i32),
                                           f[6], draw(mission_types))
    if kind == 6:
        return mav.mission_item_encode(ts, tc, draw(seqs), draw(u8), draw(u16), draw(u8),
                                       draw(u8), *f, draw(mission_types))
    if kind == 7:
        return (mav.mission_request_int_encode if draw(st.booleans())
                else mav.mission_request_encode)(ts, tc, draw(seqs), draw(mission_types))
    if kind == 8:
        return draw(st.sampled_from([
            mav.mission_set_current_encode(ts, tc, draw(seqs)),
            mav.mission_clear_all_encode(ts, tc, draw(mission_types)),
            mav.mission_ack_encode(ts, tc, draw(u8), draw(mission_types)),
            mav.mission_request_list_encode(ts, tc, draw(mission_types))]))
    if kind == 9:
        return mav.set_mode_encode(ts, draw(u8), draw(st.integers(0, 2**32 - 1)))
    if kind == 10:
        return mav.param_set_encode(ts, tc, draw(param_names), f[0], draw(u8))
    if kind == 11:
        return mav.param_request_read_encode(ts, tc, draw(param_names), draw(st.integers(-32768, 32767)))
    return mav.command_long_encode(ts, tc, 511, 0, draw(st.integers(0, 400)) * 1.0, f[1], *f[2:])


def _pack(mav: Any, message: Any, payload_length: int | None) -> bytes:
    """Pack with a correct CRC; optionally with the payload cut or zero-padded to
    `payload_length` bytes (trimmed frames are legal MAVLink 2, longer ones are not)."""
    frame = bytearray(message.pack(mav))
    if payload_length is None:
        return bytes(frame)
    n = frame[1]
    payload = bytes(frame[10:10 + n])[:payload_length].ljust(payload_length, b"\0")
    header = bytearray(frame[:10])
    header[1] = payload_length
    crc = mavlink2.x25crc(bytes(header[1:]) + payload)
    crc.accumulate(struct.pack("B", message.crc_extra))
    return bytes(header) + payload + struct.pack("<H", crc.crc)


class Vehicle:
    """An in-process vehicle whose loop the test steps; replies land on a sink socket."""

    def __init__(self) -> None:
        self.sitl = Sitl(SitlConfig(endpoints=["udpin://127.0.0.1:0"], speed=0.0))
        self.sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sink.bind(("127.0.0.1", 0))
        self.sink.setblocking(False)
        self.address = self.sink.getsockname()
        self.parser = mavlink2.MAVLink(None)
        self.replies = 0
        self.fed = self.handled = 0
        self.seen_armed = self.seen_stored = False

    def step(self, periods: int = 1) -> None:
        for _ in range(periods):
            self.sitl.autopilot.tick(CONTROL_DT_S, self.sitl._steps)
            self.sitl.autopilot.protocol.poll()

    def drain(self) -> None:
        """Decode every reply: the vehicle never sends a malformed frame."""
        while True:
            try:
                data, _ = self.sink.recvfrom(65536)
            except BlockingIOError:
                return
            message = self.parser.decode(bytearray(data))
            assert message.get_type() not in ("BAD_DATA", "UNKNOWN")
            self.replies += 1

    def close(self) -> None:
        self.sitl.close()
        self.sink.close()


@pytest.fixture(scope="module")
def vehicle():
    v = Vehicle()
    try:
        v.step(60)   # GPS fix, so arming and mode changes are possible at all
        yield v
    finally:
        v.close()


@settings(max_examples=120, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_fuzz_sitl_hostile_fields_in_valid_frames(vehicle: Vehicle, data: st.DataObject) -> None:
    mav = mavlink2.MAVLink(None, srcSystem=data.draw(st.sampled_from([255, 42, 1])),
                           srcComponent=data.draw(st.sampled_from([190, 0, 1, 25])))
    ap = vehicle.sitl.autopilot
    started = time.monotonic()
    for _ in range(data.draw(st.integers(1, 10), label="messages")):
        for message in data.draw(hostile_messages(mav)):
            length = data.draw(st.none() | st.none() | st.integers(1, 255), label="payload length")
            vehicle.fed += 1
            vehicle.handled += vehicle.sitl.feed(_pack(mav, message, length), vehicle.address)
            vehicle.step(data.draw(st.integers(0, 3), label="periods"))
        vehicle.seen_armed |= ap.armed
        vehicle.seen_stored |= any(ap.protocol.plans.values())
    vehicle.step(2)
    vehicle.drain()
    assert time.monotonic() - started < SECONDS_PER_EXAMPLE
    assert getattr(ap, "handler_errors", 0) == 0, ap.last_handler_error
    assert ap.telemetry_errors == 0, ap.last_telemetry_error
    state = ap.state
    assert all(math.isfinite(v) for v in (*state.position_ned_m, *state.velocity_ned_m_s))
    assert ap.sim.status.name in ("RUNNING", "CRASHED")
    assert all(len(plan) <= MAX_ITEMS for plan in ap.protocol.plans.values())
    assert set(ap.protocol.plans) == {0, 1, 2}


def test_fuzz_sitl_vehicle_still_answers_after_the_fuzzing(vehicle: Vehicle) -> None:
    """Run after the fuzz above (same module-scoped vehicle): a clean request still works."""
    mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    before = vehicle.replies
    vehicle.sitl.feed(bytes(mav.command_long_encode(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0).pack(mav)),
                      vehicle.address)
    vehicle.step(3)
    vehicle.drain()
    assert vehicle.replies > before
    # the fuzz reached the handlers and changed the vehicle's state, not just its parser
    recent = [text for _, _, text in vehicle.sitl.autopilot.statustexts][-5:]
    assert vehicle.handled > vehicle.fed // 2, "the frames did not reach the handlers"
    assert vehicle.seen_armed and vehicle.seen_stored, recent
    assert getattr(vehicle.sitl.autopilot, "handler_errors", 0) == 0

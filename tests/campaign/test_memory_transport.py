"""The in-memory link: seeded loss, latency with jitter, order kept, simulated time only."""

from __future__ import annotations

import numpy as np
import pytest

from pymavlink.dialects.v20 import ardupilotmega, common

from mavplan.link.memory_transport import DelayLine, OutageSchedule, parse_packet


def test_loss_fraction_follows_the_probability_and_the_seed() -> None:
    def dropped(seed: int) -> int:
        line = DelayLine(np.random.default_rng(seed), 0.0, 0.0, 0.2)
        for k in range(5000):
            line.put(bytes([k % 256]), k * 0.001)
        return line.dropped
    assert dropped(1) == dropped(1)
    assert 900 < dropped(1) < 1100 and dropped(1) != dropped(2)


def test_delivery_waits_for_the_latency_and_keeps_order() -> None:
    line = DelayLine(np.random.default_rng(3), 0.05, 0.02, 0.0)
    for k in range(100):
        line.put(bytes([k]), k * 0.001)
    assert line.take(0.029) == []            # nothing before latency - jitter
    delivered = line.take(0.05) + line.take(0.2)
    assert [d[0] for d in delivered] == list(range(100))   # in order, none lost
    assert line.take(10.0) == []


def test_refuses_a_loss_of_one() -> None:
    with pytest.raises(ValueError):
        DelayLine(np.random.default_rng(0), 0.0, 0.0, 1.0)


def test_outages_lose_every_packet_while_down_and_depend_on_the_seed_alone() -> None:
    def line(seed: int) -> tuple[DelayLine, OutageSchedule]:
        outages = OutageSchedule(np.random.default_rng(seed), rate_per_s=0.1, mean_s=2.0)
        return DelayLine(np.random.default_rng(99), 0.0, 0.0, 0.0, outages=outages), outages
    up, outages = line(5)
    for k in range(20_000):                      # 2000 s at 10 Hz
        up.put(bytes([k % 256]), k * 0.1)
    spells = outages.spells_until(2000.0)
    down_s = sum(min(end, 2000.0) - start for start, end in spells)
    # two-state channel: down a fraction rate·mean / (1 + rate·mean) = 1/6 of the time
    assert 0.10 < down_s / 2000.0 < 0.23 and 150 < len(spells) < 260
    assert abs(up.dropped - down_s * 10) <= 2 * len(spells)   # every packet while down, no other
    # asked about at other moments, the same seed draws the same spells
    sparse = OutageSchedule(np.random.default_rng(5), rate_per_s=0.1, mean_s=2.0)
    for t in range(0, 2000, 37):
        sparse.down(float(t))
    assert sparse.spells_until(2000.0) == spells
    assert line(6)[1].spells_until(2000.0) != spells


def test_no_outage_rate_means_never_down() -> None:
    never = OutageSchedule(np.random.default_rng(1), rate_per_s=0.0, mean_s=5.0)
    assert not any(never.down(t) for t in np.linspace(0, 1e6, 50))
    with pytest.raises(ValueError):
        OutageSchedule(np.random.default_rng(1), rate_per_s=1.0, mean_s=0.0)


def _frames(dialect, key: bytes | None) -> list[bytes]:
    encoder = dialect.MAVLink(None, srcSystem=1, srcComponent=1)
    if key is not None:
        encoder.signing.secret_key, encoder.signing.sign_outgoing = key, True
        encoder.signing.link_id, encoder.signing.timestamp = 1, 10**9
    frames = []
    for k in range(4):
        frames.append(bytes(encoder.attitude_encode(k, 0.1 * k, 0.2, 0.3, 0.4, 0.5, 0.6)
                            .pack(encoder)))
        encoder.seq += 1
        frames.append(bytes(encoder.heartbeat_encode(2, 12, 1, 0, 3, 3).pack(encoder)))
        encoder.seq += 1
    return frames


def _parser(dialect, key: bytes | None):
    parser = dialect.MAVLink(None)
    parser.robust_parsing = True
    if key is not None:
        parser.signing.secret_key = key
        parser.signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id == 0
    return parser


def _state(parser) -> tuple:
    signing = parser.signing
    return (parser.total_bytes_received, parser.total_packets_received,
            parser.total_receive_errors, parser.expected_length,
            bytes(parser.buf[parser.buf_index:]), dict(signing.stream_timestamps),
            signing.goodsig_count, signing.badsig_count, signing.unsigned_count,
            signing.reject_count)


@pytest.mark.parametrize("dialect", [ardupilotmega, common])
@pytest.mark.parametrize("key", [None, b"k" * 32])
def test_parse_packet_gives_what_parse_buffer_gives(dialect, key) -> None:
    frames = _frames(dialect, key)
    signed = 13 if key else 0
    bad_crc = bytearray(frames[0])
    bad_crc[-1 - signed] ^= 0xFF
    bad_flags = bytearray(frames[1])
    bad_flags[2] |= 4
    v1_encoder = dialect.MAVLink(None, srcSystem=3, srcComponent=1)
    v1 = bytes(v1_encoder.heartbeat_encode(2, 12, 1, 0, 3, 3).pack(v1_encoder,
                                                                  force_mavlink1=True))
    packets = [*frames, bytes(bad_crc), bytes(bad_flags), v1, frames[2][:7], frames[2][7:],
               frames[3] + frames[4], b"\x00\x01" + frames[5], frames[6], frames[0]]
    reference, fast = _parser(dialect, key), _parser(dialect, key)
    kinds = []
    for packet in packets:
        expected = reference.parse_buffer(packet) or []
        got = parse_packet(fast, packet)
        assert [(m.get_type(), str(m), bytes(m.get_msgbuf())) for m in got] == \
            [(m.get_type(), str(m), bytes(m.get_msgbuf())) for m in expected]
        assert _state(fast) == _state(reference)
        kinds += [m.get_type() for m in got]
    # every case was met: good frames, bad ones (CRC, flags, prefix, a replayed signature)
    assert kinds.count("ATTITUDE") >= 4 and kinds.count("BAD_DATA") >= 3
    assert ("HEARTBEAT" in kinds) and fast.total_receive_errors >= 3

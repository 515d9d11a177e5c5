"""RoundTripMeter against the built-in simulator: direct, and through the seeded lossy relay."""

from __future__ import annotations

import socket
import statistics
import time
from collections.abc import Iterator

import pytest
from lossy_relay import Impairment, LossyRelay

from mavplan.demo import SitlProcess, start_sitl
from mavplan.link._mavlink import mavlink
from mavplan.link.pacing import VehicleClock
from mavplan.link.session import Session
from mavplan.link.telemetry_watch import TelemetryWatch
from mavplan.link.timesync import RoundTripMeter

SPEED = 5.0       # as `mavplan fly` runs the simulator
RATE_HZ = 20.0    # faster than in flight, so a window fills within a second or two


@pytest.fixture(scope="module")
def sitl() -> Iterator[SitlProcess]:
    process = start_sitl(speed=SPEED)
    try:
        yield process
    finally:
        process.stop()


def via_relay(sitl: SitlProcess, rule: Impairment, seed: int) -> LossyRelay:
    return LossyRelay(("127.0.0.1", sitl.port), up=rule, down=rule, seed=seed)


def run_for(seconds: float, until=lambda: False) -> None:
    """Let the meters' threads work for at most `seconds` (wall), or until `until()`."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and not until():
        time.sleep(0.05)


def test_clean_loopback_round_trip_is_small(sitl):
    with Session(sitl.url) as session:
        session.wait_vehicle(timeout_s=5.0)
        never = RoundTripMeter(session, rate_hz=RATE_HZ, window=1000, min_samples=1000)
        assert never.lead_wall_s is None and never.lead_vehicle_s(SPEED) == 0.0
        with RoundTripMeter(session, rate_hz=RATE_HZ, window=30) as meter, never:
            assert meter.round_trip_s is None and meter.lead_vehicle_s(SPEED) == 0.0
            run_for(3.0, until=lambda: meter.samples >= 20)
        sent = meter.requests_sent
        time.sleep(0.2)
        assert meter.requests_sent == sent            # stopped: nothing more goes out
    print(f"clean loopback: median {meter.round_trip_s * 1e3:.2f} ms, "
          f"min {meter.min_round_trip_s * 1e3:.2f} ms over {meter.samples}")
    assert meter.samples >= 20
    assert meter.round_trip_s < 0.010 and meter.lead_wall_s < 0.010
    assert meter.lead_vehicle_s(SPEED) == pytest.approx(SPEED * meter.lead_wall_s)
    # Two meters on one session: each ignores the other's replies.
    assert meter.replies_ignored > 0 and never.replies_ignored > 0
    assert never.lead_wall_s is None and never.lead_vehicle_s(SPEED) == 0.0


def test_added_latency_is_measured_and_matches_the_setpoint_lateness(sitl):
    """40 ± 10 ms each way (uniform 30..50 ms): RTT median ≈ 80 ms, minimum ≥ 60 ms. The
    lead also matches what it is for: how late, on the vehicle's clock, a message sent at
    the ground station's "vehicle time now" (`VehicleClock`) arrives there (the simulator's
    reply stamps `tc1` with its time of receipt)."""
    rule = Impairment(latency_s=0.030, jitter_s=0.020)
    lateness_vehicle_s: list[float] = []
    clock = VehicleClock()
    with via_relay(sitl, rule, seed=7) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        session.wait_vehicle(timeout_s=5.0)
        watch = TelemetryWatch(session, clock)

        def on_reply(message) -> None:
            if message.tc1 > 0 and clock.ready:
                lateness_vehicle_s.append(message.tc1 / 1e9 - clock.vehicle_s(message.ts1 / 1e9))

        unregister = session.on_message(["TIMESYNC"], on_reply)
        capped = RoundTripMeter(session, rate_hz=RATE_HZ, max_lead_s=0.030)
        try:
            with RoundTripMeter(session, rate_hz=RATE_HZ, window=60) as meter, capped:
                run_for(6.0, until=lambda: meter.samples >= 60 and len(lateness_vehicle_s) >= 40)
        finally:
            unregister()
            watch.close()
    median_s, min_s, lead_s = meter.round_trip_s, meter.min_round_trip_s, meter.lead_wall_s
    lateness_s = statistics.median(lateness_vehicle_s) / clock.rate
    print(f"40±10 ms each way: median {median_s * 1e3:.1f} ms, min {min_s * 1e3:.1f} ms, "
          f"lead {lead_s * 1e3:.1f} ms wall, measured lateness {lateness_s * 1e3:.1f} ms wall "
          f"(rate {clock.rate:.3f}) over {meter.samples}")
    assert meter.samples >= 50
    assert 0.060 <= min_s <= 0.072                 # never below the relay's 2 × 30 ms
    assert 0.076 <= median_s <= 0.088              # 80 ms + the loopback's ~1 ms
    assert lead_s == pytest.approx((min_s + median_s) / 2)
    assert abs(lead_s - lateness_s) <= 0.008
    assert meter.lead_vehicle_s(clock.rate) == pytest.approx(lead_s * clock.rate)
    assert capped.lead_wall_s == 0.030             # the cap holds however long the link
    assert capped.lead_vehicle_s(SPEED) == pytest.approx(0.030 * SPEED)


def test_converges_under_loss_duplication_and_reordering(sitl):
    # One relay draw decides each packet in arrival order, so which round trips a reorder
    # delays varies from run to run. At reorder=0.2 about a third of the round trips are
    # late, and half of a 20-sample window was late in about one run in seven (measured:
    # 3 of 12 on the code before and 1 of 12 after the last change): the median then is a
    # late one. At 0.1 about one in six is late, and a late median needs 10 of 20 (p < 0.001).
    rule = Impairment(loss=0.30, duplicate=0.2, reorder=0.1, reorder_delay_s=0.03,
                      latency_s=0.020)
    with via_relay(sitl, rule, seed=11) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        session.wait_vehicle(timeout_s=5.0)
        with RoundTripMeter(session, rate_hz=RATE_HZ, window=20) as meter:
            run_for(4.0, until=lambda: meter.samples >= 20)
        dropped = relay.stats["up"].dropped + relay.stats["down"].dropped
        duplicated = relay.stats["up"].duplicated + relay.stats["down"].duplicated
        reordered = relay.stats["up"].reordered + relay.stats["down"].reordered
    rtts = meter.round_trips_s()
    print(f"30 % loss: {meter.replies_counted} of {meter.requests_sent} requests answered, "
          f"median {meter.round_trip_s * 1e3:.1f} ms, min {meter.min_round_trip_s * 1e3:.1f} "
          f"ms, {meter.replies_ignored} duplicates ignored")
    assert dropped > 0 and duplicated > 0 and reordered > 0
    assert meter.samples == 20
    assert meter.replies_counted < meter.requests_sent     # losses are just not counted
    assert meter.replies_ignored > 0                       # a duplicate counts once
    assert min(rtts) >= 0.040                              # 2 × 20 ms, never less
    assert 0.040 <= meter.round_trip_s <= 0.050            # reordered ones add 30 ms


def test_foreign_and_malformed_replies_are_ignored(sitl):
    """A second ground station's requests (answered to every peer by the simulator) and
    packets injected as the vehicle (replays, garbage stamps, corrupt bytes)."""
    old_ns = time.monotonic_ns() - 3_000_000_000   # would read as a 3 s round trip
    foreign_stamps = {old_ns + k for k in range(10)}
    replies_in: list[bytes] = []
    foreign_seen: list[int] = []

    def tap(packet: bytes, direction: str) -> None:
        if direction == "in" and len(packet) > 9 and packet[0] == 0xFD and packet[7] == 111:
            replies_in.append(packet)

    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    inject = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        with Session(sitl.url, raw_hook=tap) as session:
            session.wait_vehicle(timeout_s=5.0)
            unregister = session.on_message(
                ["TIMESYNC"], lambda m: foreign_seen.append(m.ts1) if m.ts1 in foreign_stamps else None)
            # The session's own UDP socket: where any other sender on the link lands.
            session_addr = session._conn.port.getsockname()
            ground = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
            as_vehicle = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
            with RoundTripMeter(session, rate_hz=RATE_HZ, window=40) as meter:
                run_for(2.0, until=lambda: meter.samples >= 5)
                other.sendto(ground.heartbeat_encode(6, 8, 0, 0, 4).pack(ground),
                             ("127.0.0.1", sitl.port))
                for stamp in sorted(foreign_stamps):   # paced: a loaded simulator's socket
                    other.sendto(ground.timesync_encode(0, stamp).pack(ground), ("127.0.0.1", sitl.port))
                    time.sleep(0.005)                 # buffer dropped 4 of a burst of 10
                garbage = [(-5, meter_stamp) for meter_stamp in (0, 1, -1)] + [
                    (1, -(2**63)), (2**63 - 1, 2**63 - 1), (123, old_ns - 1), (7, 0)]
                # (-5, x): a negative responder stamp; the others echo stamps never sent.
                for tc1, ts1 in garbage:
                    inject.sendto(as_vehicle.timesync_encode(tc1, ts1).pack(as_vehicle), session_addr)
                replays = list(replies_in[:5])
                for packet in replays:                   # genuine replies, a second time
                    inject.sendto(packet, session_addr)
                corrupt = bytearray(replays[0])
                corrupt[-3] ^= 0xFF                      # payload byte: CRC no longer matches
                inject.sendto(bytes(corrupt), session_addr)
                inject.sendto(replays[0][:12], session_addr)   # truncated
                run_for(2.0, until=lambda: len(foreign_seen) >= len(foreign_stamps)
                        and meter.samples >= 40)
            unregister()
    finally:
        other.close()
        inject.close()
    rtts = meter.round_trips_s()
    print(f"foreign/malformed: {meter.replies_ignored} ignored, {meter.replies_counted} counted "
          f"of {meter.requests_sent}, max RTT {max(rtts) * 1e3:.2f} ms")
    assert len(foreign_seen) >= len(foreign_stamps) - 2   # the other station's replies reached us
    assert meter.replies_ignored >= len(foreign_seen) + len(garbage) + len(replays)
    assert session.bad_packets >= 2                   # corrupt and truncated: never decoded
    assert meter.replies_counted <= meter.requests_sent
    # A foreign or replayed reply counted would read as a round trip of seconds (old_ns: 3 s);
    # a loaded machine's own replies reach tens of ms.
    assert meter.samples >= 20 and max(rtts) < 1.0

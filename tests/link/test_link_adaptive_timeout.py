"""The mission protocol's per-item wait adapts to the measured round trip, within the
devguide's defaults, and an upload through a lossy link is still verified whole; the
verification reports progress of its own."""

from __future__ import annotations

import io
import time

import pytest
from link_mission_samples import survey
from link_scripted_vehicle import PX4, ScriptedVehicle
from lossy_relay import Impairment, LossyRelay

from mavplan.cli.progress import transfer_progress
from mavplan.link.mission_client import MissionClient
from mavplan.link.mission_wire import WireItem, decode_item
from mavplan.link.retransmit import RetransmitTimer
from mavplan.link.session import Session


# ------------------------------------------------------------------ the timer itself
def test_the_wait_is_the_default_until_a_round_trip_is_measured() -> None:
    timer = RetransmitTimer(0.25)
    assert timer.timeout_s == 0.25
    assert timer.wait_s(0, 5, 1.5) == 1.5
    timer.observe(None)
    timer.observe(float("nan"))
    assert timer.samples == 0 and timer.timeout_s == 0.25


def test_the_wait_follows_the_round_trip_between_the_floor_and_the_default() -> None:
    timer = RetransmitTimer(0.25, floor_s=0.05)
    for _ in range(50):
        timer.observe(0.030)
    # steady 30 ms: srtt 30 ms, deviation decays towards 0, so srtt + 10 ms granularity
    assert timer.srtt_s == pytest.approx(0.030)
    assert timer.timeout_s == pytest.approx(0.050, abs=2e-3)
    for _ in range(50):
        timer.observe(0.120)
    assert 0.120 < timer.timeout_s <= 0.25
    for _ in range(50):
        timer.observe(0.900)             # a link slower than the devguide assumes
    assert timer.timeout_s == 0.25       # never above the default
    assert timer.wait_s(0, 5, 1.5) == pytest.approx(0.9 + 0.01, abs=0.05)


def test_each_timeout_doubles_the_wait_and_the_last_wait_is_the_full_default() -> None:
    timer = RetransmitTimer(0.25, floor_s=0.02)
    for _ in range(50):
        timer.observe(0.010)
    first = timer.wait_s(0, 5)
    assert [timer.wait_s(k, 5) for k in range(6)] == pytest.approx(
        [first, 2 * first, 4 * first, 8 * first, 0.25, 0.25])
    assert timer.wait_s(5, 5, 1.5) == 1.5


# ------------------------------------------------------------------ over a lossy link
LOSSY = Impairment(loss=0.3, duplicate=0.1, reorder=0.1, latency_s=0.01, jitter_s=0.004)


def test_upload_through_30_percent_loss_uses_the_measured_round_trip_and_verifies() -> None:
    items = survey(24)
    with ScriptedVehicle(PX4) as vehicle, \
            LossyRelay(("127.0.0.1", vehicle.port), up=LOSSY, down=LOSSY, seed=11) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        session.wait_vehicle(timeout_s=5.0)
        client = MissionClient(session)
        result = client.upload(items)
        stored = [WireItem.of(decode_item(m)) for m in vehicle.missions[0]]
        dropped = relay.stats["up"].dropped + relay.stats["down"].dropped
    timer = result.timer
    assert result.verified and stored == [WireItem.of(item) for item in items]
    assert dropped > 12 and timer is not None and timer.timeouts > 6
    # 10 ms each way plus jitter: a round trip of at least 20 ms (more on a loaded machine),
    # measured from the exchanges, and waits shorter than the devguide's 0.25 s default
    assert timer.samples >= 8   # exchanges sent once (Karn): most of the 24 items
    assert timer.round_trip_s is not None and 0.020 <= timer.round_trip_s < 0.25
    assert timer.round_trip_s < timer.timeout_s < 0.25 and timer.timeout_s >= 0.05


def test_fixed_timeouts_when_not_adaptive() -> None:
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=5.0)
        result = MissionClient(session, adaptive=False).upload(survey(5))
    assert result.verified and result.timer is None


# ------------------------------------------------------------------ progress
def test_the_verification_reports_its_own_progress() -> None:
    items = survey(12)
    stream = io.StringIO()
    seen: list[tuple[str, int, int]] = []
    show = transfer_progress("survey.plan", stream)

    def both(stage: str, done: int, total: int) -> None:
        seen.append((stage, done, total))
        show(stage, done, total)
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=5.0)
        MissionClient(session).upload(items, progress=both)
    verify = [done for stage, done, total in seen if stage == "verify" and total == 12]
    assert verify == list(range(1, 13))             # every item read back is reported
    assert seen.index(("verify", 1, 12)) > seen.index(("upload", 12, 12))
    lines = stream.getvalue().splitlines()
    assert [line.split(",")[0] for line in lines] == [
        "survey.plan upload: 12/12 items (100 %)", "survey.plan verify: 12/12 items (100 %)"]

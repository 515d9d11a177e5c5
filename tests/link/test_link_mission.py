"""Mission protocol client against a scripted vehicle, directly and through a lossy relay."""

from __future__ import annotations

import math

import pytest
from lossy_relay import Impairment, LossyRelay
from link_mission_samples import fence, rally, survey
from link_scripted_vehicle import ARDUPILOT, PX4, ScriptedVehicle

from mavplan.errors import LinkError
from mavplan.link.mission_client import MissionClient
from mavplan.link.mission_wire import WireItem, decode_item
from mavplan.link.session import Session
from mavplan.mission.model import GeodeticPoint


def stored(vehicle: ScriptedVehicle, mission_type: int = 0) -> list[WireItem]:
    return [WireItem.of(decode_item(m)) for m in vehicle.missions[mission_type]]


def test_px4_round_trip_of_mission_fence_and_rally_with_progress() -> None:
    items = survey(12)
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        client = MissionClient(session)
        seen: list[tuple[str, int, int]] = []
        result = client.upload(items, progress=lambda *p: seen.append(p))
        assert (result.item_count, result.verified) == (12, True)
        assert stored(vehicle) == [WireItem.of(item) for item in items]
        assert vehicle.missions[0][1].x == round(items[1].x * 1e7)
        assert math.isnan(vehicle.missions[0][1].param4)
        uploaded = [p for p in seen if p[0] == "upload"]
        assert uploaded[0] == ("upload", 0, 12) and uploaded[-1] == ("upload", 12, 12)
        assert seen[-1] == ("verify", 12, 12)      # then the read-back reports its own
        client.upload(fence(), mission_type=1)
        client.upload(rally(), mission_type=2)
        assert [WireItem.of(i) for i in client.download(mission_type=1).items] == \
            [WireItem.of(i) for i in fence()]
        assert len(stored(vehicle, 2)) == 1 and len(stored(vehicle, 0)) == 12
        down = client.download()
        assert down.home is None and [WireItem.of(i) for i in down.items] == \
            [WireItem.of(i) for i in items]
        client.clear(mission_type=0)
        assert vehicle.missions[0] == [] and len(vehicle.missions[1]) == 4


def test_ardupilot_gets_home_as_item_0_and_download_strips_it() -> None:
    items = survey(6)
    home = GeodeticPoint(47.3977, 8.5456, 488.0)
    with ScriptedVehicle(ARDUPILOT, home=(47.3978, 8.5457, 490.0)) as vehicle, \
            Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        client = MissionClient(session)
        assert client.upload(items, home=home).item_count == 7
        first = vehicle.missions[0][0]
        assert (first.seq, first.frame, first.command, first.x) == (0, 0, 16, 473977000)
        assert stored(vehicle)[1:] == [WireItem.of(item) for item in items]
        down = client.download()
        assert down.home is not None and down.home.x == pytest.approx(47.3978)
        assert [WireItem.of(i) for i in down.items] == [WireItem.of(i) for i in items]


def test_legacy_mission_request_is_answered_with_item_int() -> None:
    with ScriptedVehicle(PX4, legacy_requests=True) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        MissionClient(session).upload(survey(5))
        assert len(vehicle.missions[0]) == 5
        assert "MISSION_ITEM_INT" in vehicle.received_types


def test_fifty_items_through_thirty_percent_loss_duplicates_and_reordering() -> None:
    items = survey(50)
    lossy = Impairment(loss=0.3, duplicate=0.1, reorder=0.1, latency_s=0.002, jitter_s=0.004)
    # Loopback round trips take milliseconds, so 0.1 s item timeouts (vehicle and client)
    # keep the test short without changing the protocol's behaviour.
    with ScriptedVehicle(PX4, rerequest_s=0.1) as vehicle, \
            LossyRelay(("127.0.0.1", vehicle.port), up=lossy, down=lossy, seed=5) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        session.wait_vehicle(timeout_s=5.0)
        result = MissionClient(session, item_timeout_s=0.1, timeout_s=0.5).upload(items)
        assert result.verified
        assert stored(vehicle) == [WireItem.of(item) for item in items]
        assert relay.stats["up"].dropped > 10 and relay.stats["down"].dropped > 10
        assert relay.stats["up"].duplicated > 0 and relay.stats["down"].reordered > 0


def test_bursty_loss_upload_completes() -> None:
    items = survey(20)
    bursty = Impairment(loss=0.05, burst_enter=0.05, burst_exit=0.3, burst_loss=0.9)
    with ScriptedVehicle(PX4, rerequest_s=0.1) as vehicle, \
            LossyRelay(("127.0.0.1", vehicle.port), up=bursty, down=bursty, seed=2) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        session.wait_vehicle(timeout_s=5.0)
        # the devguide's per-item timeout: 0.1 s was too short on a loaded machine
        MissionClient(session, item_timeout_s=0.25, timeout_s=1.0).upload(items)
        assert stored(vehicle) == [WireItem.of(item) for item in items]


def test_cut_longer_than_the_retry_budget_fails_naming_the_stage() -> None:
    items = survey(30)
    with ScriptedVehicle(PX4) as vehicle, \
            LossyRelay(("127.0.0.1", vehicle.port), seed=1) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        session.wait_vehicle(timeout_s=5.0)
        previous = survey(4)
        MissionClient(session).upload(previous)

        def cut_at_item_10(stage: str, done: int, total: int) -> None:
            if done == 10:
                relay.cut(5.0)
        with pytest.raises(LinkError, match=r"mission upload failed: no request for item "
                                            r"1\d of 30 after 5 retries"):
            MissionClient(session).upload(items, progress=cut_at_item_10)
        assert stored(vehicle) == [WireItem.of(item) for item in previous]


def test_vehicle_that_never_answers_times_out_with_stage() -> None:
    with ScriptedVehicle(PX4) as vehicle, \
            LossyRelay(("127.0.0.1", vehicle.port), seed=1) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        session.wait_vehicle(timeout_s=5.0)
        relay.cut(30.0)
        client = MissionClient(session, timeout_s=0.2, retries=2)
        with pytest.raises(LinkError, match="no MISSION_REQUEST for item 0 after MISSION_COUNT "
                                            "after 2 retries"):
            client.upload(survey(4))
        with pytest.raises(LinkError, match="download: no MISSION_COUNT"):
            client.download()


def test_vehicle_rejection_names_the_result_and_item() -> None:
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        original = vehicle._on_mission_item_int

        def reject_item_2(message) -> None:
            if message.seq == 2:
                vehicle._mission_ack(5, 0)    # MAV_MISSION_INVALID
                vehicle.upload = None
                return
            original(message)
        vehicle._on_mission_item_int = reject_item_2
        with pytest.raises(LinkError, match=r"mission upload rejected by the vehicle "
                                            r"\(MAV_MISSION_INVALID\) after item 2 of 5"):
            MissionClient(session).upload(survey(5))
        assert vehicle.missions[0] == []

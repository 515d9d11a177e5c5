"""A mission upload whose read-back fails says the vehicle accepted it but it is unverified."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "link"))
from link_mission_samples import survey  # noqa: E402
from link_scripted_vehicle import PX4, ScriptedVehicle  # noqa: E402
from lossy_relay import LossyRelay  # noqa: E402

from mavplan.errors import LinkError  # noqa: E402
from mavplan.link.mission_client import MissionClient  # noqa: E402
from mavplan.link.mission_wire import WireItem, decode_item  # noqa: E402
from mavplan.link.session import Session  # noqa: E402


def test_link_cut_after_the_final_ack_fails_verification_naming_both_stages() -> None:
    items = survey(20)
    with ScriptedVehicle(PX4) as vehicle, \
            LossyRelay(("127.0.0.1", vehicle.port), seed=1) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        session.wait_vehicle(timeout_s=5.0)

        def cut_when_accepted(stage: str, done: int, total: int) -> None:
            if stage == "upload" and done == total:
                relay.cut(30.0)
        client = MissionClient(session, timeout_s=0.1, item_timeout_s=0.05, retries=2)
        with pytest.raises(LinkError) as raised:
            client.upload(items, progress=cut_when_accepted)
        stored = [WireItem.of(decode_item(m)) for m in vehicle.missions[0]]
    message = str(raised.value)
    print("\n" + message)
    assert message.startswith("mission upload accepted by the vehicle but not verified: "
                              "mission download: no MISSION_COUNT after MISSION_REQUEST_LIST "
                              "after 2 retries")
    assert stored == [WireItem.of(item) for item in items]   # it is there, whole

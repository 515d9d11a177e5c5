"""Protocol loops against hostile scripted vehicles that keep every wait short: the total
work of each transaction is bounded (packets sent, messages handled, wall time), so each
ends with one LinkError naming the stage instead of running for ever."""

from __future__ import annotations

import time
from typing import Any

import pytest
from link_mission_samples import survey
from link_scripted_vehicle import PX4, ScriptedVehicle

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.budget import BudgetSpent, WorkBudget
from mavplan.link.commands import CommandSender
from mavplan.link.mission_client import MissionClient, transfer_budget
from mavplan.link.session import Session

ITEMS = 6


class AsksForItemZeroForever(ScriptedVehicle):
    """Answers MISSION_COUNT and every item with a request for item 0."""

    def __init__(self) -> None:
        super().__init__(PX4)
        self.items_received = 0

    def _on_mission_count(self, message: Any) -> None:
        self._request(0, message.mission_type)

    def _on_mission_item_int(self, message: Any) -> None:
        self.items_received += 1
        self._request(0, message.mission_type)


class FloodsStaleAcks(ScriptedVehicle):
    """After MISSION_COUNT, sends MISSION_ACK(ACCEPTED) every loop and never asks for an item."""

    def __init__(self) -> None:
        super().__init__(PX4)
        self.flooding: int | None = None
        self.acks_sent = 0

    def _on_mission_count(self, message: Any) -> None:
        self.flooding = message.mission_type

    def _upload_tick(self, now: float) -> None:
        if self.flooding is not None:
            self._mission_ack(mavlink.MAV_MISSION_ACCEPTED, self.flooding)
            self.acks_sent += 1


class SendsTheWrongItemForever(ScriptedVehicle):
    """Claims a mission of ITEMS items; once asked for one, sends item 0 every loop."""

    def __init__(self) -> None:
        super().__init__(PX4)
        self.missions[0] = [self.conn.mav.mission_item_int_encode(
            255, 190, 0, 6, 16, 0, 1, 0, 0, 0, 0, 473977420, 85455940, 10.0, 0)] * ITEMS
        self.asked = False
        self.wrong_items_sent = 0

    def _on_mission_request_int(self, message: Any) -> None:
        self.asked = True

    def _upload_tick(self, now: float) -> None:
        if self.asked:
            self._send(self._stored_item(0, 0))
            self.wrong_items_sent += 1


class InProgressForever(ScriptedVehicle):
    """Acknowledges a command with IN_PROGRESS every loop, never a final result."""

    def __init__(self) -> None:
        super().__init__(PX4)
        self.command: Any = None
        self.progress_sent = 0

    def _on_command_long(self, message: Any) -> None:
        self.command = message

    def _upload_tick(self, now: float) -> None:
        if self.command is not None:
            self._ack(self.command, mavlink.MAV_RESULT_IN_PROGRESS, 50)
            self.progress_sent += 1


def _eventually(condition: Any, timeout_s: float = 2.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "condition not met in time"
        time.sleep(0.01)


def _budget(count: int, client: MissionClient) -> WorkBudget:
    return transfer_budget("x", count, timeout_s=client.timeout_s,
                           item_timeout_s=client.item_timeout_s, retries=client.retries)


def test_upload_to_a_vehicle_asking_for_item_zero_forever_ends() -> None:
    with AsksForItemZeroForever() as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        client = MissionClient(session)
        with pytest.raises(LinkError, match="mission upload: gave up after"):
            client.upload(survey(ITEMS), verify=False)
        bound = _budget(ITEMS, client).max_sends
        _eventually(lambda: "MISSION_ACK" in vehicle.received_types)   # cancelled
        assert 0 < vehicle.items_received <= bound            # 3·(count+1) + one stage's retries


def test_upload_to_a_vehicle_flooding_stale_acks_ends() -> None:
    with FloodsStaleAcks() as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        client = MissionClient(session)
        with pytest.raises(LinkError, match="gave up after .* messages from the vehicle"):
            client.upload(survey(ITEMS), verify=False)
        assert vehicle.acks_sent >= _budget(ITEMS, client).max_messages


def test_download_from_a_vehicle_sending_the_wrong_item_forever_ends() -> None:
    with SendsTheWrongItemForever() as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        client = MissionClient(session)
        with pytest.raises(LinkError, match="mission download: gave up after .* messages"):
            client.download()
        assert vehicle.wrong_items_sent >= _budget(ITEMS, client).max_messages
        _eventually(lambda: "MISSION_ACK" in vehicle.received_types)   # cancelled


def test_a_command_in_progress_forever_ends_at_its_total_bound() -> None:
    with InProgressForever() as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        sender = CommandSender(session, timeout_s=0.2, retries=1, max_in_progress_s=0.5)
        with pytest.raises(BudgetSpent, match="MAV_CMD_COMPONENT_ARM_DISARM: gave up after"):
            sender.long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,))
        assert vehicle.progress_sent > 5
        assert len(vehicle.commands_received) == 0   # the override records nothing: no resend


def test_work_budget_counts_sends_messages_and_time() -> None:
    now = [0.0]
    budget = WorkBudget("probe", max_sends=2, max_messages=3, deadline_s=10.0,
                        clock=lambda: now[0])
    budget.send(2)
    with pytest.raises(BudgetSpent, match="2 packets sent"):
        budget.send()
    budget = WorkBudget("probe", max_sends=9, max_messages=1, deadline_s=10.0,
                        clock=lambda: now[0])
    budget.message()
    with pytest.raises(BudgetSpent, match="1 messages"):
        budget.message()
    budget = WorkBudget("probe", max_sends=9, max_messages=9, deadline_s=10.0,
                        clock=lambda: now[0])
    assert budget.wait_s(3.0) == 3.0
    now[0] = 8.5
    assert budget.wait_s(3.0) == pytest.approx(1.5)
    now[0] = 10.0
    with pytest.raises(BudgetSpent, match="10.0 s"):
        budget.wait_s(3.0)

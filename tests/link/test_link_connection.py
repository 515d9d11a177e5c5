"""Connection + Vehicle on one endpoint with two simulated vehicles (`sitl --vehicles 2`):
a Vehicle per system id, each with its own messages, autopilot, parameters and commands;
a Session on the same endpoint keeps to its one vehicle."""

from __future__ import annotations

import pytest

from mavplan.demo import start_sitl
from mavplan.errors import LinkError
from mavplan.link.connection import Connection
from mavplan.link.session import Session


def test_each_vehicle_gets_only_its_own_messages_and_its_own_state() -> None:
    with start_sitl(speed=5.0, vehicles=2) as sitl, Connection(sitl.url) as connection:
        fleet = connection.wait_vehicles({1, 2}, timeout_s=5.0)
        assert sorted(fleet) == [1, 2] and sorted(connection.vehicles) == [1, 2]
        one, two = fleet[1], fleet[2]
        with two.subscribe("HEARTBEAT", "ATTITUDE") as messages:
            sources = {messages.get(2.0).get_srcSystem() for _ in range(10)}
        assert sources == {2}
        assert one.heartbeat.get_srcSystem() == 1 and two.heartbeat.get_srcSystem() == 2
        assert one.autopilot is one.autopilot and one.autopilot is not two.autopilot
        assert one.autopilot.vehicle is one and one.commands.vehicle is one
        # Parameters are the vehicle's own: set on 2, 1 keeps its value.
        before = one.get_param("MIS_TAKEOFF_ALT")
        two.set_param("MIS_TAKEOFF_ALT", before + 3.0)
        assert two.get_param("MIS_TAKEOFF_ALT") == pytest.approx(before + 3.0)
        assert one.get_param("MIS_TAKEOFF_ALT") == pytest.approx(before)
        # A command goes to its vehicle only.
        one.autopilot.arm(force=True)
        assert one.autopilot.is_armed()
        two.wait_message("HEARTBEAT", timeout_s=2.0)
        assert not two.autopilot.is_armed()
        with pytest.raises(LinkError, match="no vehicle heartbeat from system 9 on"):
            connection.wait_vehicles({1, 9}, timeout_s=0.3)


def test_a_session_on_a_shared_endpoint_keeps_to_one_vehicle() -> None:
    with start_sitl(speed=5.0, vehicles=2) as sitl, \
            Session(sitl.url, target_system=2) as session:
        vehicle = session.wait_vehicle(timeout_s=5.0)
        assert vehicle.system_id == 2 and list(session.vehicles) == [2]
        assert session.wait_message("HEARTBEAT", timeout_s=2.0).get_srcSystem() == 2
        assert session.as_vehicle() is vehicle and session.autopilot is vehicle.autopilot

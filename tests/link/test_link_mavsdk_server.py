"""mavplan's link against MAVSDK 4.1.0 acting as the autopilot (MissionRawServer,
ActionServer, TelemetryServer): a real MAVLink implementation written by others."""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
from link_mission_samples import survey

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action_server import ActionServer, AllowableFlightModes  # noqa: E402
from mavsdk.plugins.mission_raw_server import MissionRawServer  # noqa: E402
from mavsdk.plugins.telemetry_server import TelemetryServer  # noqa: E402

from mavplan.link.autopilot import FlightMode  # noqa: E402
from mavplan.link.mission_client import MissionClient  # noqa: E402
from mavplan.link.mission_wire import to_wire_xy  # noqa: E402
from mavplan.link.session import Session  # noqa: E402


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class MavsdkAutopilot:
    def __init__(self, mavsdk_instance: Any, port: int) -> None:
        self.port = port
        component = mavsdk_instance.server_component()
        self.missions = MissionRawServer(component)
        self.action = ActionServer(component)
        self.telemetry = TelemetryServer(component)
        self.incoming: list[Any] = []
        self.cleared: list[Any] = []
        self.mission_arrived = threading.Event()
        self.missions.subscribe_incoming_mission(self._on_mission)
        self.cleared_event = threading.Event()
        self.missions.subscribe_clear_all(self._on_clear)
        self.action.set_allowable_flight_modes(AllowableFlightModes(*[True] * 7))
        self.action.set_armable(True, True)

    def _on_clear(self, *args: Any) -> None:
        self.cleared.append(args)
        self.cleared_event.set()

    def _on_mission(self, result: Any, plan: Any, *_: Any) -> None:
        self.incoming.append(plan)
        self.mission_arrived.set()


@pytest.fixture
def autopilot() -> Iterator[MavsdkAutopilot]:
    port = _free_udp_port()
    instance = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    try:
        instance.add_any_connection(f"udpin://127.0.0.1:{port}")
        yield MavsdkAutopilot(instance, port)
    finally:
        instance.destroy()


def test_mavsdk_server_receives_exactly_the_items_sent(autopilot: MavsdkAutopilot) -> None:
    items = survey(9)
    with Session(f"udpout://127.0.0.1:{autopilot.port}") as session:
        vehicle = session.wait_vehicle(timeout_s=5.0)
        assert (vehicle.system_id, vehicle.component_id) == (1, 1)
        client = MissionClient(session)
        assert client.upload(items, verify=True).verified   # MAVSDK also serves downloads
        assert autopilot.mission_arrived.wait(3.0)
        received = autopilot.incoming[-1].mission_items
        assert len(received) == len(items)
        for sent, got in zip(items, received):
            x, y = to_wire_xy(sent)
            assert (got.seq, got.frame, got.command, got.current, got.autocontinue) == \
                (sent.seq, sent.frame, sent.command, sent.current, sent.autocontinue)
            assert (got.x, got.y, got.mission_type) == (x, y, 0)
            assert got.z == pytest.approx(sent.z, abs=1e-5)
            for name in ("param1", "param2", "param3", "param4"):
                want, have = getattr(sent, name), getattr(got, name)
                assert (math.isnan(want) and math.isnan(have)) or have == pytest.approx(want)
        down = client.download()
        assert [i.command for i in down.items] == [i.command for i in items]
        client.clear()
        assert autopilot.cleared_event.wait(3.0)   # MAVSDK reports it after the ACK


def test_mavsdk_server_acks_arm_and_mode_change(autopilot: MavsdkAutopilot) -> None:
    sent_heartbeats: list[float] = []

    def record(packet: bytes, direction: str) -> None:
        if direction == "out" and packet[7:10] == b"\0\0\0":   # MAVLink 2 msgid 0
            sent_heartbeats.append(time.monotonic())
    with Session(f"udpout://127.0.0.1:{autopilot.port}", raw_hook=record) as session:
        session.wait_vehicle(timeout_s=5.0)
        pilot = session.autopilot
        assert pilot.name == "PX4"     # MAV_AUTOPILOT_GENERIC gets PX4 behaviour, as in MAVSDK
        pilot.arm()
        assert pilot.is_armed()
        pilot.set_mode(FlightMode.MISSION)
        assert pilot.current_mode() == FlightMode.MISSION
        pilot.return_to_launch()
        assert pilot.mode_name(session.heartbeat.base_mode,
                               session.heartbeat.custom_mode) == "AUTO.RTL"
    intervals = [b - a for a, b in zip(sent_heartbeats, sent_heartbeats[1:])]
    assert intervals and all(0.8 < dt < 1.2 for dt in intervals)   # 1 Hz GCS heartbeat

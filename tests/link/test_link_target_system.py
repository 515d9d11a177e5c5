"""`upload`, `download` and `clear --target-system N` address vehicle N on a link that two
vehicles share (system ids 1 and 2 behind one UDP hub), and leave the other one alone."""

from __future__ import annotations

import select
import socket
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from link_mission_samples import survey
from link_scripted_vehicle import PX4, ScriptedVehicle

from mavplan.cli.main import main
from mavplan.link.mission_wire import WireItem, decode_item, encode_item
from mavplan.mission import load_mission, write_wpl
from mavplan.mission.model import GeodeticPoint


class UdpHub:
    """Every datagram from the ground station goes to every vehicle; every vehicle's goes
    to the ground station (a shared radio link on loopback)."""

    def __init__(self, vehicle_ports: list[int]) -> None:
        self.vehicles = [("127.0.0.1", port) for port in vehicle_ports]
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.url = f"udpout://127.0.0.1:{self.front.getsockname()[1]}"
        self._gcs: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="udp-hub")

    def __enter__(self) -> "UdpHub":
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.front.close()
        self.back.close()

    def _run(self) -> None:
        while not self._stop.is_set():
            readable, _, _ = select.select([self.front, self.back], [], [], 0.02)
            for sock in readable:
                data, addr = sock.recvfrom(65535)
                if sock is self.front:
                    self._gcs = addr
                    for vehicle in self.vehicles:
                        self.back.sendto(data, vehicle)
                elif self._gcs is not None:
                    self.front.sendto(data, self._gcs)


@pytest.fixture
def two_vehicles() -> Iterator[tuple[ScriptedVehicle, ScriptedVehicle, UdpHub]]:
    with ScriptedVehicle(PX4, system_id=1, only_own_target=True) as first, \
            ScriptedVehicle(PX4, system_id=2, only_own_target=True) as second, \
            UdpHub([first.port, second.port]) as hub:
        yield first, second, hub


def _stored(vehicle: ScriptedVehicle) -> list[WireItem]:
    return [WireItem.of(decode_item(m)) for m in vehicle.missions[0]]


def test_target_system_2_is_the_vehicle_uploaded_to_downloaded_from_and_cleared(
        two_vehicles: tuple[ScriptedVehicle, ScriptedVehicle, UdpHub], tmp_path: Path) -> None:
    first, second, hub = two_vehicles
    old = survey(6)
    first.missions[0] = [encode_item(first.conn.mav, item, 255, 190) for item in old]
    new = survey(9)
    source = tmp_path / "survey.waypoints"
    write_wpl(source, GeodeticPoint(47.397742, 8.545594, 488.0), new)
    link = ["--connect", hub.url, "--target-system", "2", "--timeout", "5", "-q"]

    assert main(["upload", str(source), *link]) == 0
    assert _stored(second) == [WireItem.of(item) for item in load_mission(source).items]
    assert _stored(first) == [WireItem.of(item) for item in old]     # untouched

    back = tmp_path / "back.waypoints"
    assert main(["download", str(back), *link]) == 0
    assert len(load_mission(back).items) == len(new)                  # vehicle 2's, not 1's

    assert main(["clear", *link]) == 0
    assert second.missions[0] == []
    assert _stored(first) == [WireItem.of(item) for item in old]     # still untouched

"""MAVSDK (the native C++ library) connects to the ArduPilot Copter personality, reads its
telemetry and flight modes as ArduPilot's, and takes off with Action (GUIDED, arm, take-off)."""

from __future__ import annotations

import pytest
from sitl_ap_helpers import running_sitl, wait_until

pytestmark = pytest.mark.peers


def test_mavsdk_reads_telemetry_and_takes_off() -> None:
    mavsdk = pytest.importorskip("mavsdk")
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.telemetry import FlightMode, Telemetry
    with running_sitl(autopilot="ardupilot", speed=5.0) as sitl:
        config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
        with mavsdk.Mavsdk(config) as m:
            m.add_any_connection(f"udpout://127.0.0.1:{sitl.ports[0]}")
            system = m.first_autopilot(5.0)
            assert system is not None
            tel, act = Telemetry(system), Action(system)
            wait_until(lambda: tel.health().is_global_position_ok, 5)
            assert tel.flight_mode() == FlightMode.STABILIZED           # Copter STABILIZE (0)
            act.set_takeoff_altitude(4.0)
            act.arm()
            wait_until(tel.armed, 3)
            act.takeoff()
            wait_until(lambda: tel.position().relative_altitude_m > 3.8, 15)
            assert sitl.autopilot.custom_mode == 4
            assert tel.flight_mode() == FlightMode.OFFBOARD             # MAVSDK's name for GUIDED

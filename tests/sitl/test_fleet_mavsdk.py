"""MAVSDK (the native C++ library) on `sitl --vehicles 3`: one connection, three systems, and
an action on one of them reaches that vehicle only."""

from __future__ import annotations

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.telemetry import Telemetry

from sitl.vehicle.geo import Home
from sitl_ap_helpers import running_sitl, wait_until

pytestmark = pytest.mark.peers
HOME = Home(47.397742, 8.545594, 488.0)


def test_mavsdk_sees_three_systems_and_arms_only_the_second() -> None:
    with running_sitl(vehicles=3, speed=5.0, home=HOME) as sitl:
        with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as m:
            m.add_any_connection(f"udpout://127.0.0.1:{sitl.ports[0]}")
            wait_until(lambda: m.system_count() == 3, 5)
            systems = {system.get_system_id(): system for system in m.get_systems()}
            assert sorted(systems) == [1, 2, 3]
            wait_until(lambda: all(s.has_autopilot() for s in systems.values()), 5)
            telemetry = {sysid: Telemetry(system) for sysid, system in systems.items()}
            wait_until(lambda: all(t.health_all_ok() for t in telemetry.values()), 5)
            east_m = [HOME.to_ned(t.home().latitude_deg, t.home().longitude_deg, HOME.alt_m)[1]
                      for _, t in sorted(telemetry.items())]
            assert east_m == pytest.approx([0.0, 5.0, 10.0], abs=0.05)

            Action(systems[2]).arm()
            wait_until(telemetry[2].armed, 2)
            assert not telemetry[1].armed() and not telemetry[3].armed()
            with sitl.lock:
                assert [ap.armed for ap in sitl.autopilots] == [False, True, False]

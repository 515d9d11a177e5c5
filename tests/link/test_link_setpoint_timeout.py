"""How long the vehicle follows a stream that stopped, as `mavplan fly` reads it before
take-off: PX4's COM_OF_LOSS_T, ArduPilot's GUID_TIMEOUT, the PX4 default otherwise."""

from __future__ import annotations

import pytest
from link_scripted_vehicle import ARDUPILOT, PX4, ScriptedVehicle

from mavplan.link.preflight import DEFAULT_SETPOINT_TIMEOUT_S, setpoint_timeout_s
from mavplan.link.session import Session


@pytest.mark.parametrize("flavour, name, value", [(PX4, "COM_OF_LOSS_T", 0.5),
                                                  (ARDUPILOT, "GUID_TIMEOUT", 3.0)])
def test_the_vehicles_own_parameter_is_read(flavour: int, name: str, value: float) -> None:
    with ScriptedVehicle(flavour) as vehicle, Session(vehicle.url) as session:
        vehicle.params[name] = value
        session.wait_vehicle(3.0)
        assert setpoint_timeout_s(session, session.autopilot) == (value, name)


def test_a_vehicle_without_the_parameter_or_with_zero_gets_the_px4_default() -> None:
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(3.0)
        assert setpoint_timeout_s(session, session.autopilot) == (
            DEFAULT_SETPOINT_TIMEOUT_S, "COM_OF_LOSS_T unreadable: PX4's default assumed")
        vehicle.params["COM_OF_LOSS_T"] = 0.0     # PX4 allows 0; never stream with no margin
        assert setpoint_timeout_s(session, session.autopilot) == (
            1.0, "COM_OF_LOSS_T is 0: PX4's default assumed")

"""CommandSender and the per-autopilot modules against a scripted vehicle."""

from __future__ import annotations

import math

import pytest
from link_scripted_vehicle import ARDUPILOT, PX4, ScriptedVehicle

from mavplan.errors import LinkError
from mavplan.link import ardupilot, px4
from mavplan.link._mavlink import mavlink
from mavplan.link.autopilot import FlightMode
from mavplan.link.commands import CommandError, CommandSender
from mavplan.link.session import Session

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
ACCEPTED, IN_PROGRESS, DENIED = (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_IN_PROGRESS,
                                 mavlink.MAV_RESULT_DENIED)


def test_dropped_ack_is_retried_with_incrementing_confirmation() -> None:
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        vehicle.command_script[ARM] = ["drop", "drop"]
        ack = CommandSender(session, timeout_s=0.3).long(ARM, (1,))
        assert ack.sends == 3
        sent = [m for m in vehicle.commands_received if m.command == ARM]
        assert [m.confirmation for m in sent] == [0, 1, 2]


def test_no_ack_at_all_fails_after_the_retry_budget() -> None:
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        vehicle.command_script[ARM] = ["drop"] * 10
        with pytest.raises(LinkError, match=r"MAV_CMD_COMPONENT_ARM_DISARM: no COMMAND_ACK "
                                            r"from 1/1 after 3 sends, 0.2 s each"):
            CommandSender(session, timeout_s=0.2, retries=2).long(ARM, (1,))


def test_in_progress_then_accepted_reports_progress_without_resending() -> None:
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        vehicle.command_script[ARM] = [[(IN_PROGRESS, 10), (IN_PROGRESS, 60), (ACCEPTED, 100)]]
        seen: list[int] = []
        ack = CommandSender(session, timeout_s=0.3).long(ARM, (1,), progress=seen.append)
        assert (ack.result, ack.sends, seen) == (ACCEPTED, 1, [10, 60])


def test_denied_and_unsupported_are_clear_errors() -> None:
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        vehicle.command_script[ARM] = [[(DENIED, 0)]]
        with pytest.raises(CommandError, match="MAV_CMD_COMPONENT_ARM_DISARM: denied") as caught:
            CommandSender(session).long(ARM, (1,))
        assert caught.value.result == DENIED
        vehicle.command_script[ARM] = [[(mavlink.MAV_RESULT_UNSUPPORTED, 0)]]
        with pytest.raises(CommandError, match="unsupported by the vehicle"):
            CommandSender(session).long(ARM, (1,))


def test_px4_mode_tables_match_the_custom_mode_layout() -> None:
    assert px4.custom_mode(*px4.MODES[FlightMode.MISSION]) == 67371008
    assert px4.custom_mode(*px4.MODES[FlightMode.OFFBOARD]) == 393216
    assert px4.custom_mode(*px4.MODES[FlightMode.HOLD]) == 50593792
    assert ardupilot.MODES[FlightMode.OFFBOARD] == ardupilot.COPTER_MODE_NUMBERS["GUIDED"]


def test_px4_set_mode_arm_and_takeoff_sequence() -> None:
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        session.wait_message("HEARTBEAT", timeout_s=2.0)
        pilot = session.autopilot
        assert pilot.current_mode() == FlightMode.HOLD
        assert pilot.mode_name(1, vehicle.custom_mode) == "AUTO.LOITER"
        pilot.takeoff(7.5)
        assert vehicle.params["MIS_TAKEOFF_ALT"] == pytest.approx(7.5)
        assert pilot.is_armed()
        takeoff = vehicle.commands_received[-1]
        assert takeoff.command == mavlink.MAV_CMD_NAV_TAKEOFF and math.isnan(takeoff.param7)
        pilot.start_offboard()
        assert pilot.current_mode() == FlightMode.OFFBOARD
        set_mode = [m for m in vehicle.commands_received if m.command == 176][-1]
        assert (set_mode.param1, set_mode.param2, set_mode.param3) == (129, 6, 0)
        assert pilot.setpoint_type_mask(position=True, velocity=True, acceleration=True,
                                        yaw=True) == 0x0800
        assert pilot.setpoint_type_mask(position=True, velocity=False, acceleration=False,
                                        yaw=True) == 2552


def test_ardupilot_takeoff_is_guided_arm_takeoff_with_altitude_in_p7() -> None:
    with ScriptedVehicle(ARDUPILOT) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        session.wait_message("HEARTBEAT", timeout_s=2.0)
        pilot = session.autopilot
        assert pilot.current_mode() == FlightMode.STABILIZED
        pilot.takeoff(4.0)
        sequence = [(m.command, m.param1, m.param2, m.param7) for m in vehicle.commands_received]
        assert sequence == [(176, 1, 4, 0), (400, 1, 0, 0), (22, 0, 0, 4.0)]
        assert pilot.mode_name(129, vehicle.custom_mode) == "GUIDED"
        assert pilot.current_mode() == FlightMode.OFFBOARD
        assert pilot.setpoint_type_mask(position=True, velocity=True, acceleration=True,
                                        yaw=False) == 3072
        with pytest.raises(ValueError):
            pilot.setpoint_type_mask(position=True, velocity=False, acceleration=True, yaw=False)
        pilot.land()
        assert vehicle.custom_mode == 9


def test_command_int_is_acked_and_carries_scaled_position() -> None:
    with ScriptedVehicle(PX4) as vehicle, Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        ack = CommandSender(session).int_(mavlink.MAV_CMD_DO_REPOSITION, params=(-1, 1, 0, None),
                                          x=473977420, y=85455940, z=20.0)
        assert ack.result == ACCEPTED
        sent = vehicle.commands_received[-1]
        assert sent.get_type() == "COMMAND_INT" and (sent.x, sent.y, sent.z) == \
            (473977420, 85455940, 20.0)
        assert math.isnan(sent.param4)     # unset → NaN for PX4


def test_px4_takeoff_without_the_parameter_uses_an_absolute_altitude() -> None:
    with ScriptedVehicle(PX4, home=(47.39, 8.54, 488.0)) as vehicle, \
            Session(vehicle.url) as session:
        session.wait_vehicle(timeout_s=3.0)
        vehicle.params_supported = False
        session.wait_message("HOME_POSITION", timeout_s=2.0)
        session.autopilot.commands.timeout_s = 0.3
        session.autopilot.takeoff(5.0)
        takeoff = vehicle.commands_received[-1]
        assert takeoff.command == mavlink.MAV_CMD_NAV_TAKEOFF
        assert takeoff.param7 == pytest.approx(493.0) and math.isnan(takeoff.param1)

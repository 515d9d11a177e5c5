"""The vehicle's own speed, acceleration and tilt limits, as `mavplan fly` reads them before
take-off: PX4's MPC_* in SI units, ArduPilot's WPNAV_* in cm/s and cm/s², ANGLE_MAX in
centidegrees (ATC_ANGLE_MAX in degrees on newer firmware)."""

from __future__ import annotations

import pytest
from link_scripted_vehicle import ARDUPILOT, PX4, ScriptedVehicle

from mavplan.link.preflight import read_follow_limits
from mavplan.link.session import Session

PX4_DEFAULTS = {"MPC_XY_VEL_MAX": 12.0, "MPC_Z_VEL_MAX_UP": 3.0, "MPC_Z_VEL_MAX_DN": 1.5,
                "MPC_ACC_HOR": 3.0, "MPC_TILTMAX_AIR": 45.0}
# ArduCopter defaults (AC_WPNav.cpp / AC_WPNav.h, ArduCopter/config.h).
COPTER_DEFAULTS = {"WPNAV_SPEED": 1000.0, "WPNAV_SPEED_UP": 250.0, "WPNAV_SPEED_DN": 150.0,
                   "WPNAV_ACCEL": 250.0, "ANGLE_MAX": 3000.0}


def read(flavour: int, params: dict[str, float]) -> tuple[dict, dict, list[str]]:
    said: list[str] = []
    with ScriptedVehicle(flavour) as vehicle, Session(vehicle.url) as session:
        vehicle.params.update(params)
        session.wait_vehicle(3.0)
        limits = read_follow_limits(session, session.autopilot, said.append)
    return limits.values, limits.sources, said


def test_px4_limits_are_read_in_si_units() -> None:
    values, sources, said = read(PX4, PX4_DEFAULTS)
    assert values == {"horizontal_speed_m_s": 12.0, "up_speed_m_s": 3.0, "down_speed_m_s": 1.5,
                      "horizontal_acceleration_m_s2": 3.0, "tilt_deg": 45.0}
    assert sources["down_speed_m_s"] == "MPC_Z_VEL_MAX_DN" and said == []


def test_ardupilot_limits_are_converted_from_centimetres_and_centidegrees() -> None:
    values, sources, said = read(ARDUPILOT, COPTER_DEFAULTS)
    assert values == pytest.approx({"horizontal_speed_m_s": 10.0, "up_speed_m_s": 2.5,
                                    "down_speed_m_s": 1.5, "horizontal_acceleration_m_s2": 2.5,
                                    "tilt_deg": 30.0})
    assert sources == {"horizontal_speed_m_s": "WPNAV_SPEED", "up_speed_m_s": "WPNAV_SPEED_UP",
                       "down_speed_m_s": "WPNAV_SPEED_DN",
                       "horizontal_acceleration_m_s2": "WPNAV_ACCEL", "tilt_deg": "ANGLE_MAX"}
    assert said == []


def test_newer_ardupilot_gives_its_lean_limit_in_degrees() -> None:
    params = {k: v for k, v in COPTER_DEFAULTS.items() if k != "ANGLE_MAX"}
    values, sources, said = read(ARDUPILOT, params | {"ATC_ANGLE_MAX": 35.0})
    assert values["tilt_deg"] == 35.0 and sources["tilt_deg"] == "ATC_ANGLE_MAX"
    assert said == []


def test_a_missing_or_unusable_limit_is_said_and_left_out() -> None:
    params = {k: v for k, v in PX4_DEFAULTS.items() if k != "MPC_ACC_HOR"}
    values, _, said = read(PX4, params | {"MPC_Z_VEL_MAX_DN": 0.0})
    assert set(values) == {"horizontal_speed_m_s", "up_speed_m_s", "tilt_deg"}
    assert said == ["warning: the vehicle's MPC_Z_VEL_MAX_DN is 0: that limit is not checked",
                    "warning: no answer for the vehicle's MPC_ACC_HOR: that limit is not checked"]


def test_a_vehicle_that_answers_no_parameter_read_is_not_asked_further() -> None:
    values, _, said = read(PX4, {})
    assert values == {}
    assert len(said) == 1 and "did not answer a read of MPC_XY_VEL_MAX" in said[0]

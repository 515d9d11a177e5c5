"""PX4 behaviours the MAVSDK examples rely on, in-process (no sockets): body-frame setpoints,
stick-flown modes, the orbit task, parameter errors, failure injection, status texts."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from sitl.px4.autopilot import Autopilot
from sitl.vehicle.geo import Home
from sitl.px4.manual import expo_deadzone, sticks_from_manual_control
from sitl.px4.modes import Mode
from sitl.px4.offboard import decode_local_ned
from sitl.px4.orbit import Orbit
from sitl.px4.params import Px4Params
from sitl.server import CONTROL_DT_S
from sitl.core.rotation import quat_from_euler, quat_rotate
from sitl.core.sim import Simulator
from sitl_ap_helpers import PacketRecorder

HOME = Home(47.397742, 8.545594, 488.0)
GCS = (255, 190)
NAN = math.nan


_ENCODER = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)


def _vehicle(**params: float) -> tuple[Autopilot, PacketRecorder]:
    rec = PacketRecorder()
    ap = Autopilot(Simulator(rate_hz=500.0), rec, home=HOME, params=Px4Params(params))
    while not ap.prearm_ok:
        ap.tick(CONTROL_DT_S, 5)
    return ap, rec


def _run(ap: Autopilot, seconds: float, sticks: tuple[int, int, int, int] | None = None) -> None:
    """Fly `seconds` of vehicle time, sending MANUAL_CONTROL every 0.1 s if `sticks` given."""
    end = ap.now_s + seconds
    next_stick = ap.now_s
    while ap.now_s < end - 1e-9:
        if sticks is not None and ap.now_s >= next_stick:
            ap.handle(_ENCODER.manual_control_encode(1, *sticks, 0), GCS)
            next_stick += 0.1
        ap.tick(CONTROL_DT_S, 5)


def _command(ap: Autopilot, command: int, *params: float) -> int:
    p = list(params) + [NAN] * (7 - len(params))
    ap.handle(_ENCODER.command_long_encode(1, 1, command, 0, *p), GCS)
    acks = [m for m in ap.mav.file.of("COMMAND_ACK") if m.command == command]  # type: ignore[attr-defined]
    return acks[-1].result


def _airborne(ap: Autopilot, height_m: float = 5.0) -> None:
    assert _command(ap, 400, 1) == 0
    assert _command(ap, 22, NAN, NAN, NAN, NAN, NAN, NAN, HOME.alt_m + height_m) == 0
    _run(ap, 12.0)
    assert ap.mode is Mode.LOITER and -ap.state.position_ned_m[2] == pytest.approx(height_m, abs=0.15)


def test_body_frame_velocity_turns_with_the_heading_only() -> None:
    pitched = quat_from_euler(math.radians(10.0), math.radians(-25.0), math.radians(90.0))
    target, _ = decode_local_ned(8, 0b110111000111, (0, 0, 0), (5.0, 1.0, -0.5), (0, 0, 0), 0, 0, pitched)
    assert target.velocity_ned_m_s == pytest.approx((-1.0, 5.0, -0.5), abs=1e-9)  # level
    accel, _ = decode_local_ned(8, 0b110000111111, (0, 0, 0), (0, 0, 0), (1.0, 0.0, 0.0), 0, 0, pitched)
    assert accel.acceleration_ned_m_s2 == pytest.approx(quat_rotate(pitched, (1.0, 0.0, 0.0)), abs=1e-12)
    assert decode_local_ned(9, 0b110111000111, (0, 0, 0), (1, 0, 0), (0, 0, 0), 0, 0, pitched)[0] is None


def test_sticks_map_as_px4_maps_them() -> None:
    s = sticks_from_manual_control(1000, -500, 500, 2000, 3.0)
    assert (s.pitch, s.roll, s.throttle, s.yaw, s.time_s) == (1.0, -0.5, 0.0, 1.0, 3.0)
    assert sticks_from_manual_control(0, 0, 0, 0, 0.0).throttle == -1.0
    assert sticks_from_manual_control(0, 0, 1000, 0, 0.0).throttle == 1.0
    assert expo_deadzone(0.05, 0.6, 0.1) == 0.0
    assert expo_deadzone(1.0, 0.6, 0.1) == pytest.approx(1.0)
    v = (0.55 - 0.1) / 0.9
    assert expo_deadzone(-0.55, 0.6, 0.1) == pytest.approx(-(0.4 * v + 0.6 * v ** 3))


def test_position_mode_takes_off_on_the_throttle_and_loses_the_sticks() -> None:
    ap, rec = _vehicle()
    assert _command(ap, 176, 1, 3, 0) == 1            # Position needs manual control
    ap.handle(_ENCODER.manual_control_encode(1, 0, 0, 500, 0, 0), GCS)
    assert _command(ap, 176, 1, 3, 0) == 0 and ap.mode is Mode.POSCTL
    assert _command(ap, 400, 1) == 0
    _run(ap, 3.0, (0, 0, 500, 0))                    # centred throttle: stays on the ground
    assert ap.state.landed
    _run(ap, 2.0, (0, 0, 1000, 0))                   # full throttle: climbs at MPC_Z_VEL_MAX_UP
    assert not ap.state.landed and -ap.state.velocity_ned_m_s[2] == pytest.approx(3.0, abs=0.2)
    _run(ap, 3.0, (0, -1000, 500, 0))                # full left roll: 10 m/s west (heading north)
    v = ap.state.velocity_ned_m_s
    assert (v[0], v[1]) == pytest.approx((0.0, -10.0), abs=0.5)
    _run(ap, 0.3)                                     # silent for less than COM_RC_LOSS_T
    assert ap.mode is Mode.POSCTL
    _run(ap, 0.3)
    assert ap.mode is Mode.RTL and ap.failsafe_events[-1][1] == "manual control"
    assert any(m.text == "Failsafe activated: manual control lost" for m in rec.of("STATUSTEXT"))


def test_altitude_mode_tilts_on_the_sticks_and_drifts_when_centred() -> None:
    ap, _ = _vehicle()
    _airborne(ap)
    ap.handle(_ENCODER.manual_control_encode(1, 0, 0, 500, 0, 0), GCS)
    assert _command(ap, 176, 1, 2, 0) == 0 and ap.mode is Mode.ALTCTL
    _run(ap, 1.0, (500, 0, 500, 0))                  # half pitch forward: accelerates north
    v1 = ap.state.velocity_ned_m_s[0]
    _run(ap, 1.0, (500, 0, 500, 0))
    assert ap.state.velocity_ned_m_s[0] > v1 + 1.0 > 1.0
    _run(ap, 1.0, (0, 0, 500, 0))                    # centred: level, no position hold
    start = ap.state.position_ned_m
    _run(ap, 1.0, (0, 0, 500, 0))
    assert ap.state.position_ned_m[0] - start[0] > 1.0
    assert -ap.state.position_ned_m[2] == pytest.approx(5.0, abs=0.3)   # altitude held


def test_orbit_parameters_are_sanitised_as_px4_does() -> None:
    params = Px4Params()
    orbit = Orbit(params, (1.0, 2.0, -5.0), 0.3)
    assert (orbit.radius_m, orbit.speed_m_s, orbit.centre_ned_m) == (1.0, 1.0, (1.0, 2.0, -5.0))
    orbit.apply(-0.2, 30.0, NAN, None, None, 0.3)    # radius ≥ 1 m; speed within v² < 2 m/s²·r
    assert (orbit.radius_m, orbit.speed_m_s) == (1.0, pytest.approx(-math.sqrt(2.0)))
    orbit.apply(5000.0, NAN, 3.0, (10.0, 0.0), -20.0, 0.3)
    assert orbit.radius_m == params["MC_ORBIT_RAD_MAX"] and orbit.speed_m_s == pytest.approx(math.sqrt(2.0))
    assert orbit.yaw_behaviour == 3 and orbit.centre_ned_m == (10.0, 0.0, -20.0)
    orbit.apply(60.0, 12.0, 9.0, None, None, 0.3)    # beyond 10 m/s; unknown yaw rule kept
    assert orbit.speed_m_s == 10.0 and orbit.yaw_behaviour == 3


def test_orbit_command_results() -> None:
    ap, _ = _vehicle()
    assert _command(ap, 34, 10.0, 2.0) == 0 and ap.mode is Mode.ORBIT   # PX4 switches, even here
    _run(ap, 1.0)
    assert ap.state.landed                            # ... and an orbit does not take off
    assert _command(ap, 17) == 0
    _airborne(ap)
    assert _command(ap, 34, 10.0, 2.0, 0, NAN, 91.0, 8.0) == 2   # latitude out of range
    assert _command(ap, 34, 10.0, 2.0, 0, NAN, 47.4, NAN) == 2   # latitude without longitude
    assert _command(ap, 34, 6.0, 1.5) == 0 and ap.mode is Mode.ORBIT
    assert ap.custom_mode == 16973824
    _run(ap, 25.0)
    n, e, _ = ap.state.position_ned_m
    assert math.hypot(n, e) == pytest.approx(6.0, abs=0.3)   # around where it was
    assert _command(ap, 17) == 0 and ap.mode is Mode.LOITER


def test_unknown_parameters_get_param_error() -> None:
    ap, rec = _vehicle()
    ap.handle(_ENCODER.param_set_encode(1, 1, b"NO_SUCH_PARAM", 1.0, 9), GCS)
    ap.handle(_ENCODER.param_request_read_encode(1, 1, b"NOPE", -1), GCS)
    ap.handle(_ENCODER.param_request_read_encode(1, 1, b"", 5000), GCS)
    errors = rec.of("PARAM_ERROR")
    assert [(e.param_id, e.param_index, e.error, e.target_system, e.target_component) for e in errors] == [
        ("NO_SUCH_PARAM", -1, 1, 255, 190), ("NOPE", -1, 1, 255, 190), ("", 5000, 1, 255, 190)]
    assert not rec.of("PARAM_VALUE") and not rec.of("STATUSTEXT")


def test_a_changed_parameter_is_announced_once_more() -> None:
    ap, rec = _vehicle()
    ap.handle(_ENCODER.param_set_encode(1, 1, b"MPC_XY_CRUISE", 7.0, 9), GCS)
    assert [m.param_value for m in rec.of("PARAM_VALUE")] == [7.0]
    ap.tick(CONTROL_DT_S, 5)
    ap.tick(CONTROL_DT_S, 5)
    assert [m.param_value for m in rec.of("PARAM_VALUE")] == [7.0, 7.0]


def test_failure_injection_needs_sys_failure_en() -> None:
    ap, rec = _vehicle()
    assert _command(ap, 420, 4, 1, 0) == 2            # SYS_FAILURE_EN 0: DENIED
    assert rec.of("STATUSTEXT")[-1].text == "Failure injection disabled"
    ap.params.set("SYS_FAILURE_EN", 1)
    assert _command(ap, 420, 101, 1, 1) == 0 and ap.sim.failed_motors[0]   # motor 1 off
    assert _command(ap, 420, 101, 0, 1) == 0 and not any(ap.sim.failed_motors)
    assert _command(ap, 420, 102, 1, 1) == 3          # servos: not simulated
    assert _command(ap, 420, 4, 1, 0) == 0 and not ap.gps_fix
    assert _command(ap, 400, 1) == 1                  # no GPS: arming refused
    assert _command(ap, 420, 4, 0, 0) == 0 and ap.gps_fix
    assert _command(ap, 420, 104, 1, 0) == 0          # RC signal off: sticks no longer heard
    ap.handle(_ENCODER.manual_control_encode(1, 0, 0, 500, 0, 0), GCS)
    assert ap.sticks is None


def test_statustexts_arming_landing_and_long_chunks() -> None:
    ap, rec = _vehicle()
    _airborne(ap, 3.0)
    assert _command(ap, 21) == 0
    _run(ap, 12.0)
    texts = [m.text for m in rec.of("STATUSTEXT")]
    assert texts == ["Armed by external command\t", "Takeoff detected\t", "Landing detected\t",
                     "Disarmed by landing\t"]   # Commander's words; the tab marks an event twin
    before = len(rec.of("STATUSTEXT"))
    ap.statustext(6, "x" * 100)                        # an exact multiple of 50 bytes
    chunks = rec.of("STATUSTEXT")[before:]
    assert [(len(c.text), c.chunk_seq) for c in chunks] == [(50, 0), (50, 1), (0, 2)]
    assert len({c.id for c in chunks}) == 1 and chunks[0].id != 0

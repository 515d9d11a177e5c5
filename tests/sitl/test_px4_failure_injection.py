"""PX4 failure injection in-process on simulated time (no sockets): a motor turned off in a
hover (its thrust goes to zero and the physics decides), the INJECT_FAILURE answers for
motors, and the GPS-loss failsafe (dead reckoning for EKF2_NOAID_TOUT, then Descend)."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common
from sitl_ap_helpers import PacketRecorder

from sitl.core.sim import Simulator
from sitl.core.types import SimStatus
from sitl.px4.autopilot import Autopilot
from sitl.px4.modes import Mode
from sitl.px4.params import Px4Params
from sitl.server import CONTROL_DT_S
from sitl.vehicle.geo import Home

HOME = Home(47.397742, 8.545594, 488.0)
GCS = (255, 190)
MOTOR, GPS = 101, 4
OK, OFF, WRONG = 0, 1, 4


def _run(ap: Autopilot, seconds: float) -> None:
    for _ in range(int(round(seconds / CONTROL_DT_S))):
        ap.tick(CONTROL_DT_S, 5)


def _hovering(params: dict[str, float] | None = None) -> tuple[Autopilot, PacketRecorder]:
    """Armed, taken off to 10 m and holding (AUTO.LOITER), failure injection enabled."""
    rec = PacketRecorder()
    ap = Autopilot(Simulator(rate_hz=500.0), rec, home=HOME,
                   params=Px4Params({"SYS_FAILURE_EN": 1, **(params or {})}))
    _run(ap, 1.0)
    ap.arm()
    ap.set_mode(Mode.TAKEOFF, takeoff_alt_m=10.0)
    _run(ap, 15.0)
    assert ap.mode is Mode.LOITER and abs(ap.state.position_ned_m[2] + 10.0) < 0.2
    return ap, rec


def _inject(ap: Autopilot, rec: PacketRecorder, unit: int, kind: int, instance: int) -> int:
    ap.handle(common.MAVLink_command_long_message(1, 1, 420, 0, unit, kind, instance, 0, 0, 0, 0), GCS)
    ack = [m for m in rec.of("COMMAND_ACK") if m.command == 420][-1]
    return ack.result


def test_a_motor_turned_off_in_a_hover_stops_making_thrust_and_the_vehicle_falls() -> None:
    ap, rec = _hovering()
    assert _inject(ap, rec, MOTOR, OFF, 1) == 0
    assert ap.sim.failed_motors == (True, False, False, False)
    _run(ap, 0.5)
    assert ap.state.motor_thrust_n[0] < 0.05                 # spun down within its time constant
    rec.messages.clear()
    _run(ap, 0.5)
    servo = rec.of("SERVO_OUTPUT_RAW")[-1]
    assert servo.servo1_raw == 1000 and min(servo.servo2_raw, servo.servo3_raw) > 1000
    # three rotors cannot hold a quadrotor's yaw and attitude: it comes down, uncommanded
    low = math.inf
    for _ in range(100):
        _run(ap, 0.1)
        low = min(low, -ap.state.position_ned_m[2])
    assert low < 1.0 and ap.sim.status is SimStatus.CRASHED
    assert ap.mode is Mode.LOITER                             # PX4 was never told to land


def test_the_same_hover_without_a_failure_holds() -> None:
    ap, _ = _hovering()
    _run(ap, 10.0)
    assert abs(ap.state.position_ned_m[2] + 10.0) < 0.1 and ap.sim.status is SimStatus.RUNNING


def test_inject_failure_answers_for_motors_as_px4_does() -> None:
    ap, rec = _hovering()
    assert _inject(ap, rec, MOTOR, OFF, 7) == 0               # a motor the quad does not have
    assert _inject(ap, rec, MOTOR, WRONG, 2) == 0             # only the ESC report would change
    assert ap.sim.failed_motors == (False,) * 4
    assert _inject(ap, rec, MOTOR, OK, 9) == 3                # beyond 8: UNSUPPORTED
    assert _inject(ap, rec, MOTOR, OFF, 0) == 0               # all motors
    assert ap.sim.failed_motors == (True,) * 4
    assert _inject(ap, rec, MOTOR, OK, 0) == 0                # all back at once
    assert ap.sim.failed_motors == (False,) * 4
    _run(ap, 5.0)
    assert abs(ap.state.position_ned_m[2] + 10.0) < 1.0       # recovered


def test_gps_loss_dead_reckons_then_descends_without_position_hold() -> None:
    ap, rec = _hovering()
    ap.sim.set_wind((0.0, 2.0, 0.0))                          # 2 m/s from the west
    lost_at = ap.now_s
    assert _inject(ap, rec, GPS, OFF, 0) == 0
    _run(ap, 4.8)                                             # EKF2_NOAID_TOUT 5 s: still holding
    assert ap.mode is Mode.LOITER and ap.failsafe_events == []
    assert math.hypot(*ap.state.position_ned_m[:2]) < 0.5
    _run(ap, 0.4)
    assert ap.mode is Mode.LAND and ap.failsafe_events == [(ap.failsafe_events[0][0], "position")]
    assert 5.0 <= ap.failsafe_events[0][0] - lost_at <= 5.1
    assert any(t == "Failsafe activated\t" and s == 2 for _, s, t in ap.statustexts)
    heartbeat = rec.of("HEARTBEAT")[-1]
    assert heartbeat.custom_mode == Mode.LAND.custom_mode     # Descend reports AUTO.LAND
    east0, down0 = ap.state.position_ned_m[1], ap.state.position_ned_m[2]
    _run(ap, 4.0)
    east1, down1 = ap.state.position_ned_m[1], ap.state.position_ned_m[2]
    assert (down1 - down0) / 4.0 > 0.5                        # down at about MPC_LAND_SPEED 0.7
    assert east1 - east0 > 2.0                                # no position hold: drifts downwind
    for _ in range(60):
        _run(ap, 1.0)
        if not ap.armed:
            break
    assert not ap.armed and ap.state.landed and ap.sim.status is SimStatus.RUNNING


def test_gps_loss_in_altitude_mode_is_no_failsafe() -> None:
    ap, rec = _hovering()
    ap.handle(common.MAVLink_manual_control_message(1, 0, 0, 500, 0, 0), GCS)   # sticks centred
    ap.set_mode(Mode.ALTCTL)
    assert _inject(ap, rec, GPS, OFF, 0) == 0
    for _ in range(80):                                       # a joystick at 10 Hz
        ap.handle(common.MAVLink_manual_control_message(1, 0, 0, 500, 0, 0), GCS)
        _run(ap, 0.1)
    assert ap.mode is Mode.ALTCTL and ap.failsafe_events == []
    assert abs(ap.state.position_ned_m[2] + 10.0) < 0.5

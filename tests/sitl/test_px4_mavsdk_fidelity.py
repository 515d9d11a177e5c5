"""PX4 as MAVSDK's own examples see it, proven with MAVSDK's API (the native 4.x library).

The MAVSDK-Python examples themselves are not in any package this project can install (the
mavsdk wheel has none and PyPI has no sdist of it), so each test does what an example does with
the same plugin calls: offboard_velocity_body, manual_control, do_orbit, param, failure, and
the mission and status texts. Simulator speed 5: MAVSDK's wall-clock timeouts are then 5× longer
in vehicle time, and every test stays well under 20 s.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator

import pytest
from sitl_ap_helpers import running_sitl, wait_until
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action, OrbitYawBehavior
from mavsdk.plugins.calibration import Calibration, CalibrationResult
from mavsdk.plugins.failure import Failure, FailureType, FailureUnit
from mavsdk.plugins.manual_control import ManualControl
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
from mavsdk.plugins.offboard import Offboard, VelocityBodyYawspeed
from mavsdk.plugins.param import Param, ParamError, ParamResult
from mavsdk.plugins.telemetry import Telemetry

from sitl.server import Sitl
from sitl.px4.modes import Mode
from sitl.px4.params import MAV_PARAM_TYPE_INT32, Px4Params

pytestmark = pytest.mark.peers
SPEED = 5.0
NAN = float("nan")


class Drone:
    """One MAVSDK ground station connected to one simulated PX4, with the plugins it uses."""

    def __init__(self, sitl: Sitl, mavsdk: Mavsdk) -> None:
        mavsdk.add_any_connection(f"udpout://127.0.0.1:{sitl.ports[0]}")
        system = mavsdk.first_autopilot(5.0)
        assert system is not None
        self.sitl, self.ap = sitl, sitl.autopilot
        self.system = system
        self.telemetry, self.action, self.param = Telemetry(system), Action(system), Param(system)
        self.texts: list[str] = []
        self.telemetry.subscribe_status_text(lambda t, *_: self.texts.append(t.text))
        wait_until(self.telemetry.health_all_ok, 5)

    def take_off(self, altitude_m: float = 5.0) -> None:
        self.action.set_takeoff_altitude(altitude_m)
        self.action.arm()
        self.action.takeoff()
        wait_until(lambda: self.ap.mode is Mode.LOITER
                   and abs(-self.ap.state.position_ned_m[2] - altitude_m) < 0.1, 10)

    def vehicle_seconds(self, seconds: float) -> None:
        """Let `seconds` of vehicle time pass (bounded in wall time)."""
        end = self.ap.now_s + seconds
        wait_until(lambda: self.ap.now_s >= end, seconds / SPEED * 3 + 2)


@pytest.fixture
def drone() -> Iterator[Drone]:
    with running_sitl(speed=SPEED) as sitl:
        with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as m:
            yield Drone(sitl, m)


def _heading_deg(v_north: float, v_east: float) -> float:
    return math.degrees(math.atan2(v_east, v_north))


def _angle_error_deg(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def test_every_parameter_and_unknown_names_answer_at_once(drone: Drone) -> None:
    table = Px4Params()
    everything = drone.param.get_all_params()
    ints = {p.name: p.value for p in everything.int_params}
    floats = {p.name: p.value for p in everything.float_params}
    assert len(ints) + len(floats) == len(table) > 300
    for p in table:
        assert (p.name in ints) == (p.param_type == MAV_PARAM_TYPE_INT32), p.name
        got = ints.get(p.name, floats.get(p.name))
        assert got == pytest.approx(p.value, rel=1e-6), p.name
    assert ints["SYS_FAILURE_EN"] == 0 and floats["MPC_XY_CRUISE"] == 5.0 and ints["NAV_RCL_ACT"] == 2
    started = time.monotonic()
    with pytest.raises(ParamError) as refused:   # PARAM_ERROR: no retries until a timeout
        drone.param.set_param_int("NO_SUCH_PARAM", 1)
    assert refused.value.result == ParamResult.DOES_NOT_EXIST
    with pytest.raises(ParamError):
        drone.param.get_param_float("NO_SUCH_PARAM")
    drone.param.set_param_int("SYS_FAILURE_EN", 1)
    assert drone.param.get_param_int("SYS_FAILURE_EN") == 1
    assert drone.ap.params["SYS_FAILURE_EN"] == 1
    assert time.monotonic() - started < 1.5   # it used to be 5 retries and a 3 s stall


def test_offboard_velocity_body_flies_level(drone: Drone) -> None:
    drone.take_off(5.0)
    offboard = Offboard(drone.system)
    offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
    offboard.start()
    start_height = -drone.ap.state.position_ned_m[2]
    offboard.set_velocity_body(VelocityBodyYawspeed(5.0, 0.0, 0.0, 30.0))  # the example's turn
    drone.vehicle_seconds(3.0)
    heights, speeds, course_errors, rates = [], [], [], []
    last_yaw, last_t = drone.ap.yaw_rad, drone.ap.now_s
    for _ in range(20):
        drone.vehicle_seconds(0.5)
        s = drone.ap.state
        heights.append(-s.position_ned_m[2])
        speeds.append(math.hypot(s.velocity_ned_m_s[0], s.velocity_ned_m_s[1]))
        yaw, t = drone.ap.yaw_rad, drone.ap.now_s
        rates.append(math.degrees((yaw - last_yaw + math.pi) % (2 * math.pi) - math.pi) / (t - last_t))
        last_yaw, last_t = yaw, t
        # forward = along the heading, however the vehicle is pitched to fly it
        course_errors.append(_angle_error_deg(_heading_deg(*s.velocity_ned_m_s[:2]), math.degrees(yaw)))
    assert max(abs(h - start_height) for h in heights) < 0.3   # level: no sink into the ground
    assert min(speeds) > 4.4 and max(speeds) < 5.6
    assert sum(rates) / len(rates) == pytest.approx(30.0, abs=2.0)
    assert max(course_errors) < 30.0      # the velocity turns with the heading (lags the turn)
    assert drone.ap.armed and drone.ap.mode is Mode.OFFBOARD
    offboard.stop()


def test_do_orbit_flies_px4_orbit(drone: Drone) -> None:
    drone.take_off(5.0)
    home = drone.telemetry.home()
    lat, lon, _ = drone.ap.home.to_geodetic(10.0, 0.0, 0.0)  # centre 10 m north of home
    drone.action.do_orbit(8.0, 2.0, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER, lat, lon,
                          home.absolute_altitude_m + 7.0)
    assert drone.ap.mode is Mode.ORBIT
    assert drone.ap.custom_mode == (1 << 24) | (3 << 16)   # POSCTL main mode, ORBIT sub mode
    wait_until(lambda: drone.ap.orbit.on_circle(drone.ap.state.position_ned_m), 10)
    drone.vehicle_seconds(4.0)
    angles = []
    for _ in range(16):
        drone.vehicle_seconds(1.0)
        s = drone.ap.state
        n, e, d = s.position_ned_m
        assert math.hypot(n - 10.0, e) == pytest.approx(8.0, abs=0.35)
        assert -d == pytest.approx(7.0, abs=0.3)
        assert math.hypot(*s.velocity_ned_m_s[:2]) == pytest.approx(2.0, abs=0.2)
        to_centre = _heading_deg(10.0 - n, -e)
        assert _angle_error_deg(math.degrees(drone.ap.yaw_rad), to_centre) < 10.0
        angles.append(math.atan2(e, n - 10.0))
    turned = sum((b - a + math.pi) % (2 * math.pi) - math.pi for a, b in zip(angles, angles[1:]))
    assert turned == pytest.approx(15 * 2.0 / 8.0, rel=0.1)  # positive radius: clockwise
    # a second command changes the orbit in place; NaN keeps the rest (here: the centre)
    drone.action.do_orbit(-4.0, NAN, OrbitYawBehavior.HOLD_INITIAL_HEADING, NAN, NAN, NAN)
    orbit = drone.ap.orbit
    assert (orbit.radius_m, orbit.speed_m_s) == (4.0, -2.0)   # counter-clockwise now
    assert orbit.centre_ned_m[:2] == pytest.approx((10.0, 0.0), abs=0.02)  # 1e-7 deg on the wire
    assert drone.ap.handler_errors == 0


def test_manual_control_flies_the_sticks_in_position_mode(drone: Drone) -> None:
    manual = ManualControl(drone.system)
    sticks = [0.0, 0.0, 0.5, 0.0]     # x, y, z (0.5 = centre), r: the example's neutral input
    stop = threading.Event()

    def send() -> None:               # the example sends its inputs in a loop; 50 Hz wall here
        while not stop.is_set():
            manual.set_manual_control_input(*sticks)
            time.sleep(0.02)

    sender = threading.Thread(target=send, daemon=True)
    sender.start()
    try:
        drone.take_off(5.0)
        manual.start_position_control()
        assert drone.ap.mode is Mode.POSCTL
        yaw0 = drone.ap.yaw_rad
        sticks[:] = [1.0, 0.0, 0.5, 0.0]              # full forward: MPC_VEL_MANUAL on the heading
        drone.vehicle_seconds(6.0)
        v = drone.ap.state.velocity_ned_m_s
        assert math.hypot(v[0], v[1]) == pytest.approx(10.0, abs=0.5)
        assert _angle_error_deg(_heading_deg(v[0], v[1]), math.degrees(yaw0)) < 5.0
        assert -drone.ap.state.position_ned_m[2] == pytest.approx(5.0, abs=0.3)  # z centred: held
        sticks[:] = [0.0, 0.0, 0.5, 0.0]              # centred: brake and hold
        drone.vehicle_seconds(8.0)
        held = drone.ap.state.position_ned_m
        drone.vehicle_seconds(3.0)
        assert math.dist(held, drone.ap.state.position_ned_m) < 0.2
        sticks[:] = [0.0, 0.0, 1.0, 0.0]              # full up: MPC_Z_VEL_MAX_UP
        drone.vehicle_seconds(3.0)
        assert -drone.ap.state.velocity_ned_m_s[2] == pytest.approx(3.0, abs=0.2)
        sticks[:] = [0.0, 0.0, 0.5, 0.5]              # half yaw stick: expo'd MPC_MAN_Y_MAX
        drone.vehicle_seconds(2.0)
        rate = math.degrees(drone.ap.state.body_rates_frd_rad_s[2])
        dz = (0.5 - 0.1) / 0.9                          # MPC_HOLD_DZ 0.1, then MPC_YAW_EXPO 0.6
        assert rate == pytest.approx(150.0 * (0.4 * dz + 0.6 * dz ** 3), rel=0.1)
    finally:
        stop.set()
        sender.join()
    # sticks gone for COM_RC_LOSS_T in the air: NAV_RCL_ACT 2 = Return
    wait_until(lambda: drone.ap.mode is Mode.RTL, 3)
    assert "manual control lost" in " ".join(drone.texts)


def test_texts_on_arming_takeoff_and_a_camera_mission(drone: Drone) -> None:
    mission = Mission(drone.system)
    lat, lon, _ = drone.ap.home.to_geodetic(12.0, 0.0, 0.0)
    photo = MissionItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=6.0, speed_m_s=5.0,
                        is_fly_through=False, acceptance_radius_m=1.0, yaw_deg=NAN, loiter_time_s=NAN,
                        camera_action=MissionItem.CameraAction.TAKE_PHOTO,
                        vehicle_action=MissionItem.VehicleAction.NONE, gimbal_pitch_deg=-90.0,
                        gimbal_yaw_deg=0.0, camera_photo_interval_s=NAN, camera_photo_distance_m=NAN)
    mission.upload_mission(MissionPlan([photo]))
    drone.action.arm()
    mission.start_mission()   # on the ground: PX4 climbs to the item's altitude before moving
    wait_until(lambda: -drone.ap.state.position_ned_m[2] > 1.0, 5)
    rising = []
    while -drone.ap.state.position_ned_m[2] < 5.2:
        rising.append(math.hypot(*drone.ap.state.position_ned_m[:2]))
        time.sleep(0.02)
        assert len(rising) < 500
    assert max(rising) < 0.3
    wait_until(mission.is_mission_finished, 10)
    assert math.dist(drone.ap.state.position_ned_m, (12.0, 0.0, -6.0)) < 1.2
    wait_until(lambda: len(drone.texts) >= 2, 2)
    assert drone.texts[:2] == ["Armed by external command\t", "Takeoff detected\t"]  # PX4's tabs
    assert not any("unsupported" in t or "skipped" in t for t in drone.texts)  # payload items pass
    # a text longer than one STATUSTEXT (50 bytes) arrives whole, in MAVLink 2 chunks
    long = "Preflight Fail: " + "a text PX4 would send that does not fit in fifty bytes"
    drone.ap.statustext(4, long)
    wait_until(lambda: long in drone.texts, 2)


def test_failure_injection_turns_the_gps_off_and_on(drone: Drone) -> None:
    failure = Failure(drone.system)
    with pytest.raises(Exception, match="DENIED|DISABLED"):   # SYS_FAILURE_EN 0: refused
        failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
    # as the failure_injection example does; the plugin sees the change because the vehicle
    # announces a changed parameter once more, as PX4 does
    drone.param.set_param_int("SYS_FAILURE_EN", 1)
    wait_until(lambda: drone.ap.params["SYS_FAILURE_EN"] == 1, 2)
    time.sleep(0.1)
    failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
    wait_until(lambda: drone.telemetry.gps_info().fix_type.value < 3, 3)
    assert not drone.ap.gps_fix
    failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0)
    wait_until(lambda: drone.telemetry.gps_info().fix_type.value >= 3, 3)
    failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 1)   # PX4's motor instance 1
    assert drone.ap.sim.failed_motors == (True, False, False, False)
    failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OK, 0)    # 0: all motors
    assert drone.ap.sim.failed_motors == (False,) * 4


def test_calibration_is_answered_unsupported_at_once(drone: Drone) -> None:
    results: list = []
    Calibration(drone.system).calibrate_gyro_async(lambda result, *_: results.append(result))
    wait_until(lambda: results, 1.0)   # an ACK, not a timeout
    assert results[0] == CalibrationResult.UNSUPPORTED

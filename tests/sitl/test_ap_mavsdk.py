"""MAVSDK (the native C++ library) flies the simulated PX4 end to end over loopback."""

from __future__ import annotations

import math

import pytest
from sitl_ap_helpers import running_sitl, wait_until
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.action import Action
from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan
from mavsdk.plugins.offboard import AccelerationNed, Offboard, PositionNedYaw, VelocityNedYaw
from mavsdk.plugins.telemetry import FlightMode, Telemetry

pytestmark = pytest.mark.peers
NAN = float("nan")


def _item(lat: float, lon: float, alt_m: float) -> MissionItem:
    return MissionItem(latitude_deg=lat, longitude_deg=lon, relative_altitude_m=alt_m, speed_m_s=6.0,
                       is_fly_through=False, acceptance_radius_m=1.0, yaw_deg=NAN, loiter_time_s=NAN,
                       camera_action=MissionItem.CameraAction.NONE,
                       vehicle_action=MissionItem.VehicleAction.NONE, gimbal_pitch_deg=NAN,
                       gimbal_yaw_deg=NAN, camera_photo_interval_s=NAN, camera_photo_distance_m=NAN)


def test_mavsdk_full_flight() -> None:
    # speed 5: MAVSDK's 20 Hz (wall) setpoint stream is then 4 Hz of vehicle time, above PX4's
    # 2 Hz proof-of-life with margin, and its 0.5 s command timeouts are 2.5 s of vehicle time.
    with running_sitl(speed=5.0) as sitl:
        with Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION)) as m:
            m.add_any_connection(f"udpout://127.0.0.1:{sitl.ports[0]}")
            system = m.first_autopilot(5.0)
            assert system is not None
            tel, act, mis, off = Telemetry(system), Action(system), Mission(system), Offboard(system)
            wait_until(tel.health_all_ok, 5)

            act.set_takeoff_altitude(5.0)
            assert act.get_takeoff_altitude() == pytest.approx(5.0)
            assert sitl.autopilot.params["MIS_TAKEOFF_ALT"] == pytest.approx(5.0)
            act.set_return_to_launch_altitude(10.0)
            act.arm()
            wait_until(tel.armed, 2)
            act.takeoff()
            wait_until(tel.in_air, 5)
            wait_until(lambda: tel.position().relative_altitude_m > 4.6, 10)
            wait_until(lambda: tel.flight_mode() == FlightMode.HOLD, 5)  # PX4: take-off ends in Hold

            home = tel.home()
            metres_per_deg_lon = 111_111.0 * math.cos(math.radians(home.latitude_deg))
            # goto_location: Hold, then DO_REPOSITION as COMMAND_INT (AMSL altitude)
            act.goto_location(home.latitude_deg + 8.0 / 111_111.0, home.longitude_deg,
                              home.absolute_altitude_m + 6.0, 0.0)
            wait_until(lambda: abs(tel.position_velocity_ned().position.north_m - 8.0) < 0.5
                       and abs(tel.position().relative_altitude_m - 6.0) < 0.5, 15)
            items = [_item(home.latitude_deg + n / 111_111.0, home.longitude_deg + e / metres_per_deg_lon, 8.0)
                     for n, e in ((20, 0), (20, 20), (0, 20))]
            mis.upload_mission(MissionPlan(items))
            progress: list[tuple[int, int]] = []
            mis.subscribe_mission_progress(lambda p, *_: progress.append((p.current, p.total)))
            mis.start_mission()
            wait_until(mis.is_mission_finished, 30)
            wait_until(lambda: (3, 3) in progress, 3)  # callbacks arrive on MAVSDK's own thread
            assert (mis.mission_progress().current, mis.mission_progress().total) == (3, 3)
            assert [seq for _, seq in sitl.autopilot.reached_events] == [0, 2, 4]  # WPs (DO items between)
            pos = tel.position_velocity_ned().position
            assert math.hypot(pos.north_m - 0.0, pos.east_m - 20.0) < 1.5

            off.set_position_ned(PositionNedYaw(0.0, 0.0, -6.0, 0.0))
            off.start()
            wait_until(lambda: tel.flight_mode() == FlightMode.OFFBOARD, 3)
            wait_until(lambda: math.hypot(tel.position_velocity_ned().position.north_m,
                                          tel.position_velocity_ned().position.east_m) < 0.5, 20)
            off.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 0.0))
            wait_until(lambda: abs(tel.position_velocity_ned().velocity.north_m_s - 2.0) < 0.2, 10)
            off.set_position_velocity_acceleration_ned(PositionNedYaw(10.0, 0.0, -6.0, 0.0),
                                                       VelocityNedYaw(0.0, 0.0, 0.0, 0.0),
                                                       AccelerationNed(0.0, 0.0, 0.0))
            wait_until(lambda: abs(tel.position_velocity_ned().position.north_m - 10.0) < 0.3, 20)
            off.stop()
            wait_until(lambda: tel.flight_mode() == FlightMode.HOLD, 3)

            act.return_to_launch()
            wait_until(lambda: tel.flight_mode() == FlightMode.RETURN_TO_LAUNCH, 3)
            wait_until(lambda: tel.position().relative_altitude_m > 9.5, 20)  # climbs to RTL_RETURN_ALT
            wait_until(lambda: not tel.in_air(), 60)
            end = tel.position_velocity_ned().position
            assert math.hypot(end.north_m, end.east_m) < 1.0
            wait_until(lambda: not tel.armed(), 10)  # COM_DISARM_LAND

            act.arm()
            act.takeoff()
            wait_until(tel.in_air, 5)
            act.land()
            wait_until(lambda: tel.flight_mode() == FlightMode.LAND, 3)
            wait_until(lambda: not tel.in_air(), 30)
            wait_until(lambda: not tel.armed(), 10)
            assert sitl.autopilot.handler_errors == 0

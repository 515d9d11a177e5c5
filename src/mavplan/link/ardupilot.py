"""ArduPilot (Copter) behaviour: custom_mode is the mode number, GUIDED follows streamed
setpoints, take-off is GUIDED → arm → NAV_TAKEOFF(p7 = metres above home), mission item 0
is home, unset command params are sent as 0."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.autopilot import Autopilot, FlightMode, LimitParam

if TYPE_CHECKING:
    from mavplan.mission.model import GeodeticPoint, MissionItem

# ArduCopter mode numbers (ArduCopter/mode.h).
COPTER_MODE_NUMBERS: dict[str, int] = {
    "STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6,
    "CIRCLE": 7, "LAND": 9, "DRIFT": 11, "SPORT": 13, "FLIP": 14, "AUTOTUNE": 15,
    "POSHOLD": 16, "BRAKE": 17, "THROW": 18, "AVOID_ADSB": 19, "GUIDED_NOGPS": 20,
    "SMART_RTL": 21, "FLOWHOLD": 22, "FOLLOW": 23, "ZIGZAG": 24, "SYSTEMID": 25,
    "AUTOROTATE": 26, "AUTO_RTL": 27, "TURTLE": 28,
}
_NAMES = {number: name for name, number in COPTER_MODE_NUMBERS.items()}

# FlightMode → the Copter mode selected for it.
MODES: dict[FlightMode, int] = {
    FlightMode.STABILIZED: 0, FlightMode.ACRO: 1, FlightMode.ALTCTL: 2, FlightMode.MISSION: 3,
    FlightMode.OFFBOARD: 4, FlightMode.HOLD: 5, FlightMode.RTL: 6, FlightMode.LAND: 9,
    FlightMode.POSCTL: 16, FlightMode.FOLLOW: 23,
}
# Decoding as MAVSDK does: several Copter modes share a portable meaning.
_DECODE: dict[int, FlightMode] = {number: mode for mode, number in MODES.items()}
_DECODE.update({22: FlightMode.HOLD, 27: FlightMode.RTL})


# What is asked of a Copter with REQUEST_DATA_STREAM (MAV_DATA_STREAM id → Hz). Copter
# defaults every SRn_* stream group to 0 Hz, so a ground station that asks nothing hears only
# HEARTBEAT; MAVProxy asks every group at 4 Hz on connect. Position and attitude go at 25 Hz:
# the vehicle clock is fitted from their stamps, and at 10 Hz a loaded ground station's fit
# lost the timing (the 5x ArduPilot demo beside two CPU-bound processes: 0.133 m RMS at
# 10 Hz, 0.014-0.024 m at 25 Hz).
TELEMETRY_REQUEST_HZ: dict[int, int] = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: 2, mavlink.MAV_DATA_STREAM_RC_CHANNELS: 2,
    mavlink.MAV_DATA_STREAM_POSITION: 25, mavlink.MAV_DATA_STREAM_EXTRA1: 25,
    mavlink.MAV_DATA_STREAM_EXTRA2: 4, mavlink.MAV_DATA_STREAM_EXTRA3: 2,
}


class ArduPilot(Autopilot):
    name = "ArduPilot"
    unset_param_value = 0.0
    offboard_mode = FlightMode.OFFBOARD       # i.e. GUIDED
    home_is_mission_item0 = True
    # GUIDED follows pos, vel, acc, pos+vel, pos+vel+acc, vel+acc (GCS_MAVLink_Copter.cpp).
    setpoint_combinations = frozenset({(True, False, False), (False, True, False),
                                       (False, False, True), (True, True, False),
                                       (True, True, True), (False, True, True)})
    # Copter GUIDED stops following velocity/acceleration targets after GUID_TIMEOUT.
    setpoint_timeout_param = "GUID_TIMEOUT"
    # GUIDED shapes its targets with the waypoint navigator's limits, in centimetres
    # (libraries/AC_WPNav/AC_WPNav.cpp: WPNAV_SPEED 1000 cm/s, WPNAV_SPEED_UP 250 cm/s,
    # WPNAV_SPEED_DN 150 cm/s; AC_WPNav.h: WPNAV_ACCEL 2.5 m/s² = 250 cm/s²), and leans at most
    # ANGLE_MAX centidegrees (ArduCopter/config.h DEFAULT_ANGLE_MAX 3000 = 30°, Parameters.cpp
    # range 1000..8000); newer firmware has ATC_ANGLE_MAX in degrees instead
    # (AC_AttitudeControl.cpp, default 30°).
    follow_limit_params = (LimitParam("horizontal_speed_m_s", "WPNAV_SPEED", 0.01),
                           LimitParam("up_speed_m_s", "WPNAV_SPEED_UP", 0.01),
                           LimitParam("down_speed_m_s", "WPNAV_SPEED_DN", 0.01),
                           LimitParam("horizontal_acceleration_m_s2", "WPNAV_ACCEL", 0.01),
                           LimitParam("tilt_deg", "ANGLE_MAX", 0.01),
                           LimitParam("tilt_deg", "ATC_ANGLE_MAX"))

    def request_telemetry(self) -> None:
        """REQUEST_DATA_STREAM for each group of TELEMETRY_REQUEST_HZ (start)."""
        vehicle = self.vehicle
        for stream_id, rate_hz in TELEMETRY_REQUEST_HZ.items():
            vehicle.send(vehicle.mav.request_data_stream_encode(
                vehicle.system_id, vehicle.component_id, stream_id, rate_hz, 1))
    def decode_mode(self, base_mode: int, custom_mode: int) -> FlightMode:
        return _DECODE.get(custom_mode, FlightMode.UNKNOWN)

    def mode_name(self, base_mode: int, custom_mode: int) -> str:
        return _NAMES.get(custom_mode, f"mode {custom_mode}")

    def mode_command_params(self, mode: FlightMode) -> tuple[float, float]:
        if mode not in MODES:
            raise LinkError(f"ArduPilot Copter has no flight mode {mode.value}")
        return float(MODES[mode]), 0.0

    def takeoff(self, altitude_m: float) -> None:
        """GUIDED, arm, NAV_TAKEOFF with p7 = altitude above home (metres)."""
        if self.current_mode() != FlightMode.OFFBOARD:
            self.set_mode(FlightMode.OFFBOARD)
        if not self.is_armed():
            self.arm()
        self.commands.long(mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, altitude_m))

    def start_mission(self, *, timeout_s: float = 3.0) -> None:
        """AUTO, then MISSION_START (p1 = p2 = 0) so a landed vehicle starts item 1."""
        self.set_mode(FlightMode.MISSION, timeout_s=timeout_s)
        self.commands.long(mavlink.MAV_CMD_MISSION_START, (0, 0))

    def mission_items_for_upload(self, items: "list[MissionItem]",
                                 home: "GeodeticPoint | None") -> "list[MissionItem]":
        """Item 0 is home (frame GLOBAL, AMSL altitude); the mission follows from seq 1.
        Without a known home, the first item's position stands in (the vehicle
        overwrites item 0 with its real home anyway)."""
        from mavplan.mission.model import MissionItem
        mission_type = items[0].mission_type if items else 0
        if mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
            return super().mission_items_for_upload(items, home)
        if home is not None:
            lat, lon, alt = home.lat_deg, home.lon_deg, home.alt_m
        elif items:
            lat, lon, alt = items[0].x, items[0].y, 0.0
        else:
            lat = lon = alt = 0.0
        home_item = MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL,
                                command=mavlink.MAV_CMD_NAV_WAYPOINT, x=lat, y=lon, z=alt)
        return [home_item] + [replace(item, seq=index + 1) for index, item in enumerate(items)]

    def mission_items_from_download(self, items: "list[MissionItem]"
                                    ) -> "tuple[MissionItem | None, list[MissionItem]]":
        if not items or items[0].mission_type != mavlink.MAV_MISSION_TYPE_MISSION:
            return None, items
        return items[0], [replace(item, seq=index) for index, item in enumerate(items[1:])]

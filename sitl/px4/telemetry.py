"""PX4's telemetry set on a ground-station link, in Hz of simulated time.

Source: PX4-Autopilot src/modules/mavlink/mavlink_main.cpp `configure_streams_to_default`,
MAVLINK_MODE_NORMAL (the mode of PX4 SITL's GCS link on UDP 14550): ATTITUDE 15,
ATTITUDE_QUATERNION 10, BATTERY_STATUS 0.5, EXTENDED_SYS_STATE 1, GLOBAL_POSITION_INT 5,
GPS_RAW_INT 1, HOME_POSITION 0.5, LOCAL_POSITION_NED 1, NAV_CONTROLLER_OUTPUT 1,
POSITION_TARGET_LOCAL_NED 1.5, RC_CHANNELS 5, SERVO_OUTPUT_RAW_0 1, SYS_STATUS 1, VFR_HUD 4
(and sensor, gimbal, ESC, ADS-B… streams of hardware the simulator does not have). HEARTBEAT
is 1 Hz; MISSION_CURRENT comes from the mission manager (here 1 Hz and on every change).

Two deliberate differences, kept so that a ground station that asks for nothing still tracks
the vehicle closely: GLOBAL_POSITION_INT and LOCAL_POSITION_NED at 10 Hz (PX4: 5 and 1), and
SYSTEM_TIME at 1 Hz (PX4 streams it only on its onboard and USB links) because mavplan's
link reads the vehicle clock from it. A client that wants PX4's exact rates sets them with
SET_MESSAGE_INTERVAL, as MAVSDK and QGroundControl do. PX4 ignores REQUEST_DATA_STREAM.
"""

from __future__ import annotations

from sitl.vehicle import telemetry as t

PX4_RATES_HZ: dict[int, float] = {
    t.HEARTBEAT: 1.0, t.SYS_STATUS: 1.0, t.SYSTEM_TIME: 1.0, t.GPS_RAW_INT: 1.0,
    t.ATTITUDE: 15.0, t.ATTITUDE_QUATERNION: 10.0, t.LOCAL_POSITION_NED: 10.0,
    t.GLOBAL_POSITION_INT: 10.0, t.MISSION_CURRENT: 1.0, t.VFR_HUD: 4.0,
    t.POSITION_TARGET_LOCAL_NED: 1.5, t.BATTERY_STATUS: 0.5, t.EXTENDED_SYS_STATE: 1.0,
    t.HOME_POSITION: 0.5, t.NAV_CONTROLLER_OUTPUT: 1.0, t.RC_CHANNELS: 5.0,
    t.SERVO_OUTPUT_RAW: 1.0,
}

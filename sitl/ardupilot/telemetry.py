"""ArduCopter's telemetry: its stream groups, their SR0_* rates, REQUEST_DATA_STREAM, and the
ArduPilot messages PX4 does not send.

Source (github.com/ArduPilot/ardupilot): libraries/GCS_MAVLink/GCS_MAVLink_Parameters.cpp.
Each stream group sends its messages at the group's rate, SRn_<group> Hz ("RebootRequired":
read at boot) or what a ground station asks with REQUEST_DATA_STREAM (GCS_Common.cpp
handle_request_data_stream: start_stop 0 stops, rates above 50 Hz are 50 Hz, stream 0 = all):

- EXT_STAT (MAV_DATA_STREAM_EXTENDED_STATUS 2): SYS_STATUS, POWER_STATUS, MEMINFO,
  MISSION_CURRENT, GPS_RAW_INT, NAV_CONTROLLER_OUTPUT (also GPS_RTK, GPS2_*, FENCE_STATUS,
  POSITION_TARGET_GLOBAL_INT, MCU_STATUS: sensors and features the simulator does not have);
- POSITION (6): GLOBAL_POSITION_INT, LOCAL_POSITION_NED;
- RC_CHAN (3): SERVO_OUTPUT_RAW, RC_CHANNELS;
- EXTRA1 (10): ATTITUDE (also SIMSTATE, AHRS2, PID_TUNING);
- EXTRA2 (11): VFR_HUD;
- EXTRA3 (12): SYSTEM_TIME, BATTERY_STATUS, EKF_STATUS_REPORT (also AHRS, WIND, VIBRATION…).

Copter's own defaults are 0 Hz for every group (AP_MAV_DEFAULT_STREAM_RATE_* for
APM_BUILD_COPTER_OR_HELI): a real Copter sends only HEARTBEAT until a ground station asks
(MAVProxy asks every stream at 4 Hz on connect, Mission Planner at its own rates). The
simulator's SR0_* defaults below are the rates a ground station typically asks, so a client
that asks nothing (mavplan, a script) still sees the vehicle; set SR0_* to 0 with --param for
a silent Copter. HOME_POSITION, EXTENDED_SYS_STATE, POSITION_TARGET_LOCAL_NED (GUIDED only,
GCS_MAVLink_Copter.cpp send_position_target_local_ned), ATTITUDE_QUATERNION and
AUTOPILOT_VERSION are in no group: they go out on REQUEST_MESSAGE or SET_MESSAGE_INTERVAL.
"""

from __future__ import annotations

from typing import Any

from sitl.vehicle import telemetry as t

MEMINFO, EKF_STATUS_REPORT, POWER_STATUS = 152, 193, 125

# MAV_DATA_STREAM id → (SR0 parameter, the group's messages)
STREAM_GROUPS: dict[int, tuple[str, tuple[int, ...]]] = {
    2: ("SR0_EXT_STAT", (t.SYS_STATUS, POWER_STATUS, MEMINFO, t.MISSION_CURRENT, t.GPS_RAW_INT,
                         t.NAV_CONTROLLER_OUTPUT)),
    3: ("SR0_RC_CHAN", (t.SERVO_OUTPUT_RAW, t.RC_CHANNELS)),
    6: ("SR0_POSITION", (t.GLOBAL_POSITION_INT, t.LOCAL_POSITION_NED)),
    10: ("SR0_EXTRA1", (t.ATTITUDE,)),
    11: ("SR0_EXTRA2", (t.VFR_HUD,)),
    12: ("SR0_EXTRA3", (t.SYSTEM_TIME, t.BATTERY_STATUS, EKF_STATUS_REPORT)),
}
ALL_STREAMS = 0
MAX_STREAM_RATE_HZ = 50
# the simulator's SR0_* defaults [Hz] (see above: Copter's own are 0)
SR0_DEFAULTS: dict[str, int] = {"SR0_EXT_STAT": 2, "SR0_RC_CHAN": 2, "SR0_POSITION": 10,
                                "SR0_EXTRA1": 10, "SR0_EXTRA2": 4, "SR0_EXTRA3": 2}
# sent only when asked for (REQUEST_MESSAGE, SET_MESSAGE_INTERVAL)
ON_REQUEST = (t.HOME_POSITION, t.EXTENDED_SYS_STATE, t.POSITION_TARGET_LOCAL_NED,
              t.ATTITUDE_QUATERNION)


def rates_from_params(params: Any) -> dict[int, float]:
    """HEARTBEAT at 1 Hz, each group's messages at its SR0_* rate, the rest on request."""
    rates: dict[int, float] = {t.HEARTBEAT: 1.0}
    for name, messages in STREAM_GROUPS.values():
        rates.update(dict.fromkeys(messages, float(params[name])))
    rates.update(dict.fromkeys(ON_REQUEST, 0.0))
    return rates


def request_data_stream(scheduler: t.Scheduler, stream_id: int, rate_hz: int, start: bool,
                        now_s: float) -> None:
    """REQUEST_DATA_STREAM: set one group's rate (or every group's, stream 0)."""
    rate = min(rate_hz, MAX_STREAM_RATE_HZ) if start else 0
    groups = STREAM_GROUPS.values() if stream_id == ALL_STREAMS else \
        [STREAM_GROUPS[stream_id]] if stream_id in STREAM_GROUPS else []
    for _name, messages in groups:
        for msg_id in messages:
            scheduler.set_rate_hz(msg_id, float(rate), now_s)


def power_status(ap: Any) -> None:
    """Board supply 5 V, servo rail unpowered, USB/brick flags (MAV_POWER_STATUS BRICK_VALID)."""
    ap.send("power_status", Vcc=5000, Vservo=0, flags=1)


def meminfo(ap: Any) -> None:
    """Free memory as a flight controller reports it (bytes; ardupilotmega MEMINFO)."""
    ap.send("meminfo", brkval=0, freemem=65535, freemem32=200_000)


def ekf_status_report(ap: Any) -> None:
    """A healthy EKF with an absolute position (flags ATTITUDE…PRED_POS_HORIZ_ABS) once the GPS
    has its fix; attitude and vertical only before (ardupilotmega EKF_STATUS_REPORT)."""
    flags = 0x0001 | 0x0002 | 0x0004 | 0x0008 | 0x0020   # ATTITUDE, VELOCITY_HORIZ/VERT,
    if ap.gps_fix:                                     # POS_HORIZ_REL, POS_VERT_ABS
        flags |= 0x0010 | 0x0200                        # POS_HORIZ_ABS, PRED_POS_HORIZ_ABS
    ap.send("ekf_status_report", flags=flags, velocity_variance=0.02, pos_horiz_variance=0.02,
            pos_vert_variance=0.02, compass_variance=0.02, terrain_alt_variance=0.0,
            airspeed_variance=0.0)


def position_target_in_guided(ap: Any) -> None:
    """POSITION_TARGET_LOCAL_NED only while GUIDED flies a target (send_position_target_local_ned)."""
    if ap.in_guided_mode:
        t.position_target_local_ned(ap)


BUILDERS: dict[int, Any] = {**t.BUILDERS, POWER_STATUS: power_status, MEMINFO: meminfo,
                            EKF_STATUS_REPORT: ekf_status_report,
                            t.POSITION_TARGET_LOCAL_NED: position_target_in_guided}

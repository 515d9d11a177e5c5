"""Telemetry streams: default rates (simulated time), SET_MESSAGE_INTERVAL, and the builders.

Each builder reads the autopilot's current snapshot and emits one message through
`ap.send(name, **fields)`; every timestamp is simulated time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

from sitl.core.types import VehicleState

from .battery import Battery
from .geo import Home


class MissionProgress(Protocol):
    """What MISSION_CURRENT reports of the mission being flown."""

    current: int
    items: Sequence[Any]
    state: int


class TargetView(Protocol):
    """What POSITION_TARGET_LOCAL_NED reports of the active setpoint (NaN = not given)."""

    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    acceleration_ned_m_s2: tuple[float, float, float]
    yaw_rad: float
    yaw_rate_rad_s: float

    @property
    def type_mask(self) -> int: ...


class TelemetrySource(Protocol):
    """What the builders read from a vehicle of any personality, and its one output."""

    MAV_AUTOPILOT: int
    FLIGHT_SW_VERSION: int
    sysid: int
    armed: bool
    home: Home
    battery: Battery
    runner: MissionProgress
    active_target: TargetView | None

    @property
    def state(self) -> VehicleState: ...
    @property
    def time_boot_ms(self) -> int: ...
    @property
    def time_boot_us(self) -> int: ...
    @property
    def unix_time_us(self) -> int: ...
    @property
    def gps_fix(self) -> bool: ...
    @property
    def prearm_ok(self) -> bool: ...
    @property
    def geodetic(self) -> tuple[float, float, float]: ...
    @property
    def euler_rad(self) -> tuple[float, float, float]: ...
    @property
    def yaw_rad(self) -> float: ...
    @property
    def throttle_fraction(self) -> float: ...
    @property
    def rotor_thrust_max_n(self) -> float: ...
    @property
    def landed_state(self) -> int: ...
    @property
    def custom_mode(self) -> int: ...
    @property
    def mode_flags(self) -> int: ...
    @property
    def in_mission_mode(self) -> bool: ...

    def send(self, name: str, **fields: Any) -> None: ...

HEARTBEAT, SYS_STATUS, SYSTEM_TIME, GPS_RAW_INT, ATTITUDE, ATTITUDE_QUATERNION = 0, 1, 2, 24, 30, 31
LOCAL_POSITION_NED, GLOBAL_POSITION_INT, MISSION_CURRENT, VFR_HUD = 32, 33, 42, 74
POSITION_TARGET_LOCAL_NED, BATTERY_STATUS, AUTOPILOT_VERSION = 85, 147, 148
EXTENDED_SYS_STATE, HOME_POSITION = 245, 242
SERVO_OUTPUT_RAW, NAV_CONTROLLER_OUTPUT, RC_CHANNELS = 36, 62, 65

# Rates of a vehicle that declares no set of its own, in Hz of simulated time (each
# personality declares its set: sitl.px4.telemetry, sitl.ardupilot.telemetry).
DEFAULT_RATES_HZ: dict[int, float] = {
    HEARTBEAT: 1.0, SYS_STATUS: 2.0, SYSTEM_TIME: 1.0, GPS_RAW_INT: 5.0, ATTITUDE: 20.0,
    ATTITUDE_QUATERNION: 10.0, LOCAL_POSITION_NED: 10.0, GLOBAL_POSITION_INT: 10.0,
    MISSION_CURRENT: 2.0, VFR_HUD: 4.0, POSITION_TARGET_LOCAL_NED: 5.0, BATTERY_STATUS: 1.0,
    EXTENDED_SYS_STATE: 5.0, HOME_POSITION: 0.5,
}

SENSORS = 1 | 2 | 4 | 8 | 32 | 0x200000  # GYRO|ACCEL|MAG|ABS_PRESSURE|GPS|AHRS
PREARM_CHECK = 0x10000000
MOTOR_OUTPUTS = 0x8000


def _interval_s(rate_hz: float) -> float | None:
    return 1.0 / rate_hz if rate_hz > 0 else None


class Scheduler:
    """Per-message intervals on simulated time; interval None = stream off."""

    def __init__(self, rates_hz: dict[int, float] | None = None) -> None:
        """`rates_hz`: the personality's streams and their default rates (message id → Hz of
        simulated time; 0 = sent only when asked for); DEFAULT_RATES_HZ when None."""
        self.default_rates_hz = dict(DEFAULT_RATES_HZ if rates_hz is None else rates_hz)
        self.intervals_s: dict[int, float | None] = {k: _interval_s(v) for k, v in self.default_rates_hz.items()}
        self._next_s: dict[int, float] = {k: 0.0 for k in self.intervals_s}
        # The soonest any stream is next due: most control periods send nothing, and this
        # says so without a look at every stream (-inf: look, after a rate changed).
        self._soonest_s = -math.inf

    def set_rate_hz(self, msg_id: int, rate_hz: float, now_s: float) -> bool:
        """Stream `msg_id` at `rate_hz` (0 = off) from `now_s` (REQUEST_DATA_STREAM)."""
        if msg_id not in self.intervals_s or msg_id == HEARTBEAT:
            return False
        self.intervals_s[msg_id] = _interval_s(rate_hz)
        self._next_s[msg_id] = now_s
        self._soonest_s = -math.inf
        return True

    def set_interval_us(self, msg_id: int, interval_us: float, now_s: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL semantics: -1 off, 0 default, >0 period in µs."""
        if msg_id not in self.intervals_s or msg_id == HEARTBEAT:
            return False  # the heartbeat is the link's life sign: always 1 Hz, as PX4 keeps it
        if interval_us < 0:
            self.intervals_s[msg_id] = None
        elif interval_us == 0:
            self.intervals_s[msg_id] = _interval_s(self.default_rates_hz.get(msg_id, 0.0))
        else:
            self.intervals_s[msg_id] = max(interval_us * 1e-6, 1e-3)
        self._next_s[msg_id] = now_s
        self._soonest_s = -math.inf
        return True

    def interval_us(self, msg_id: int) -> int:
        iv = self.intervals_s.get(msg_id)
        return -1 if iv is None else int(round(iv * 1e6))

    def due(self, now_s: float) -> list[int]:
        if now_s + 1e-9 < self._soonest_s:
            return []
        out = []
        next_s = self._next_s
        soonest_s = math.inf
        late_s = now_s + 1e-9
        for msg_id, iv in self.intervals_s.items():
            if iv is None:
                continue
            due_s = next_s.get(msg_id, 0.0)
            if late_s >= due_s:
                out.append(msg_id)
                nxt = next_s.get(msg_id, now_s) + iv
                # keep phase (no drift) unless we fell more than one period behind
                due_s = next_s[msg_id] = nxt if nxt > now_s else now_s + iv
            if due_s < soonest_s:
                soonest_s = due_s
        self._soonest_s = soonest_s
        return out


def _deg7(v: float) -> int:
    return int(round(v * 1e7))


def heartbeat(ap: TelemetrySource) -> None:
    base = 1 | ap.mode_flags  # CUSTOM_MODE_ENABLED | the mode's flags
    if ap.armed:
        base |= 128
    ap.send("heartbeat", type=2, autopilot=ap.MAV_AUTOPILOT, base_mode=base, custom_mode=ap.custom_mode,
            system_status=4 if ap.armed else 3, mavlink_version=3)


def sys_status(ap: TelemetrySource) -> None:
    health = SENSORS | (PREARM_CHECK if ap.prearm_ok else 0) | (MOTOR_OUTPUTS if ap.armed else 0)
    present = SENSORS | PREARM_CHECK | MOTOR_OUTPUTS
    b = ap.battery
    ap.send("sys_status", onboard_control_sensors_present=present,
            onboard_control_sensors_enabled=present, onboard_control_sensors_health=health,
            load=250, voltage_battery=int(b.voltage_v * 1000), current_battery=int(b.current_now_a * 100),
            battery_remaining=int(round(b.remaining_fraction * 100)), drop_rate_comm=0, errors_comm=0,
            errors_count1=0, errors_count2=0, errors_count3=0, errors_count4=0)


def system_time(ap: TelemetrySource) -> None:
    ap.send("system_time", time_unix_usec=ap.unix_time_us, time_boot_ms=ap.time_boot_ms)


def gps_raw_int(ap: TelemetrySource) -> None:
    lat, lon, alt = ap.geodetic
    v = ap.state.velocity_ned_m_s
    cog = math.degrees(math.atan2(v[1], v[0])) % 360.0
    ap.send("gps_raw_int", time_usec=ap.time_boot_us, fix_type=3 if ap.gps_fix else 1,
            lat=_deg7(lat), lon=_deg7(lon), alt=int(alt * 1000), eph=80, epv=120,
            vel=int(math.hypot(v[0], v[1]) * 100), cog=int(cog * 100) % 36000, satellites_visible=14)


def global_position_int(ap: TelemetrySource) -> None:
    lat, lon, alt = ap.geodetic
    s = ap.state
    v = s.velocity_ned_m_s
    ap.send("global_position_int", time_boot_ms=ap.time_boot_ms, lat=_deg7(lat), lon=_deg7(lon),
            alt=int(alt * 1000), relative_alt=int(-s.position_ned_m[2] * 1000),
            vx=int(v[0] * 100), vy=int(v[1] * 100), vz=int(v[2] * 100),
            hdg=int(math.degrees(ap.yaw_rad) % 360.0 * 100) % 36000)


def local_position_ned(ap: TelemetrySource) -> None:
    s = ap.state
    p, v = s.position_ned_m, s.velocity_ned_m_s
    ap.send("local_position_ned", time_boot_ms=ap.time_boot_ms, x=p[0], y=p[1], z=p[2],
            vx=v[0], vy=v[1], vz=v[2])


def attitude(ap: TelemetrySource) -> None:
    roll, pitch, yaw = ap.euler_rad
    r = ap.state.body_rates_frd_rad_s
    ap.send("attitude", time_boot_ms=ap.time_boot_ms, roll=roll, pitch=pitch, yaw=yaw,
            rollspeed=r[0], pitchspeed=r[1], yawspeed=r[2])


def attitude_quaternion(ap: TelemetrySource) -> None:
    s = ap.state
    q, r = s.attitude_wxyz, s.body_rates_frd_rad_s
    ap.send("attitude_quaternion", time_boot_ms=ap.time_boot_ms, q1=q[0], q2=q[1], q3=q[2], q4=q[3],
            rollspeed=r[0], pitchspeed=r[1], yawspeed=r[2])


def extended_sys_state(ap: TelemetrySource) -> None:
    ap.send("extended_sys_state", vtol_state=0, landed_state=ap.landed_state)


def home_position(ap: TelemetrySource) -> None:
    h = ap.home
    ap.send("home_position", latitude=_deg7(h.lat_deg), longitude=_deg7(h.lon_deg),
            altitude=int(h.alt_m * 1000), x=0.0, y=0.0, z=0.0, q=(1.0, 0.0, 0.0, 0.0),
            approach_x=0.0, approach_y=0.0, approach_z=0.0, time_usec=ap.time_boot_us)


def battery_status(ap: TelemetrySource) -> None:
    b = ap.battery
    cell_mv = int(b.voltage_v / b.cells * 1000)
    voltages = [cell_mv] * b.cells + [65535] * (10 - b.cells)
    ap.send("battery_status", id=0, battery_function=1, type=1, temperature=32767, voltages=voltages,
            current_battery=int(b.current_now_a * 100), current_consumed=int(b.consumed_mah),
            energy_consumed=-1, battery_remaining=int(round(b.remaining_fraction * 100)))


def vfr_hud(ap: TelemetrySource) -> None:
    s = ap.state
    v = s.velocity_ned_m_s
    ground = math.hypot(v[0], v[1])
    ap.send("vfr_hud", airspeed=ground, groundspeed=ground, heading=int(math.degrees(ap.yaw_rad) % 360),
            throttle=int(ap.throttle_fraction * 100), alt=ap.geodetic[2], climb=-v[2])


def position_target_local_ned(ap: TelemetrySource) -> None:
    t = ap.active_target
    if t is None:
        return
    p, v, a = t.position_ned_m, t.velocity_ned_m_s, t.acceleration_ned_m_s2
    z = lambda x: 0.0 if math.isnan(x) else x  # noqa: E731 (ignored fields are flagged in the mask)
    ap.send("position_target_local_ned", time_boot_ms=ap.time_boot_ms, coordinate_frame=1,
            type_mask=t.type_mask, x=z(p[0]), y=z(p[1]), z=z(p[2]), vx=z(v[0]), vy=z(v[1]), vz=z(v[2]),
            afx=z(a[0]), afy=z(a[1]), afz=z(a[2]), yaw=z(t.yaw_rad), yaw_rate=z(t.yaw_rate_rad_s))


def servo_output_raw(ap: TelemetrySource) -> None:
    """Each rotor's thrust as a PWM between 1000 (stopped) and 2000 µs (full), PX4 motor order."""
    s = ap.state
    full = max(ap.rotor_thrust_max_n, 1e-6)
    pwm = [int(round(1000 + 1000 * max(0.0, min(1.0, t / full)))) for t in s.motor_thrust_n]
    pwm = (pwm + [0] * 16)[:16]
    ap.send("servo_output_raw", time_usec=ap.time_boot_us % 2**32, port=0,
            servo1_raw=pwm[0], servo2_raw=pwm[1], servo3_raw=pwm[2], servo4_raw=pwm[3],
            servo5_raw=0, servo6_raw=0, servo7_raw=0, servo8_raw=0, servo9_raw=0, servo10_raw=0,
            servo11_raw=0, servo12_raw=0, servo13_raw=0, servo14_raw=0, servo15_raw=0,
            servo16_raw=0)


_NO_RC_CHANNELS = {f"chan{i}_raw": 65535 for i in range(5, 19)}   # RC_CHANNELS 5..18 unused


def rc_channels(ap: TelemetrySource) -> None:
    """No radio: sticks centred, throttle low, RSSI unknown (the simulator has no receiver)."""
    ap.send("rc_channels", time_boot_ms=ap.time_boot_ms, chancount=0,
            chan1_raw=1500, chan2_raw=1500, chan3_raw=1000, chan4_raw=1500,
            **_NO_RC_CHANNELS, rssi=255)


def nav_controller_output(ap: TelemetrySource) -> None:
    """Bearing and distance to the active position target, its height error (m, deg)."""
    roll, pitch, yaw = ap.euler_rad
    t = ap.active_target
    here = ap.state.position_ned_m
    bearing, distance, alt_error = int(round(math.degrees(yaw))), 0, 0.0
    if t is not None and all(math.isfinite(v) for v in t.position_ned_m):
        dn, de = t.position_ned_m[0] - here[0], t.position_ned_m[1] - here[1]
        distance = min(int(round(math.hypot(dn, de))), 65535)
        bearing = int(round(math.degrees(math.atan2(de, dn))))
        alt_error = float(here[2] - t.position_ned_m[2])
    ap.send("nav_controller_output", nav_roll=math.degrees(roll), nav_pitch=math.degrees(pitch),
            nav_bearing=int(round(math.degrees(yaw))), target_bearing=bearing, wp_dist=distance,
            alt_error=alt_error, aspd_error=0.0, xtrack_error=0.0)


def mission_current(ap: TelemetrySource) -> None:
    r = ap.runner
    ap.send("mission_current", seq=min(r.current, max(len(r.items) - 1, 0)), total=len(r.items),
            mission_state=r.state, mission_mode=1 if ap.in_mission_mode else 2)


def autopilot_version(ap: TelemetrySource) -> None:
    # MISSION_FLOAT|PARAM_FLOAT|MISSION_INT|COMMAND_INT|SET_POSITION_TARGET_LOCAL_NED|
    # SET_POSITION_TARGET_GLOBAL_INT|MAVLINK2|MISSION_FENCE|MISSION_RALLY (no FTP: refused)
    caps = 1 | 2 | 4 | 8 | 128 | 256 | 8192 | 16384 | 32768
    ap.send("autopilot_version", capabilities=caps, flight_sw_version=ap.FLIGHT_SW_VERSION,
            middleware_sw_version=0, os_sw_version=0, board_version=0,
            flight_custom_version=[0] * 8, middleware_custom_version=[0] * 8,
            os_custom_version=[0] * 8, vendor_id=0, product_id=0, uid=0x5171 + ap.sysid)


BUILDERS = {
    HEARTBEAT: heartbeat, SYS_STATUS: sys_status, SYSTEM_TIME: system_time, GPS_RAW_INT: gps_raw_int,
    ATTITUDE: attitude, ATTITUDE_QUATERNION: attitude_quaternion, LOCAL_POSITION_NED: local_position_ned,
    GLOBAL_POSITION_INT: global_position_int, MISSION_CURRENT: mission_current, VFR_HUD: vfr_hud,
    POSITION_TARGET_LOCAL_NED: position_target_local_ned, BATTERY_STATUS: battery_status,
    EXTENDED_SYS_STATE: extended_sys_state, HOME_POSITION: home_position, AUTOPILOT_VERSION: autopilot_version,
    SERVO_OUTPUT_RAW: servo_output_raw, RC_CHANNELS: rc_channels,
    NAV_CONTROLLER_OUTPUT: nav_controller_output,
}

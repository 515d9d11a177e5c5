"""Synthetic flight tlogs packed by pymavlink, for benchmarks, tests and demos.

The vehicle (ArduCopter-style, sysid 1 / compid 1) takes off from `home`, flies a circle of
`radius_m` at `altitude_m`, and lands; it switches GUIDED -> AUTO -> RTL, reports mission items
reached and a STATUSTEXT warning, and a GCS (255/190) sends heartbeats. Streams per second:
HEARTBEAT 1, ATTITUDE 50, GLOBAL_POSITION_INT 10, LOCAL_POSITION_NED 10, VFR_HUD 10,
SYS_STATUS 2, GPS_RAW_INT 5, RAW_IMU 25, plus the GCS heartbeat: about 135 messages per second.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as apm

from mavplan.tlog.writer import TlogWriter

START_US = 1_700_000_000_000_000
# ArduCopter custom_mode numbers (pymavlink mode_mapping_acm).
GUIDED, AUTO, RTL, STABILIZE = 4, 3, 6, 0


def _mav(sysid: int, compid: int) -> apm.MAVLink:
    return apm.MAVLink(None, srcSystem=sysid, srcComponent=compid)


def flight_packets(duration_s: float = 120.0, **kwargs: object) -> list[tuple[int, bytes]]:
    """(time_us, packet) pairs of a synthetic flight, in time order (`iter_flight_packets`)."""
    return list(iter_flight_packets(duration_s, **kwargs))  # type: ignore[arg-type]


def iter_flight_packets(duration_s: float = 120.0, *, radius_m: float = 50.0,
                        altitude_m: float = 20.0,
                        home: tuple[float, float] = (-35.3632, 149.1652),
                        mavlink1: bool = False, start_us: int = START_US
                        ) -> Iterator[tuple[int, bytes]]:
    """(time_us, packet) pairs of a synthetic flight, in time order, one at a time (so a
    log of any length is written in constant memory)."""
    vehicle = _mav(1, 1)
    gcs = _mav(255, 190)
    lat0, lon0 = home
    m_per_deg = 111_320.0
    omega = 2 * math.pi / max(duration_s * 0.6, 1.0)
    steps = int(duration_s * 50)
    for k in range(steps + 1):
        t = k / 50.0
        t_us = start_us + int(round(t * 1e6))
        phase = t / duration_s
        landing = max(0.0, (duration_s - t) / (0.1 * duration_s))
        climb = min(1.0, t / 5.0) if phase < 0.9 else landing
        alt = altitude_m * climb
        ang = omega * max(0.0, t - 5.0)
        north = radius_m * math.sin(ang) if phase < 0.9 else 0.0
        east = radius_m * (1 - math.cos(ang)) if phase < 0.9 else 0.0
        speed = radius_m * omega if 5.0 < t and phase < 0.9 else 0.0
        vn, ve = speed * math.cos(ang), speed * math.sin(ang)
        ms = int(t * 1000)
        armed = 0.5 < t < duration_s - 0.5
        mode = GUIDED if t < 5.0 else (AUTO if phase < 0.9 else RTL)
        base = 1 | (128 if armed else 0)  # CUSTOM_MODE_ENABLED | SAFETY_ARMED
        msgs = [vehicle.attitude_encode(ms, 0.01, -0.02, ang, 0.0, 0.0, omega)]
        if k % 2 == 0:
            msgs.append(vehicle.raw_imu_encode(t_us, 10, -5, -1000, 1, 2, 3, 200, 10, -400))
        if k % 5 == 0:
            lat = int((lat0 + north / m_per_deg) * 1e7)
            lon = int((lon0 + east / (m_per_deg * math.cos(math.radians(lat0)))) * 1e7)
            msgs += [
                vehicle.global_position_int_encode(ms, lat, lon, int((584 + alt) * 1000),
                                                   int(alt * 1000), int(vn * 100), int(ve * 100),
                                                   0, int(math.degrees(ang) % 360 * 100)),
                vehicle.local_position_ned_encode(ms, north, east, -alt, vn, ve, 0.0),
                vehicle.vfr_hud_encode(speed, speed, int(math.degrees(ang)) % 360, 50, alt, 0.0),
            ]
        if k % 10 == 0:
            msgs.append(vehicle.gps_raw_int_encode(t_us, 3, lat, lon, int((584 + alt) * 1000),
                                                   80, 120, int(speed * 100), 0, 12))
        if k % 25 == 0:
            msgs.append(vehicle.sys_status_encode(0, 0, 0, 500, 12600, 1000, 80, 0, 0, 0, 0, 0, 0))
        if k % 50 == 0:
            msgs.append(vehicle.heartbeat_encode(apm.MAV_TYPE_QUADROTOR,
                                                 apm.MAV_AUTOPILOT_ARDUPILOTMEGA, base, mode,
                                                 apm.MAV_STATE_ACTIVE if armed
                                                 else apm.MAV_STATE_STANDBY))
            gcs_heartbeat = gcs.heartbeat_encode(apm.MAV_TYPE_GCS, apm.MAV_AUTOPILOT_INVALID,
                                                 0, 0, 0)
        if k == int(duration_s * 50 * 0.5):
            msgs.append(vehicle.mission_item_reached_encode(1))
            msgs.append(vehicle.statustext_encode(apm.MAV_SEVERITY_WARNING,
                                                  b"Synthetic battery warning"))
        for msg in msgs:
            yield t_us, bytes(msg.pack(vehicle, force_mavlink1=mavlink1))
        if k % 50 == 0:
            yield t_us, bytes(gcs_heartbeat.pack(gcs, force_mavlink1=mavlink1))


def write_flight_tlog(path: str | Path, duration_s: float = 120.0, **kwargs: object) -> int:
    """Write `iter_flight_packets(duration_s, **kwargs)` to a new tlog, streamed; returns the
    record count."""
    count = 0
    with TlogWriter(path) as log:
        for t_us, packet in iter_flight_packets(duration_s, **kwargs):  # type: ignore[arg-type]
            log.write(packet, t_us)
            count += 1
    return count

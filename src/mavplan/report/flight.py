"""Flight facts extracted from a tlog: vehicle, track, modes, arming, mission, messages, link.

Everything comes from one streaming pass over the log (`mavplan.tlog.stream.scan_tlog`, which
keeps only the message types and fields in REPORT_MESSAGES), so a report's memory grows with
the track it keeps, not with the log. Times (`t_s`) are seconds since the first record of the
log on the vehicle's clock where the log has its time stamps (see clock.py: a simulator run
5× faster than real time flies 5 vehicle seconds per log second); positions are local NED
metres from the origin (HOME_POSITION if the vehicle sent one, else the first valid
GLOBAL_POSITION_INT fix).
"""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from pymavlink import mavutil

from mavplan.mission.geodesy import geodetic_to_ned
from mavplan.mission.model import GeodeticPoint
from mavplan.report.clock import MIN_SAMPLES as MIN_CLOCK_SAMPLES
from mavplan.report.clock import ReportClock, fit_report_clock, log_clock
from mavplan.tlog.reader import MessageArrays, ScanStats, Tlog
from mavplan.tlog.stream import Keep, TlogScan, scan_tlog

COMP_AUTOPILOT = 1
MAV_TYPE_GCS = 6
MAV_AUTOPILOT_INVALID = 8
ARMED_FLAG = 128
CUSTOM_MODE_FLAG = 1
SEVERITY_WARNING = 4
# High-rate telemetry kept per type: every sample up to this many, beyond that evenly
# decimated (the report says so), so the report's memory is bounded whatever the log's size.
MAX_SAMPLES = 500_000
# Event messages a hostile log could repeat without end: the first this many are kept.
MAX_EVENTS = 100_000
HEARTBEAT_FIELDS = ("type", "autopilot", "base_mode", "custom_mode", "system_status")
# What a report keeps of a log.
REPORT_MESSAGES: dict[str, Keep] = {
    # only where a heartbeat differs from its source's previous one (with the count)
    "HEARTBEAT": Keep(HEARTBEAT_FIELDS, changes=HEARTBEAT_FIELDS),
    "GLOBAL_POSITION_INT": Keep(("time_boot_ms", "lat", "lon", "alt", "relative_alt", "vx",
                                 "vy", "vz"), max_rows=MAX_SAMPLES),
    "HOME_POSITION": Keep(("latitude", "longitude", "altitude", "x", "y", "z"),
                          cap=MAX_EVENTS),
    "GPS_RAW_INT": Keep(("fix_type",), cap=MAX_EVENTS),     # for the first 3-D fix
    "LOCAL_POSITION_NED": Keep(("time_boot_ms", "x", "y", "z", "vx", "vy", "vz"),
                               max_rows=MAX_SAMPLES),
    "SET_POSITION_TARGET_LOCAL_NED": Keep(("time_boot_ms", "type_mask", "coordinate_frame",
                                           "target_system", "x", "y", "z"),
                                          max_rows=MAX_SAMPLES),
    "MISSION_ITEM_REACHED": Keep(("seq",), cap=MAX_EVENTS),
    "STATUSTEXT": Keep(("severity", "text"), cap=MAX_EVENTS),
}
REACHED_TEXT = re.compile(r"reached (?:command|waypoint) #(\d+)", re.IGNORECASE)


@dataclass(frozen=True)
class Track:
    """(k,) arrays: t_s, position_ned_m (k, 3), velocity_ned_m_s (k, 3), altitude_rel_m;
    geodetic (k, 3) lat_deg, lon_deg, alt_m AMSL (None for a LOCAL_POSITION_NED track)."""

    t_s: np.ndarray
    position_ned_m: np.ndarray
    velocity_ned_m_s: np.ndarray
    altitude_rel_m: np.ndarray
    origin: tuple[float, float, float] | None  # lat_deg, lon_deg, alt_m (AMSL)
    source: str
    geodetic: np.ndarray | None = None


@dataclass(frozen=True)
class Flight:
    """What `extract_flight` found in one tlog."""

    stats: ScanStats
    start_time_us: int
    sysid: int | None
    compid: int | None
    vehicle_type: str
    autopilot: str
    track: Track
    modes: list[tuple[float, str]]            # (t_s, mode) at each change
    arming: list[tuple[float, bool]]          # (t_s, armed) at each change
    mission_reached: list[tuple[float, int]]  # (t_s, seq)
    mission_reached_source: str               # MISSION_ITEM_REACHED, STATUSTEXT or none
    statustext: list[tuple[float, int, str]]  # (t_s, severity, text), all severities
    system_status: list[tuple[float, str]]    # (t_s, MAV_STATE name) at each change
    telemetry_gaps: list[tuple[float, float]]  # (t_s at gap start, gap length s), the first
                                               # MAX_GAPS_LISTED
    seq_lost: int
    seq_expected: int
    end_s: float                              # the log's length, report clock
    # Vehicle-clock data for plan comparison (None when there are no setpoints):
    # LOCAL_POSITION_NED as (t_vehicle_s (k,), position (k, 3), velocity (k, 3)); position
    # setpoints sent to the vehicle as (m, 4) [t_vehicle_s, x, y, z].
    local: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
    setpoints: np.ndarray | None = None
    clock: ReportClock = ReportClock("log", 1.0)
    telemetry_gap_count: int = 0
    max_gap_s: float = 0.0
    dropped: dict[str, int] | None = None     # records of capped types not kept
    stride: dict[str, int] | None = None      # decimated types: every stride-th kept

    def vehicle_to_report_s(self, vehicle_s: float) -> float:
        """Report time of a vehicle time since boot (s)."""
        return float(self.clock.from_vehicle_s(vehicle_s))


def _enum_name(enum: str, value: int) -> str:
    entry = mavutil.mavlink.enums.get(enum, {}).get(int(value))
    return entry.name if entry is not None else f"{enum}({int(value)})"


def _most_common(values: np.ndarray, weights: np.ndarray) -> int:
    """The value with the largest total weight (the first seen of equal ones)."""
    totals: Counter[int] = Counter()
    for value, weight in zip(values.tolist(), weights.tolist()):
        totals[value] += weight
    return totals.most_common(1)[0][0]


def _vehicle_source(hb: MessageArrays, repeats: np.ndarray) -> tuple[int | None, int | None]:
    """Most frequent sysid among autopilot heartbeats (compid 1 preferred); `repeats`: how
    many heartbeats each kept one stands for."""
    real = (hb["type"] != MAV_TYPE_GCS) & (hb["autopilot"] != MAV_AUTOPILOT_INVALID)
    for mask in (real & (hb.compid == COMP_AUTOPILOT), real):
        if mask.any():
            key = _most_common(hb.sysid[mask].astype(np.int64) * 256 + hb.compid[mask],
                               repeats[mask])
            return key // 256, key % 256
    return None, None


def _mode_name(autopilot: int, mav_type: int, base_mode: int, custom_mode: int) -> str:
    fake = SimpleNamespace(autopilot=autopilot, type=mav_type, base_mode=base_mode,
                           custom_mode=custom_mode, get_type=lambda: "HEARTBEAT")
    return str(mavutil.mode_string_v10(fake))


def _changes(t_s: np.ndarray, values: list) -> list:  # type: ignore[type-arg]
    out: list = []  # type: ignore[type-arg]
    for t, v in zip(t_s.tolist(), values):
        if not out or out[-1][1] != v:
            out.append((t, v))
    return out


def _sample_times(arrays: MessageArrays, clock: ReportClock, t0: int) -> np.ndarray:
    """Report times of time-stamped telemetry: its own vehicle time stamps on the vehicle's
    clock (no reception jitter), else its record times."""
    if clock.source == "vehicle":
        return np.asarray(clock.from_vehicle_s(arrays["time_boot_ms"] * 1e-3), dtype=float)
    return np.asarray(clock.from_log_s((arrays.time_us - t0) * 1e-6), dtype=float)


def _track(tlog: TlogScan, sysid: int | None, compid: int | None, t0: int,
           clock: ReportClock) -> Track:
    gpi = tlog.select("GLOBAL_POSITION_INT", sysid=sysid, compid=compid)
    valid = (gpi["lat"] != 0) | (gpi["lon"] != 0)
    if valid.any():
        gpi = gpi.where(valid)
        lat, lon = gpi["lat"] * 1e-7, gpi["lon"] * 1e-7
        alt = gpi["alt"] * 1e-3
        home = tlog.select("HOME_POSITION", ["latitude", "longitude", "altitude"],
                           sysid=sysid)
        home_ok = (home["latitude"] != 0) | (home["longitude"] != 0)
        if home_ok.any():
            k = int(np.flatnonzero(home_ok)[0])
            origin = (home["latitude"][k] * 1e-7, home["longitude"][k] * 1e-7,
                      home["altitude"][k] * 1e-3)
        else:
            # First fix after GPS reports 3-D fix: earlier positions and altitudes are guesses.
            gps = tlog.select("GPS_RAW_INT", ["fix_type"], sysid=sysid)
            fixed = gps.time_us[gps["fix_type"] >= 3]
            k = int(np.searchsorted(gpi.time_us, fixed[0])) if fixed.size else 0
            k = k if k < lat.size else 0
            origin = (float(lat[k]), float(lon[k]), float(alt[k]))
        n, e, d = geodetic_to_ned(lat, lon, alt, GeodeticPoint(*origin))  # the mission frame
        vel = np.stack([gpi["vx"], gpi["vy"], gpi["vz"]], axis=1) * 0.01
        return Track(_sample_times(gpi, clock, t0), np.stack([n, e, d], axis=1), vel,
                     gpi["relative_alt"] * 1e-3, tuple(float(x) for x in origin),
                     "GLOBAL_POSITION_INT", np.stack([lat, lon, alt], axis=1))
    lpn = tlog.select("LOCAL_POSITION_NED", sysid=sysid, compid=compid)
    pos = np.stack([lpn["x"], lpn["y"], lpn["z"]], axis=1).astype(np.float64)
    vel = np.stack([lpn["vx"], lpn["vy"], lpn["vz"]], axis=1).astype(np.float64)
    return Track(_sample_times(lpn, clock, t0), pos, vel, -pos[:, 2], None,
                 "LOCAL_POSITION_NED")


def _report_clock(tlog: TlogScan, sysid: int | None, compid: int | None, t0: int
                  ) -> ReportClock:
    """The report clock from the vehicle's own time-stamped position telemetry
    (GLOBAL_POSITION_INT, else LOCAL_POSITION_NED)."""
    if sysid is None:
        return log_clock("no vehicle in the log")
    for name in ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"):
        stamped = tlog.select(name, ["time_boot_ms"], sysid=sysid, compid=compid)
        if len(stamped) >= MIN_CLOCK_SAMPLES:
            return fit_report_clock((stamped.time_us - t0) * 1e-6,
                                    stamped["time_boot_ms"] * 1e-3)
    return log_clock("no vehicle time stamps")


def _setpoint_data(tlog: TlogScan, sysid: int | None, compid: int | None
                   ) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray] | None, np.ndarray | None]:
    """(LOCAL_POSITION_NED on the vehicle clock, position setpoints sent to the vehicle), or
    (None, None) when the log holds no such stream (10 setpoints at least)."""
    sp = tlog.select("SET_POSITION_TARGET_LOCAL_NED")
    mask = ((sp["type_mask"] & 0b111) == 0) & (sp["coordinate_frame"] == 1)
    if sysid is not None:
        mask &= sp["target_system"] == sysid
    lpn = tlog.select("LOCAL_POSITION_NED", sysid=sysid, compid=compid)
    if mask.sum() < 10 or len(lpn) < 2:
        return None, None
    local = (lpn["time_boot_ms"] * 1e-3,
             np.stack([lpn["x"], lpn["y"], lpn["z"]], axis=1).astype(np.float64),
             np.stack([lpn["vx"], lpn["vy"], lpn["vz"]], axis=1).astype(np.float64))
    setpoints = np.stack([sp["time_boot_ms"][mask] * 1e-3, sp["x"][mask], sp["y"][mask],
                          sp["z"][mask]], axis=1).astype(np.float64)
    return local, setpoints[np.argsort(setpoints[:, 0], kind="stable")]


def scan_for_report(log: str | Path | Tlog, dialect: str = "ardupilotmega",
                    chunk_bytes: int | None = None) -> TlogScan:
    """The streaming pass a report needs over a tlog file (or an in-memory Tlog)."""
    extra = {} if chunk_bytes is None else {"chunk_bytes": chunk_bytes}
    return scan_tlog(log, REPORT_MESSAGES, dialect=dialect, **extra)


def extract_flight(log: Tlog | TlogScan) -> Flight:
    """The flight facts of a log: a scan from `scan_for_report`, or an in-memory Tlog."""
    tlog = log if isinstance(log, TlogScan) else scan_for_report(log)
    stats = tlog.stats
    t0 = stats.first_time_us or 0
    hb = tlog.select("HEARTBEAT")
    repeats = tlog.repeats.get("HEARTBEAT", np.ones(len(hb), dtype=np.int64))
    sysid, compid = _vehicle_source(hb, repeats)
    vehicle_type = autopilot = "unknown"
    modes: list[tuple[float, str]] = []
    arming: list[tuple[float, bool]] = []
    system_status: list[tuple[float, str]] = []
    clock = _report_clock(tlog, sysid, compid, t0)

    def at(time_us: np.ndarray) -> list[float]:
        return np.asarray(clock.from_log_s((time_us - t0) * 1e-6), dtype=float).tolist()

    if sysid is not None:
        own = (hb.sysid == sysid) & (hb.compid == compid)
        mine, weight = hb.where(own), repeats[own]
        t_s = np.asarray(at(mine.time_us))
        vehicle_type = _enum_name("MAV_TYPE", _most_common(mine["type"], weight))
        autopilot = _enum_name("MAV_AUTOPILOT", _most_common(mine["autopilot"], weight))
        cache: dict[tuple[int, ...], str] = {}
        names = []
        for key in zip(mine["autopilot"].tolist(), mine["type"].tolist(),
                       (mine["base_mode"] & CUSTOM_MODE_FLAG).tolist(),
                       mine["custom_mode"].tolist()):
            if key not in cache:
                cache[key] = _mode_name(*key)
            names.append(cache[key])
        modes = _changes(t_s, names)
        arming = _changes(t_s, ((mine["base_mode"] & ARMED_FLAG) != 0).tolist())
        system_status = _changes(t_s, [_enum_name("MAV_STATE", s)
                                       for s in mine["system_status"].tolist()])
    reached = tlog.select("MISSION_ITEM_REACHED", sysid=sysid)
    text = tlog.select("STATUSTEXT", ["severity", "text"], sysid=sysid)
    gaps = tlog.sources.gaps(sysid) if sysid is not None else []
    lost, expected = tlog.sources.lost(sysid, compid) if sysid is not None else (0, 0)
    local, setpoints = _setpoint_data(tlog, sysid, compid)
    # char[50] is a C string: firmware leaves old bytes after the terminating NUL.
    statustext = [(t, int(sev), raw.split(b"\x00", 1)[0].decode("utf-8", "replace"))
                  for t, sev, raw in zip(at(text.time_us), text["severity"].tolist(),
                                         text["text"].tolist())]
    mission_reached = [(t, int(s)) for t, s in zip(at(reached.time_us), reached["seq"].tolist())]
    reached_source = "MISSION_ITEM_REACHED"
    if not mission_reached:
        # Older ArduPilot announced it only as text: "Reached Command #3" / "Reached command #3".
        mission_reached = [(t, int(m.group(1))) for t, _, line in statustext
                           if (m := REACHED_TEXT.match(line))]
        reached_source = "STATUSTEXT" if mission_reached else "none"
    return Flight(
        stats=stats, start_time_us=t0, sysid=sysid, compid=compid,
        vehicle_type=vehicle_type, autopilot=autopilot,
        track=_track(tlog, sysid, compid, t0, clock),
        modes=modes, arming=arming, mission_reached=mission_reached,
        mission_reached_source=reached_source, statustext=statustext,
        system_status=system_status,
        telemetry_gaps=[(float(clock.from_log_s((t - t0) * 1e-6)),
                         float(clock.from_log_s(length * 1e-6))) for t, length in gaps],
        telemetry_gap_count=int(tlog.sources.gap_count[sysid]) if sysid is not None else 0,
        max_gap_s=float(clock.from_log_s(tlog.sources.max_gap_us[sysid] * 1e-6))
        if sysid is not None else 0.0,
        # GPS_RAW_INT is kept only for the first 3-D fix: the rest is not missed
        dropped={k: v for k, v in tlog.dropped.items() if k != "GPS_RAW_INT"},
        stride=dict(tlog.stride),
        seq_lost=lost, seq_expected=expected, end_s=float(clock.from_log_s(stats.duration_s)),
        local=local, setpoints=setpoints, clock=clock)

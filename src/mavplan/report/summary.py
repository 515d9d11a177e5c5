"""The flight summary as a JSON-ready dict (schema `mavplan.flight-report/1`)."""

from __future__ import annotations

import datetime as dt
from typing import Any

import numpy as np

from mavplan.report.flight import SEVERITY_WARNING, Flight

SCHEMA = "mavplan.flight-report/1"
FAILSAFE_STATES = ("MAV_STATE_CRITICAL", "MAV_STATE_EMERGENCY")
SEVERITY_NAMES = ("EMERGENCY", "ALERT", "CRITICAL", "ERROR", "WARNING", "NOTICE", "INFO",
                  "DEBUG")


def armed_intervals(flight: Flight) -> list[tuple[float, float]]:
    """(start_s, end_s) of each armed period; an open one ends at the end of the log."""
    out, start = [], None
    for t, armed in flight.arming:
        if armed and start is None:
            start = t
        elif not armed and start is not None:
            out.append((start, t))
            start = None
    if start is not None:
        out.append((start, flight.end_s))
    return out


def mode_spans(flight: Flight) -> list[tuple[float, float, str]]:
    """(start_s, end_s, mode) for each mode period."""
    ends = [t for t, _ in flight.modes[1:]] + [flight.end_s]
    return [(t, end, mode) for (t, mode), end in zip(flight.modes, ends)]


def _in_intervals(t: np.ndarray, intervals: list[tuple[float, float]]) -> np.ndarray:
    mask = np.zeros(t.shape, dtype=bool)
    for a, b in intervals:
        mask |= (t >= a) & (t <= b)
    return mask


def flight_figures(flight: Flight) -> dict[str, Any]:
    """Distance (horizontal path length while armed, or over the whole log if never armed),
    max horizontal/vertical speed and relative altitude, armed time."""
    track = flight.track
    armed = armed_intervals(flight)
    mask = _in_intervals(track.t_s, armed) if armed else np.ones(track.t_s.shape, dtype=bool)
    pos = track.position_ned_m[mask]
    steps = np.diff(pos[:, :2], axis=0) if len(pos) > 1 else np.zeros((0, 2))
    speed = np.hypot(track.velocity_ned_m_s[:, 0], track.velocity_ned_m_s[:, 1])
    has = track.t_s.size > 0
    return {
        "track_source": track.source,
        "track_samples": int(track.t_s.size),
        "origin": (None if track.origin is None else
                   dict(zip(("lat_deg", "lon_deg", "alt_m"), track.origin))),
        "distance_m": float(np.hypot(steps[:, 0], steps[:, 1]).sum()),
        "distance_scope": "armed" if armed else "whole log",
        "max_ground_speed_m_s": float(speed.max()) if has else 0.0,
        "max_vertical_speed_m_s": float(np.abs(track.velocity_ned_m_s[:, 2]).max()) if has
        else 0.0,
        "max_altitude_rel_m": float(track.altitude_rel_m.max()) if has else 0.0,
        "min_altitude_rel_m": float(track.altitude_rel_m.min()) if has else 0.0,
        "max_distance_from_origin_m": float(np.hypot(track.position_ned_m[:, 0],
                                                     track.position_ned_m[:, 1]).max())
        if has else 0.0,
        "armed_time_s": float(sum(b - a for a, b in armed)),
    }


def link_figures(flight: Flight) -> dict[str, Any]:
    s = flight.stats
    gaps = flight.telemetry_gaps
    return {
        "records": s.records, "good_packets": s.good, "bad_crc": s.bad_crc,
        "bad_crc_by_msgid": {str(k): v for k, v in s.bad_crc_by_msgid.items()},
        "unknown_msgid": s.unknown_msgid, "garbage_bytes": s.garbage_bytes,
        "truncated_tail_bytes": s.truncated_tail_bytes, "backward_jumps": s.backward_jumps,
        "largest_backward_jump_s": s.largest_backward_jump_us * 1e-6,
        "mavlink1": s.mavlink1, "mavlink2": s.mavlink2, "signed": s.signed,
        "telemetry_gaps": [{"t_s": t, "length_s": g} for t, g in gaps],
        "telemetry_gap_count": flight.telemetry_gap_count,
        "max_gap_s": flight.max_gap_s,
        "seq_lost": flight.seq_lost,
        "seq_loss_pct": 100.0 * flight.seq_lost / flight.seq_expected if flight.seq_expected
        else 0.0,
    }


def summarise(flight: Flight, source: str) -> dict[str, Any]:
    """Everything `mavplan report --json` prints, except plan comparison and file names."""
    try:
        start_utc: str | None = dt.datetime.fromtimestamp(
            flight.start_time_us * 1e-6, dt.timezone.utc).isoformat(timespec="seconds")
    except (OverflowError, ValueError, OSError):  # timestamps that are not Unix times
        start_utc = None
    modes_seen: list[str] = []
    for _, mode in flight.modes:
        if mode not in modes_seen:
            modes_seen.append(mode)
    failsafes = [{"t_s": t, "what": text} for t, _, text in flight.statustext
                 if "failsafe" in text.lower()]
    failsafes += [{"t_s": t, "what": f"system status {state}"}
                  for t, state in flight.system_status if state in FAILSAFE_STATES]
    failsafes.sort(key=lambda f: f["t_s"])
    return {
        "schema": SCHEMA,
        "tlog": source,
        "start_utc": start_utc,
        "duration_s": flight.end_s,
        "log_duration_s": flight.stats.duration_s,
        "clock": flight.clock.summary(),
        "vehicle": {"sysid": flight.sysid, "compid": flight.compid,
                    "type": flight.vehicle_type, "autopilot": flight.autopilot},
        "flight": flight_figures(flight),
        "modes": [{"t_s": a, "duration_s": b - a, "mode": m} for a, b, m in mode_spans(flight)],
        "modes_seen": modes_seen,
        "arming": [{"t_s": t, "armed": bool(a)} for t, a in flight.arming],
        "mission": {"items_reached": [{"t_s": t, "seq": s} for t, s in flight.mission_reached],
                    "reached_count": len(flight.mission_reached),
                    "source": flight.mission_reached_source},
        "failsafes": failsafes,
        "warnings": [{"t_s": t, "severity": SEVERITY_NAMES[sev] if sev < 8 else str(sev),
                      "text": text} for t, sev, text in flight.statustext
                     if sev <= SEVERITY_WARNING],
        "link": link_figures(flight),
        # a log longer than the report keeps at full rate (flight.MAX_SAMPLES a type):
        # every Nth sample of these types, and records of capped event types not kept
        "kept": {"decimated_every": dict(flight.stride or {}),
                 "not_kept": dict(flight.dropped or {})},
        "message_counts": dict(sorted(flight.stats.counts.items())),
    }

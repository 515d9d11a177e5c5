"""The Markdown summary written beside the plots."""

from __future__ import annotations

from typing import Any

MAX_ROWS = 40
MAX_EVENTS_TEXT = "100 000"   # report.flight.MAX_EVENTS


def format_number(value: float | None, spec: str) -> str:
    """`value` formatted with `spec`, or "n/a" where JSON made an unknown (NaN) a None."""
    return "n/a" if value is None else format(value, spec)


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    shown = rows[:MAX_ROWS]
    out += ["| " + " | ".join(r) + " |" for r in shown]
    if len(rows) > MAX_ROWS:
        out.append(f"| … {len(rows) - MAX_ROWS} more |" + " |" * (len(header) - 1))
    return out


def render_markdown(report: dict[str, Any]) -> str:
    v, f, link = report["vehicle"], report["flight"], report["link"]
    lines = [f"# Flight report: {report['tlog']}", ""]
    lines += [f"- Vehicle: {v['type']} / {v['autopilot']} (system {v['sysid']}, "
              f"component {v['compid']})",
              f"- Start: {report['start_utc'] or 'unknown (not Unix times)'}; duration "
              f"{report['duration_s']:.1f} s; armed {f['armed_time_s']:.1f} s",
              f"- Times are on the {report['clock']['text']}"
              + (f" (the log's own timestamps span {report['log_duration_s']:.1f} s)"
                 if report['clock']['source'] == 'vehicle'
                 and abs(report['clock']['rate'] - 1.0) > 1e-3 else ""),
              f"- Distance flown ({f['distance_scope']}): {f['distance_m']:.1f} m; "
              f"max ground speed {f['max_ground_speed_m_s']:.2f} m/s; max vertical speed "
              f"{f['max_vertical_speed_m_s']:.2f} m/s",
              f"- Altitude above home: max {f['max_altitude_rel_m']:.1f} m, min "
              f"{f['min_altitude_rel_m']:.1f} m; farthest {f['max_distance_from_origin_m']:.1f} m"
              f" from the origin (track from {f['track_source']}, {f['track_samples']} samples)",
              f"- Modes seen: {', '.join(report['modes_seen']) or 'none'}",
              *[f"- A long log: 1 in {every} {name} samples kept (figures and plots from "
                f"those)" for name, every in report.get("kept", {}).get("decimated_every",
                                                                       {}).items()],
              *[f"- {count} {name} messages beyond the first {MAX_EVENTS_TEXT} not kept"
                for name, count in report.get("kept", {}).get("not_kept", {}).items()],
              f"- Mission items reached: {report['mission']['reached_count']}"
              + (f" (from {report['mission']['source']})"
                 if report["mission"].get("source") not in (None, "none") else ""), ""]
    for title, key in (("Track", "track"), ("Altitude and speed", "altitude_speed"),
                       ("Flight modes", "modes"), ("Planned against flown", "plan_track"),
                       ("Tracking error", "tracking_error"), ("Waypoint miss distance",
                                                              "waypoint_miss"),
                       ("Acceleration against the plan", "acceleration")):
        if key in report.get("files", {}):
            lines += [f"![{title}]({report['files'][key]})", ""]
    lines += ["## Flight-mode timeline", ""]
    lines += _table(["t [s]", "mode", "duration [s]"],
                    [[f"{m['t_s']:.1f}", m["mode"], f"{m['duration_s']:.1f}"]
                     for m in report["modes"]])
    lines += ["", "## Arming", ""]
    lines += _table(["t [s]", "state"], [[f"{a['t_s']:.1f}", "armed" if a["armed"] else
                                          "disarmed"] for a in report["arming"]])
    lines += ["", "## Failsafes", ""]
    lines += (_table(["t [s]", "what"], [[f"{x['t_s']:.1f}", x["what"]]
                                         for x in report["failsafes"]])
              if report["failsafes"] else ["None reported."])
    lines += ["", "## Warnings (STATUSTEXT, severity WARNING or worse)", ""]
    lines += (_table(["t [s]", "severity", "text"],
                     [[f"{w['t_s']:.1f}", w["severity"], w["text"].replace("|", "/")]
                      for w in report["warnings"]]) if report["warnings"] else ["None."])
    lines += ["", "## Link quality", "",
              f"- Packets: {link['good_packets']} good of {link['records']} records "
              f"(MAVLink 1: {link['mavlink1']}, MAVLink 2: {link['mavlink2']}, signed "
              f"{link['signed']})",
              f"- Bad CRC: {link['bad_crc']} {link['bad_crc_by_msgid'] or ''}; unknown msgid "
              f"{link['unknown_msgid']}; garbage {link['garbage_bytes']} bytes; truncated tail "
              f"{link['truncated_tail_bytes']} bytes; timestamps back {link['backward_jumps']}×",
              f"- Vehicle telemetry gaps > 1 s: {link['telemetry_gap_count']} (longest "
              f"{link['max_gap_s']:.2f} s); sequence-number loss {link['seq_lost']} packets "
              f"({link['seq_loss_pct']:.2f} %)"]
    plan = report.get("plan")
    if plan:
        lines += ["", "## Against the plan", "",
                  f"- Plan {plan['name']}: {format_number(plan['duration_s'], '.1f')} s, aligned "
                  f"at {format_number(plan['t0_s'], '.2f')} s ({plan['alignment']})",
                  f"- Tracking error: RMS {format_number(plan['rms_tracking_error_m'], '.2f')} m, "
                  f"max {format_number(plan['max_tracking_error_m'], '.2f')} m",
                  "- Miss distance per waypoint [m]: " + ", ".join(
                      format_number(m, ".2f") for m in plan["waypoint_miss_m"])]
        lines += [f"- Warning: {w}" for w in plan.get("warnings", ())]
        if plan.get("fences"):
            lines += ["", "Closest approach of the flown track to each fence (negative: inside "
                      "an exclusion zone or outside an inclusion zone):", ""]
            lines += _table(["fence", "flown clearance [m]", "certified [m]", "required [m]",
                             "at plan time [s]"],
                            [[f"{'' if f['kind'] == 'ceiling' else ('inclusion ' if f['inclusion'] else 'exclusion ')}"
                              f"{f['kind']} {f['fence']}",
                              format_number(f["flown_clearance_m"], ".2f"),
                              format_number(f["certified_clearance_m"], ".2f"),
                              format_number(f["required_m"], ".2f"),
                              format_number(f["at_plan_time_s"], ".1f")] for f in plan["fences"]])
    return "\n".join(lines) + "\n"

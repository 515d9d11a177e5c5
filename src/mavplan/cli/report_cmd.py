"""`mavplan report TLOG [--plan PLAN] [-o DIR] [--json]`: summary, plots, Markdown, JSON."""

from __future__ import annotations

import argparse
import json
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "report", help="summarise a flight from its tlog, with plots",
        description="Summarise any flight from its tlog: vehicle, duration, distance, speed, "
                    "altitude, flight modes, arming, mission progress, failsafes, warnings and "
                    "link quality; PNG plots and a Markdown summary; with --plan, the flown "
                    "track against the plan (tracking error, waypoint miss distance, "
                    "acceleration).")
    parser.add_argument("tlog", help="tlog file")
    parser.add_argument("--plan", metavar="PLAN", help="plan file (.mavplan.json) to compare")
    parser.add_argument("-o", "--output", metavar="DIR",
                        help="output folder (default: ./<tlog name>_report)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--geojson", action="store_true",
                        help="also write the flown track as GeoJSON (track.geojson, RFC 7946: "
                             "QGIS, geojson.io) into the output folder")
    parser.add_argument("--dialect", default="ardupilotmega", help="pymavlink dialect")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    # matplotlib and pymavlink load here, not when `mavplan` starts
    from mavplan.report.build import build_report, default_output_dir
    from mavplan.report.markdown import format_number

    out = args.output or default_output_dir(args.tlog)
    report = build_report(args.tlog, out, args.plan, args.dialect, not args.no_plots,
                          geojson=args.geojson)
    for warning in (report.get("plan") or {}).get("warnings", ()):
        print(f"mavplan: warning: {args.plan}: {warning}", file=sys.stderr)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    if args.quiet:
        return 0
    f, v = report["flight"], report["vehicle"]
    print(f"{v['type']} / {v['autopilot']} sysid {v['sysid']}: {report['duration_s']:.1f} s, "
          f"{f['distance_m']:.0f} m flown, max {f['max_ground_speed_m_s']:.1f} m/s, "
          f"max {f['max_altitude_rel_m']:.1f} m above home")
    print(f"times on the {report['clock']['text']}")
    print(f"modes: {' -> '.join(m['mode'] for m in report['modes']) or 'none'}")
    link = report["link"]
    print(f"packets {link['good_packets']} good, {link['bad_crc']} bad CRC, "
          f"{link['telemetry_gap_count']} telemetry gaps > 1 s")
    if report.get("plan"):
        p = report["plan"]
        print(f"plan {p['name']}: tracking error RMS "
              f"{format_number(p['rms_tracking_error_m'], '.2f')} m, "
              f"max {format_number(p['max_tracking_error_m'], '.2f')} m")
        for fence in p.get("fences", ()):
            print(f"  fence {fence['kind']} {fence['fence']}: flown clearance "
                  f"{format_number(fence['flown_clearance_m'], '.2f')} m (certified "
                  f"{format_number(fence['certified_clearance_m'], '.2f')} m, required "
                  f"{format_number(fence['required_m'], '.2f')} m)")
    print(f"report written to {out}/summary.md")
    return 0

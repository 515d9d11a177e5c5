"""`mavplan export PLAN [--csv FILE [--rate HZ]] [--geojson FILE] [--kml FILE]`."""

from __future__ import annotations

import argparse
import io
from pathlib import Path

from mavplan.cli.numbers import Number
from mavplan.errors import InputError

CSV_HEADER = "t,x,y,z,vx,vy,vz,ax,ay,az,yaw"
CSV_DECIMALS = 6   # 1 µs, 1 µm, 1 µm/s, 1 µm/s², 1 µrad: finer than any vehicle flies
CSV_SUFFIXES = (".csv",)
SUFFIXES = {"--csv": CSV_SUFFIXES, "--geojson": (".geojson", ".json"), "--kml": (".kml",)}
FORMAT_NAMES = {"--csv": "CSV", "--geojson": "GeoJSON", "--kml": "KML"}
MAX_ROWS = 10_000_000   # ~2 GB of CSV
RATE_HZ = Number(0, 10_000, low_open=True, unit="Hz")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "export", help="export a plan's setpoints as CSV, or the plan as GeoJSON / KML",
        description=(
            "Sample a plan file and write its setpoints as CSV with the header "
            f"{CSV_HEADER}: time from the plan start (s), position x, y, z = north, east, "
            "down (m from home), velocity (m/s) and acceleration (m/s²) in the same NED "
            "axes, and yaw (rad, 0 = north, clockwise, wrapped to [-pi, pi)), each with "
            f"{CSV_DECIMALS} decimals. The last row is the plan's end. --geojson and --kml "
            "write the plan for a map (QGIS, Google Earth): its trajectory, home, waypoints "
            "and fences in WGS-84, altitudes above mean sea level. Files are written "
            "atomically, all or none."),
    )
    parser.add_argument("plan", metavar="PLAN", type=Path, help="plan file (from mavplan compile)")
    parser.add_argument("--csv", metavar="FILE.csv", type=Path,
                        help="CSV file to write (its name ends in .csv)")
    parser.add_argument("--geojson", metavar="FILE.geojson", type=Path,
                        help="GeoJSON file to write (RFC 7946 FeatureCollection; its name "
                             "ends in .geojson or .json)")
    parser.add_argument("--kml", metavar="FILE.kml", type=Path,
                        help="KML 2.2 file to write (its name ends in .kml)")
    parser.add_argument("--rate", metavar="HZ", type=RATE_HZ, default=None,
                        help=f"sample rate in Hz, {RATE_HZ.text} (default: the plan's stream "
                             "rate)")
    parser.set_defaults(func=run)


def plan_csv(plan, rate_hz: float | None = None) -> str:
    """The CSV text of `plan` sampled at `rate_hz` (default: the plan's stream rate)."""
    import numpy as np

    s = plan.sample(rate_hz)
    table = np.column_stack([s.time_s, s.position_ned_m, s.velocity_ned_m_s,
                             s.acceleration_ned_m_s2, s.yaw_rad])
    # + 0.0: a value that rounds to zero from below is written 0, not -0
    table = np.round(table, CSV_DECIMALS) + 0.0
    out = io.StringIO()
    np.savetxt(out, table, fmt=f"%.{CSV_DECIMALS}f", delimiter=",", header=CSV_HEADER,
               comments="")
    return out.getvalue()


def run(args: argparse.Namespace) -> int:
    from mavplan.fileio import Output, check_outputs, write_outputs
    from mavplan.plan import load_plan

    wanted = [(option, path) for option, path in (("--csv", args.csv),
                                                  ("--geojson", args.geojson),
                                                  ("--kml", args.kml)) if path is not None]
    if not wanted:
        raise InputError(None, "nothing to export: give --csv, --geojson or --kml")
    outputs = {option: Output(path, option) for option, path in wanted}
    check_outputs(list(outputs.values()), [args.plan])
    for option, path in wanted:   # `--csv x.kml` would be CSV in disguise
        suffixes = SUFFIXES[option]
        if path.suffix.lower() not in suffixes:
            raise InputError(path, f"the file name must end in {' or '.join(suffixes)}: "
                             f"what is written is {FORMAT_NAMES[option]}", item=option)
    plan = load_plan(args.plan)
    files: list[tuple[Output, str]] = []
    said = []
    if args.csv is not None:
        rows = plan.duration_s * (args.rate or plan.stream_rate_hz)
        if rows > MAX_ROWS:   # memory and time grow with it: refuse rather than hang
            raise InputError(args.plan, f"{rows:.3g} setpoints at {args.rate or plan.stream_rate_hz:g} Hz "
                                        f"exceed {MAX_ROWS:,} rows: lower --rate", item="--rate")
        text = plan_csv(plan, args.rate)
        files.append((outputs["--csv"], text))
        said.append(f"wrote {args.csv} ({text.count(chr(10)) - 1} setpoints at "
                    f"{args.rate or plan.stream_rate_hz:g} Hz, {plan.duration_s:.2f} s)")
    if args.geojson is not None or args.kml is not None:
        from mavplan.geo_formats import to_geojson, to_kml
        from mavplan.plan_geo import plan_features

        features = plan_features(plan)
        what = (f"{features.track.shape[0]} track points, {len(features.points) - 1} "
                f"waypoints, {len(features.fences)} fences")
        for option, path, writer in (("--geojson", args.geojson, to_geojson),
                                     ("--kml", args.kml, to_kml)):
            if path is not None:
                files.append((outputs[option], writer(features)))
                said.append(f"wrote {path} ({what})")
    write_outputs(files, [args.plan])
    if not args.quiet:
        for line in said:
            print(line)
    return 0

"""`mavplan export PLAN --csv FILE [--rate HZ]`."""

from __future__ import annotations

import argparse
import io
from pathlib import Path

from mavplan.cli.numbers import Number
from mavplan.errors import InputError

CSV_HEADER = "t,x,y,z,vx,vy,vz,ax,ay,az,yaw"
CSV_DECIMALS = 6   # 1 µs, 1 µm, 1 µm/s, 1 µm/s², 1 µrad: finer than any vehicle flies
CSV_SUFFIXES = (".csv",)
MAX_ROWS = 10_000_000   # ~2 GB of CSV
RATE_HZ = Number(0, 10_000, low_open=True, unit="Hz")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "export", help="export a plan's setpoints as CSV",
        description=(
            "Sample a plan file and write its setpoints as CSV with the header "
            f"{CSV_HEADER}: time from the plan start (s), position x, y, z = north, east, "
            "down (m from home), velocity (m/s) and acceleration (m/s²) in the same NED "
            "axes, and yaw (rad, 0 = north, clockwise, wrapped to [-pi, pi)), each with "
            f"{CSV_DECIMALS} decimals. The last row is the plan's end. The file (.csv) is "
            "written atomically."),
    )
    parser.add_argument("plan", metavar="PLAN", type=Path, help="plan file (from mavplan compile)")
    parser.add_argument("--csv", metavar="FILE.csv", type=Path, required=True,
                        help="CSV file to write (its name ends in .csv)")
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

    output = Output(args.csv, "--csv")
    check_outputs([output], [args.plan])
    if args.csv.suffix.lower() not in CSV_SUFFIXES:   # `--csv x.kml` would be CSV in disguise
        raise InputError(args.csv, f"the file name must end in {' or '.join(CSV_SUFFIXES)}: "
                         "what is written is CSV", item="--csv")
    plan = load_plan(args.plan)
    rows = plan.duration_s * (args.rate or plan.stream_rate_hz)
    if rows > MAX_ROWS:   # memory and time grow with it: refuse rather than hang
        raise InputError(args.plan, f"{rows:.3g} setpoints at {args.rate or plan.stream_rate_hz:g} Hz "
                                    f"exceed {MAX_ROWS:,} rows: lower --rate", item="--rate")
    text = plan_csv(plan, args.rate)
    write_outputs([(output, text)], [args.plan])
    rows = text.count("\n") - 1
    if not args.quiet:
        print(f"wrote {args.csv} ({rows} setpoints at {args.rate or plan.stream_rate_hz:g} Hz, "
              f"{plan.duration_s:.2f} s)")
    return 0

"""`mavplan export PLAN --csv FILE [--rate HZ]`."""

from __future__ import annotations

import argparse
import io
import math
from pathlib import Path

from mavplan.errors import InputError

CSV_HEADER = "t,x,y,z,vx,vy,vz,ax,ay,az,yaw"
MAX_ROWS = 10_000_000   # ~2 GB of CSV


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "export", help="export a plan's setpoints as CSV",
        description=(
            "Sample a plan file and write its setpoints as CSV with the header "
            f"{CSV_HEADER}: time from the plan start (s), position x, y, z = north, east, "
            "down (m from home), velocity (m/s) and acceleration (m/s²) in the same NED "
            "axes, and yaw (rad, 0 = north, clockwise, wrapped to [-pi, pi)). The last row "
            "is the plan's end. The file is written atomically."),
    )
    parser.add_argument("plan", metavar="PLAN", type=Path, help="plan file (from mavplan compile)")
    parser.add_argument("--csv", metavar="FILE", type=Path, required=True, help="CSV file to write")
    parser.add_argument("--rate", metavar="HZ", type=float, default=None,
                        help="sample rate in Hz (default: the plan's stream rate)")
    parser.set_defaults(func=run)


def plan_csv(plan, rate_hz: float | None = None) -> str:
    """The CSV text of `plan` sampled at `rate_hz` (default: the plan's stream rate)."""
    import numpy as np

    s = plan.sample(rate_hz)
    table = np.column_stack([s.time_s, s.position_ned_m, s.velocity_ned_m_s,
                             s.acceleration_ned_m_s2, s.yaw_rad])
    out = io.StringIO()
    np.savetxt(out, table, fmt="%.17g", delimiter=",", header=CSV_HEADER, comments="")
    return out.getvalue()


def run(args: argparse.Namespace) -> int:
    from mavplan.cli.compile_cmd import check_output_path
    from mavplan.fileio import write_atomic
    from mavplan.plan import load_plan

    if args.rate is not None and not (math.isfinite(args.rate) and 0 < args.rate <= 10_000):
        raise InputError(None, f"must be a rate in Hz in (0, 10000], not {args.rate:g}", item="--rate")
    check_output_path(args.csv, "--csv")
    plan = load_plan(args.plan)
    rows = plan.duration_s * (args.rate or plan.stream_rate_hz)
    if rows > MAX_ROWS:   # memory and time grow with it: refuse rather than hang
        raise InputError(args.plan, f"{rows:.3g} setpoints at {args.rate or plan.stream_rate_hz:g} Hz "
                                    f"exceed {MAX_ROWS:,} rows: lower --rate", item="--rate")
    text = plan_csv(plan, args.rate)
    try:
        write_atomic(args.csv, text)
    except OSError as error:
        raise InputError(args.csv, f"cannot write: {error.strerror or error}", item="--csv") from None
    rows = text.count("\n") - 1
    print(f"wrote {args.csv} ({rows} setpoints at {args.rate or plan.stream_rate_hz:g} Hz, "
          f"{plan.duration_s:.2f} s)")
    return 0

"""`mavplan demo`: compile, simulate, upload, fly, record and plot the paper's mission."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mavplan.errors import InputError


def _wind(text: str) -> tuple[float, float, float]:
    try:
        parts = [float(p) for p in text.split(",")]
    except ValueError:
        parts = []
    if len(parts) not in (2, 3):
        raise argparse.ArgumentTypeError("expected VN,VE or VN,VE,VD in m/s")
    return (parts[0], parts[1], parts[2] if len(parts) == 3 else 0.0)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo", help="fly the paper's three-section mission in the built-in simulator",
        description="Start the built-in simulator (python -m sitl) as a child process, compile "
                    "missions/paper_three_sections.yaml, upload it, fly it by streaming "
                    "setpoints, record the tlog, and write the summary and a plot of the "
                    "planned against the flown path. The simulator is stopped at the end.")
    parser.add_argument("--speed", type=float, default=5.0, metavar="K",
                        help="simulator speed: K times faster than real time (default 5)")
    parser.add_argument("--out", type=Path, default=Path("demo-output"), metavar="DIR",
                        help="output folder (default ./demo-output)")
    parser.add_argument("--mission", type=Path, default=None, metavar="FILE",
                        help="another mission file to fly instead of the paper's")
    parser.add_argument("--mode", choices=("reference", "guidance"), default="reference",
                        help="setpoint mode (see `mavplan fly`)")
    parser.add_argument("--wind", type=_wind, default=None, metavar="VN,VE[,VD]",
                        help="steady wind in the simulator, m/s NED")
    parser.add_argument("--gusts", type=float, default=0.0, metavar="W20",
                        help="Dryden turbulence intensity in the simulator, m/s")
    parser.add_argument("--quiet", action="store_true", help="no live progress line")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mavplan.cli.fly_cmd import ProgressPrinter
    from mavplan.demo import format_figures, run_demo

    if not args.speed > 0:
        raise InputError(None, f"--speed must be > 0, got {args.speed:g}")
    printer = ProgressPrinter(sys.stderr, args.quiet)
    try:
        result = run_demo(args.out, speed=args.speed, mission_path=args.mission, mode=args.mode,
                          wind_ned_m_s=args.wind, gusts_m_s=args.gusts,
                          progress=printer.progress, events=printer.event)
    finally:
        printer.finish()
    for line in result.summary.lines():
        print(line)
    print(f"  plan: {result.plan_path}")
    print(f"  summary: {result.summary_path} (and .json)")
    print(f"  plot: {result.plot_path}")
    print(f"  {format_figures(result.summary)}")
    return 0 if result.summary.completed else 1

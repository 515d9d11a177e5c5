"""`mavplan demo`: compile, simulate, upload, fly, record and plot the paper's mission."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mavplan.cli.numbers import Number, NumberList

# The simulator's own ranges (sitl/cli.py), checked here before it is started.
SPEED = Number(0, 1000, low_open=True, unit="x")
WIND_COMPONENT_M_S = Number(-50, 50, unit="m/s")
WIND = NumberList(("VN", "VE", "VD"), (WIND_COMPONENT_M_S,) * 3, defaults=(0.0,))
GUSTS_M_S = Number(0, 100, high_open=True, unit="m/s")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "demo", help="fly the paper's three-section mission in the built-in simulator",
        description="Start the built-in simulator (python -m sitl) as a child process, compile "
                    "missions/paper_three_sections.yaml, upload it, fly it by streaming "
                    "setpoints, record the tlog, and write the summary and a plot of the "
                    "planned against the flown path. The simulator is stopped at the end.")
    parser.add_argument("--speed", type=SPEED, default=5.0, metavar="K",
                        help=f"simulator speed: K times faster than real time, {SPEED.text} "
                             "(default 5)")
    parser.add_argument("--out", type=Path, default=Path("demo-output"), metavar="DIR",
                        help="output folder (default ./demo-output)")
    parser.add_argument("--mission", type=Path, default=None, metavar="FILE",
                        help="another mission file to fly instead of the paper's")
    parser.add_argument("--mode", choices=("reference", "guidance"), default="reference",
                        help="setpoint mode (see `mavplan fly`)")
    parser.add_argument("--wind", type=WIND, default=None, metavar="VN,VE[,VD]",
                        help=f"steady wind in the simulator, m/s NED, each in "
                             f"{WIND_COMPONENT_M_S.text}")
    parser.add_argument("--gusts", type=GUSTS_M_S, default=0.0, metavar="W20",
                        help=f"Dryden turbulence intensity in the simulator, {GUSTS_M_S.text}")
    parser.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4",
                        help="simulator personality: PX4 (default) or ArduPilot Copter")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mavplan.cli.progress import FlightDisplay
    from mavplan.demo import format_figures, run_demo

    display = FlightDisplay(sys.stderr, enabled=not args.quiet)
    try:
        result = run_demo(args.out, speed=args.speed, mission_path=args.mission, mode=args.mode,
                          wind_ned_m_s=args.wind, gusts_m_s=args.gusts,
                          progress=display.progress, events=display.event,
                          autopilot=args.autopilot)
    finally:
        display.close()
    if not (args.quiet and result.summary.completed):
        for line in result.summary.lines():
            print(line)
        print(f"  plan: {result.plan_path}")
        print(f"  summary: {result.summary_path} (and .json)")
        print(f"  plot: {result.plot_path}")
        print(f"  {format_figures(result.summary)}")
    return 0 if result.summary.completed else 1

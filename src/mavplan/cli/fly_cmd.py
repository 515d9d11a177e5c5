"""`mavplan fly PLAN`: take off, stream the plan's setpoints, end as the mission says."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from mavplan.cli.numbers import Number

LINK_TIMEOUT_S = Number(0, 600, low_open=True, unit="s")
REPLAN_THRESHOLD_M = Number(0, 1000, low_open=True, unit="m")


def register(subparsers: argparse._SubParsersAction) -> None:
    from mavplan.link.options import TIMEOUT_S, add_link_arguments
    parser = subparsers.add_parser(
        "fly", help="fly a compiled plan by streaming setpoints (PX4 OFFBOARD / ArduPilot GUIDED)",
        description="Arm, take off to the plan's first altitude, stream the plan's setpoints "
                    "(position, velocity, acceleration, yaw) at its rate on the vehicle's "
                    "clock, and end with hold, land or RTL as the mission says. Ctrl-C stops "
                    "streaming and commands hold. Every packet is recorded in a tlog.")
    parser.add_argument("plan", help="compiled plan (.json from `mavplan compile`) or a mission "
                                     "file (.yaml, .plan, .waypoints), compiled first; or a "
                                     "compiled fleet (FLEET.mavplan.json): every vehicle "
                                     "over one connection")
    parser.add_argument("--mode", choices=("reference", "guidance"), default="reference",
                        help="reference: stream the quintic's p/v/a (default); guidance: close "
                             "the loop with the plan's optimal law and re-plan on deviation")
    parser.add_argument("--tlog", type=Path, default=None, metavar="FILE",
                        help="tlog to record (default flight-YYYYMMDD-HHMMSS.tlog here)")
    parser.add_argument("--force", action="store_true",
                        help="fly even if the vehicle is unhealthy, away from home or busy")
    parser.add_argument("--no-retime", action="store_true",
                        help="fly the plan at its own timing even where it is faster than the "
                             "vehicle's speed, acceleration or tilt limits (PX4 MPC_*, "
                             "ArduPilot WPNAV_*/ANGLE_MAX): only warn. By default the plan is "
                             "slowed down uniformly (same path) to fly within 90 %% of them")
    parser.add_argument("--link-timeout", type=LINK_TIMEOUT_S, default=3.0, metavar="S",
                        help="seconds, from when the vehicle fell silent, to wait for it to "
                             "be heard again before reporting the link lost; also the longest "
                             "silence tolerated in take-off and streaming (3). Streaming stops "
                             "for good after the vehicle's own setpoint timeout (PX4 "
                             "COM_OF_LOSS_T, ArduPilot GUID_TIMEOUT) when that is shorter; "
                             f"{LINK_TIMEOUT_S.text}")
    parser.add_argument("--no-lead", action="store_true",
                        help="compute setpoints for the vehicle's time now, not ahead by the "
                             "link delay measured with TIMESYNC")
    parser.add_argument("--replan-threshold", type=REPLAN_THRESHOLD_M, default=0.5, metavar="M",
                        help="guidance mode: deviation that triggers a re-plan, "
                             f"{REPLAN_THRESHOLD_M.text} (0.5 m)")
    parser.add_argument("--no-wait-landed", action="store_true",
                        help="end (and stop recording) once LAND or RTL is commanded; by "
                             "default fly waits until the vehicle has landed and disarmed "
                             "(at most the way home and down at slow speeds plus 30 s)")
    parser.add_argument("--json", action="store_true",
                        help="print the flight summary as JSON (the same figures) instead "
                             "of text")
    add_link_arguments(parser)
    # the older name of --timeout, still accepted
    parser.add_argument("--connect-timeout", type=TIMEOUT_S, dest="timeout",
                        default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    parser.set_defaults(func=run)


def load_flyable(path: str | Path) -> Any:
    """A Plan from a compiled plan file, or compiled from a mission file
    (mavplan.file_kinds tells them apart)."""
    from mavplan.file_kinds import is_mission_kind, kind_of_file
    path = Path(path)
    if is_mission_kind(kind_of_file(path)):   # InputError for what is absent or unknown
        from mavplan.compiler import compile_mission
        from mavplan.mission import load_mission
        return compile_mission(load_mission(path))
    from mavplan.plan import load_plan
    return load_plan(path)


def default_tlog_path() -> Path:
    return Path(time.strftime("flight-%Y%m%d-%H%M%S.tlog"))


def run(args: argparse.Namespace) -> int:
    from mavplan.cli.progress import FlightDisplay
    from mavplan.fileio import Output, check_outputs
    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.flyable import check_flyable
    from mavplan.link.options import session_from_args

    from mavplan.cli.fleet_input import fleet_from_file

    tlog = args.tlog or default_tlog_path()
    check_outputs([Output(tlog, "--tlog", new_only=True)], [args.plan, args.signing_key])
    fleet = fleet_from_file(args.plan)
    if fleet is not None:
        return run_fleet(args, fleet, tlog)
    plan = load_flyable(args.plan)
    check_flyable(plan, args.plan)
    session = session_from_args(args)   # a bad URL or key is an input error before connecting
    display = FlightDisplay(sys.stderr, enabled=not args.quiet)
    options = FlyOptions(mode=args.mode, force=args.force, retime=not args.no_retime,
                         link_timeout_s=args.link_timeout, connect_timeout_s=args.timeout,
                         replan_threshold_m=args.replan_threshold, tlog_path=tlog,
                         latency_lead=not args.no_lead, wait_landed=not args.no_wait_landed,
                         progress=display.progress, events=display.event)
    with session:
        try:
            summary = fly_plan(session, plan, options)
        finally:
            display.close()
    return print_flight_summary(summary, json_output=args.json, quiet=args.quiet)


def run_fleet(args: argparse.Namespace, fleet: Any, tlog: Path) -> int:
    """`mavplan fly FLEET.mavplan.json` (or a fleet file): every vehicle of the fleet over one
    connection."""
    from mavplan.cli.progress import FlightDisplay
    from mavplan.link.fleet_flight import fly_fleet
    from mavplan.link.fly import FlyOptions
    from mavplan.link.options import connection_from_args

    connection = connection_from_args(args)   # a bad URL or key is an input error first
    display = FlightDisplay(sys.stderr, enabled=not args.quiet)
    options = FlyOptions(mode=args.mode, force=args.force, link_timeout_s=args.link_timeout,
                         connect_timeout_s=args.timeout,
                         replan_threshold_m=args.replan_threshold, tlog_path=tlog,
                         latency_lead=not args.no_lead, wait_landed=not args.no_wait_landed)
    with connection:
        try:
            summary = fly_fleet(connection, fleet, options, events=display.event)
        finally:
            display.close()
    return print_flight_summary(summary, json_output=args.json, quiet=args.quiet)


def print_flight_summary(summary: Any, *, json_output: bool = False,
                         quiet: bool = False) -> int:
    """Print a FlightSummary or FleetFlightSummary (its lines, or with `json_output` its JSON; with `quiet` only
    when the flight did not complete); exit status 0 completed, 130 Ctrl-C, 1 otherwise
    (the headline, one line on stderr)."""
    if json_output:
        print(summary.to_json())
    elif not (quiet and summary.completed):
        for line in summary.lines():
            print(line)
    if summary.completed:
        return 0
    print(f"mavplan: {summary.headline}", file=sys.stderr)
    return 130 if summary.outcome == "interrupted" else 1

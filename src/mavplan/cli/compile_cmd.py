"""`mavplan compile MISSION -o PLAN [--plot FILE.png] [--fence F.plan] [--corridor M]
[--corridor-vertical M] [--home LAT,LON,ALT] [--json]`."""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

from mavplan.cli.numbers import Number, NumberList

CORRIDOR_M = Number(0, 10_000, low_open=True, unit="m")
HOME = NumberList(("LAT", "LON", "ALT"), (Number(-90, 90, unit="deg"),
                                          Number(-180, 180, unit="deg"),
                                          Number(-1000, 10_000, unit="m AMSL")))


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "compile", help="compile a mission into a plan file and print its report",
        description=(
            "Compile a waypoint mission (.yaml native format, QGroundControl .plan, or "
            "QGC WPL 110 .waypoints/.txt) into a plan: C2 quintic segments whose speed, "
            "vertical speed, acceleration and tilt limits are verified exactly, with the "
            "closed-form optimal acceleration law per segment. Prints segments, duration, "
            "distance, energy, peaks against limits (with margins) and the items kept but "
            "not flown, the certified clearance to every fence and the worst corridor "
            "deviations, and what was repaired to meet them. Bad input: one line on stderr, exit status 2, nothing written."),
    )
    parser.add_argument("mission", metavar="MISSION", type=Path,
                        help="mission file to compile, or a fleet file (YAML with a "
                             "top-level 'fleet:' key; see the README)")
    parser.add_argument("-o", "--output", metavar="PLAN", type=Path, required=True,
                        help="plan file to write (versioned JSON, written atomically)")
    parser.add_argument("--plot", metavar="FILE.png", type=Path,
                        help="also draw the path (top view, altitude) and the speed, "
                             "acceleration and tilt profiles against their limits (PNG)")
    parser.add_argument("--fence", metavar="F.plan", type=Path,
                        help="take the geofence (and rally points) from this QGroundControl "
                             ".plan (geoFence version 1 or 2; its mission is not read), e.g. "
                             "for a .waypoints mission, which has none")
    parser.add_argument("--corridor", metavar="M", type=CORRIDOR_M,
                        help="corridor half-width in metres of every leg without its own "
                             "(default: the mission's, 10 m)")
    parser.add_argument("--corridor-vertical", metavar="M", type=CORRIDOR_M,
                        help="corridor half-height in metres of every leg without its own "
                             "(default: the mission's, 5 m)")
    parser.add_argument("--plot-corridors", action="store_true",
                        help="with --plot, also draw each leg's horizontal corridor")
    parser.add_argument("--home", type=HOME, default=None, metavar="LAT,LON,ALT",
                        help="home (degrees, metres AMSL) for a mission file that gives none "
                             "or gives no altitude, e.g. a WPL file without a home row or "
                             "with an all-zero one; a file's own complete home is never "
                             f"replaced ({HOME.text})")
    parser.add_argument("--json", action="store_true",
                        help="print the report as JSON (the same figures, unrounded, with "
                             "the certificate) instead of text")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mavplan.fleet.yaml_format import is_fleet_file
    if is_fleet_file(args.mission):   # a fleet: every mission, separation, schedule
        from mavplan.cli.compile_fleet import run_fleet
        return run_fleet(args)
    from mavplan.compiler import compile_mission, plan_report, plan_report_json
    from mavplan.mission.model import GeodeticPoint
    from mavplan.fileio import Output, check_outputs, write_outputs
    from mavplan.mission.fences import with_corridors
    from mavplan.mission.loader import load_mission
    from mavplan.plan import plan_to_json

    outputs = [Output(args.output, "-o")]
    if args.plot is not None:
        outputs.append(Output(args.plot, "--plot"))
    inputs = [args.mission] + ([args.fence] if args.fence is not None else [])
    check_outputs(outputs, inputs)   # before the work, so a typo costs nothing
    home = GeodeticPoint(*args.home) if args.home is not None else None
    mission = with_corridors(load_mission(args.mission, fence_path=args.fence, home=home),
                             args.corridor, args.corridor_vertical,
                             names=("--corridor", "--corridor-vertical"))
    plan = compile_mission(mission)
    files: list[tuple[Output, bytes | str]] = [(outputs[0], plan_to_json(plan))]
    if args.plot is not None:
        from mavplan.report.plan_plot import plan_figure_png
        files.append((outputs[1], plan_figure_png(plan, corridors=args.plot_corridors)))
    write_outputs(files, inputs)     # all or nothing
    wrote = f"wrote {args.output}" + (f" and {args.plot}" if args.plot else "")
    if args.json:
        data = plan_report_json(plan)
        data["plan_file"] = str(args.output)
        data["plot_file"] = str(args.plot) if args.plot is not None else None
        print(json.dumps(data, indent=2, allow_nan=False))
        logging.getLogger("mavplan.cli").info(wrote)
    elif not args.quiet:
        print(plan_report(plan))
        print(wrote)
    return 0

"""`mavplan compile MISSION -o PLAN [--plot FILE.png] [--fence F.plan] [--corridor M]
[--corridor-vertical M]`."""

from __future__ import annotations

import argparse
from pathlib import Path

from mavplan.errors import InputError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "compile", help="compile a mission into a plan file and print its report",
        description=(
            "Compile a waypoint mission (.yaml native format, QGroundControl .plan, or "
            "QGC WPL 110 .waypoints/.txt) into a plan: C2 quintic segments whose speed, "
            "vertical speed, acceleration and tilt limits are verified exactly, with the "
            "closed-form optimal acceleration law per segment. Prints segments, duration, "
            "distance, energy, peaks against limits (with margins) and the items kept but "
            "not flown. Bad input: one line on stderr, exit status 2, nothing written."),
    )
    parser.add_argument("mission", metavar="MISSION", type=Path, help="mission file to compile")
    parser.add_argument("-o", "--output", metavar="PLAN", type=Path, required=True,
                        help="plan file to write (versioned JSON, written atomically)")
    parser.add_argument("--plot", metavar="FILE.png", type=Path,
                        help="also draw the path (top view, altitude) and the speed, "
                             "acceleration and tilt profiles against their limits (PNG)")
    parser.add_argument("--fence", metavar="F.plan", type=Path,
                        help="take the geofence (and rally points) from this QGroundControl "
                             ".plan (geoFence version 1 or 2; its mission is not read), e.g. "
                             "for a .waypoints mission, which has none")
    parser.add_argument("--corridor", metavar="M", type=float,
                        help="corridor half-width in metres of every leg without its own "
                             "(default: the mission's, 10 m)")
    parser.add_argument("--corridor-vertical", metavar="M", type=float,
                        help="corridor half-height in metres of every leg without its own "
                             "(default: the mission's, 5 m)")
    parser.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    parser.set_defaults(func=run)


def check_output_path(path: Path, option: str) -> None:
    """InputError unless `path` can be created: its folder exists and it is not a folder."""
    if path.is_dir():
        raise InputError(path, "is a directory", item=option)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(path, f"folder {parent} does not exist", item=option)


def run(args: argparse.Namespace) -> int:
    from mavplan.compiler import compile_mission, plan_report
    from mavplan.fileio import write_atomic
    from mavplan.mission.fences import with_corridors
    from mavplan.mission.loader import load_mission
    from mavplan.plan import plan_to_json

    check_output_path(args.output, "-o")
    if args.plot is not None:
        check_output_path(args.plot, "--plot")
    if args.output.resolve() == args.mission.resolve():
        raise InputError(args.output, "would overwrite the mission file", item="-o")
    if args.fence is not None and args.output.resolve() == args.fence.resolve():
        raise InputError(args.output, "would overwrite the fence file", item="-o")
    mission = with_corridors(load_mission(args.mission, fence_path=args.fence),
                             args.corridor, args.corridor_vertical,
                             names=("--corridor", "--corridor-vertical"))
    plan = compile_mission(mission)
    text = plan_to_json(plan)
    png = None
    if args.plot is not None:
        from mavplan.report.plan_plot import plan_figure_png
        png = plan_figure_png(plan)
    # Everything is computed before anything is written.
    for path, data, option in ((args.output, text, "-o"), (args.plot, png, "--plot")):
        if path is not None and data is not None:
            try:
                write_atomic(path, data)
            except OSError as error:
                raise InputError(path, f"cannot write: {error.strerror or error}", item=option) from None
    if not args.quiet:
        print(plan_report(plan))
        print(f"wrote {args.output}" + (f" and {args.plot}" if args.plot else ""))
    return 0

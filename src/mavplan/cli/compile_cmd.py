"""`mavplan compile MISSION -o PLAN [--plot FILE.png]`."""

from __future__ import annotations

import argparse
from pathlib import Path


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
    parser.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mavplan.compiler import compile_mission, plan_report
    from mavplan.fileio import Output, check_outputs, write_outputs
    from mavplan.mission.loader import load_mission
    from mavplan.plan import plan_to_json

    outputs = [Output(args.output, "-o")]
    if args.plot is not None:
        outputs.append(Output(args.plot, "--plot"))
    check_outputs(outputs, [args.mission])   # before the work, so a typo costs nothing
    plan = compile_mission(load_mission(args.mission))
    files: list[tuple[Output, bytes | str]] = [(outputs[0], plan_to_json(plan))]
    if args.plot is not None:
        from mavplan.report.plan_plot import plan_figure_png
        files.append((outputs[1], plan_figure_png(plan)))
    write_outputs(files, [args.mission])     # all or nothing
    if not args.quiet:
        print(plan_report(plan))
        print(f"wrote {args.output}" + (f" and {args.plot}" if args.plot else ""))
    return 0

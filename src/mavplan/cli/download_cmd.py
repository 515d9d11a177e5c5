"""`mavplan download OUT.(waypoints|plan)`: save the vehicle's mission to a file."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path


def register(subparsers: argparse._SubParsersAction) -> None:
    from mavplan.link.options import add_link_arguments
    parser = subparsers.add_parser(
        "download", help="download the vehicle's mission to a .waypoints or .plan file",
        description="Download the stored mission with the MAVLink mission protocol and write "
                    "it atomically: .waypoints/.txt as QGC WPL 110 (home on line 0), .plan as "
                    "a QGroundControl plan with fence and rally points.")
    parser.add_argument("output", type=Path, metavar="OUT",
                        help="output file (.waypoints, .txt or .plan)")
    add_link_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mavplan.cli.progress import transfer_progress
    from mavplan.errors import InputError
    from mavplan.fileio import Output, check_outputs
    from mavplan.link.options import connect, session_from_args
    from mavplan.link.transfer import describe_vehicle, download_to_file
    log = logging.getLogger("mavplan.cli")
    if args.output.suffix.lower() not in (".waypoints", ".txt", ".plan"):
        raise InputError(args.output, "output must end in .waypoints, .txt or .plan")
    check_outputs([Output(args.output, "OUT")], [args.signing_key])   # before connecting
    session_from_args(args)
    with connect(args) as session:
        log.info(f"downloading from {describe_vehicle(session)}")
        summary = download_to_file(session, args.output,
                                   progress=transfer_progress(str(args.output), sys.stderr,
                                                              enabled=not args.quiet))
    for warning in summary.warnings:
        log.warning(warning)
    counts = ", ".join(f"{n} {name}" for name, n in summary.counts.items())
    if not args.quiet:
        print(f"wrote {summary.path} ({counts} item(s))")
    return 0

"""`mavplan upload PLAN_OR_MISSION`: store a mission (and fence, rally) on the vehicle."""

from __future__ import annotations

import argparse
import sys
from typing import TextIO

from mavplan.cli.numbers import Number
from mavplan.limits import MAX_POINTS, MAX_TOLERANCE_M, MIN_TOLERANCE_M

TOLERANCE_M = Number(MIN_TOLERANCE_M, MAX_TOLERANCE_M, unit="m")


class ProgressBar:
    """A one-line transfer progress bar on stderr (plain lines when not a terminal)."""

    def __init__(self, label: str, stream: TextIO | None = None, width: int = 30) -> None:
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.tty = self.stream.isatty()
        self._last = -1

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.tty:
            if done == total and done != self._last:
                print(f"{self.label}: {stage} {done}/{total}", file=self.stream)
                self._last = done
            return
        filled = self.width if total == 0 else int(self.width * done / total)
        bar = "#" * filled + "-" * (self.width - filled)
        end = "\n" if done >= total else ""
        self.stream.write(f"\r{self.label} {stage} [{bar}] {done}/{total}{end}")
        self.stream.flush()


def register(subparsers: argparse._SubParsersAction) -> None:
    from mavplan.link.options import TYPE_CHOICES, add_link_arguments
    parser = subparsers.add_parser(
        "upload", help="upload a plan's or mission file's items to the vehicle",
        description="Upload mission items (and fence and rally points) with the MAVLink "
                    "mission protocol, then download them again and compare. With --densify, "
                    "upload waypoints that follow the plan's smooth trajectory within a "
                    "tolerance instead, for flying in AUTO without the ground station.")
    parser.add_argument("source", metavar="PLAN_OR_MISSION",
                        help="plan file from `mavplan compile`, or a mission file "
                             "(.yaml, .plan, .waypoints)")
    parser.add_argument("--type", choices=TYPE_CHOICES, default="all",
                        help="what to upload (default all: whatever the file contains)")
    parser.add_argument("--densify", action="store_true",
                        help="upload NAV_WAYPOINTs along the trajectory instead of the items")
    parser.add_argument("--tolerance", type=TOLERANCE_M, default=0.5, metavar="M",
                        help="--densify: largest distance between trajectory and the straight "
                             f"legs, {TOLERANCE_M.text} (0.5 m); at most "
                             f"{MAX_POINTS:,} waypoints")
    parser.add_argument("--no-verify", action="store_true",
                        help="skip the download-and-compare after the upload")
    add_link_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mavplan.link.mission_wire import MISSION_TYPE_NAMES
    from mavplan.link.options import connect, session_from_args
    from mavplan.link.transfer import (describe_vehicle, items_for_upload, load_source,
                                       mission_types, upload_source)
    source = load_source(args.source)
    types = mission_types(args.type)
    tolerance = args.tolerance if args.densify else None
    planned = {t: items_for_upload(source, t, tolerance) for t in types}  # input errors first
    session_from_args(args)  # a bad URL or key is an input error before connecting
    if not any(planned.values()):
        print(f"{args.source}: nothing to upload", file=sys.stderr)
        return 0
    with connect(args) as session:
        print(f"uploading to {describe_vehicle(session)}", file=sys.stderr)
        results = upload_source(session, source, types=types, densify_tolerance_m=tolerance,
                                verify=not args.no_verify,
                                progress=ProgressBar(f"{args.source}"))
    parts = [f"{len(planned[r.mission_type])} {MISSION_TYPE_NAMES[r.mission_type]}"
             for r in results]
    check = "verified" if not args.no_verify else "not verified"
    print(f"uploaded {', '.join(parts)} item(s) ({check})")
    return 0

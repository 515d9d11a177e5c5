"""`mavplan upload PLAN_OR_MISSION`: store a mission (and fence, rally) on the vehicle."""

from __future__ import annotations

import argparse
import logging
import sys
from typing import Any

from mavplan.cli.numbers import Number
from mavplan.limits import MAX_POINTS, MAX_TOLERANCE_M, MIN_TOLERANCE_M

TOLERANCE_M = Number(MIN_TOLERANCE_M, MAX_TOLERANCE_M, unit="m")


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
                             "(.yaml, .plan, .waypoints); a fleet (FLEET.mavplan.json or a "
                             "fleet file) sends each vehicle its own mission")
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
    from mavplan.cli.progress import transfer_progress
    from mavplan.link.mission_wire import MISSION_TYPE_NAMES
    from mavplan.link.options import connect, session_from_args
    from mavplan.link.transfer import (describe_vehicle, items_for_upload, load_upload_source,
                                       mission_types, upload_source)
    from mavplan.cli.fleet_input import fleet_from_file
    log = logging.getLogger("mavplan.cli")
    fleet = fleet_from_file(args.source)
    if fleet is not None:
        return run_fleet(args, fleet)
    source = load_upload_source(args.source, densify=args.densify)
    types = mission_types(args.type)
    tolerance = args.tolerance if args.densify else None
    planned = {t: items_for_upload(source, t, tolerance) for t in types}  # input errors first
    session_from_args(args)  # a bad URL or key is an input error before connecting
    if not any(planned.values()):
        log.warning(f"{args.source}: nothing to upload")
        return 0
    with connect(args) as session:
        log.info(f"uploading to {describe_vehicle(session)}")
        results = upload_source(session, source, types=types, densify_tolerance_m=tolerance,
                                verify=not args.no_verify,
                                progress=transfer_progress(str(args.source), sys.stderr,
                                                           enabled=not args.quiet))
    parts = [f"{len(planned[r.mission_type])} {MISSION_TYPE_NAMES[r.mission_type]}"
             for r in results]
    check = "verified" if not args.no_verify else "not verified"
    if not args.quiet:
        print(f"uploaded {', '.join(parts)} item(s) ({check})")
    return 0


def run_fleet(args: argparse.Namespace, fleet: Any) -> int:
    """A fleet (FLEET.mavplan.json, or a fleet file compiled): each vehicle's plan to that
    vehicle, over one connection (--target-system does not apply: the fleet names the
    systems)."""
    from mavplan.cli.progress import transfer_progress
    from mavplan.link.mission_wire import MISSION_TYPE_NAMES
    from mavplan.link.options import connection_from_args
    from mavplan.link.transfer import (describe_vehicle, items_for_upload, mission_types,
                                       upload_source)
    log = logging.getLogger("mavplan.cli")
    types = mission_types(args.type)
    tolerance = args.tolerance if args.densify else None
    for vehicle in fleet.vehicles:   # input errors before connecting
        for mission_type in types:
            items_for_upload(vehicle.plan, mission_type, tolerance)
    connection = connection_from_args(args)
    with connection:
        found = connection.wait_vehicles([v.system_id for v in fleet.vehicles], args.timeout)
        for vehicle in fleet.vehicles:
            target = found[vehicle.system_id]
            log.info(f"uploading {vehicle.mission} to {describe_vehicle(target)}")
            results = upload_source(target, vehicle.plan, types=types,
                                    densify_tolerance_m=tolerance, verify=not args.no_verify,
                                    progress=transfer_progress(
                                        f"{args.source} vehicle {vehicle.system_id}",
                                        sys.stderr, enabled=not args.quiet))
            if not args.quiet:
                counts = ", ".join(f"{r.item_count} {MISSION_TYPE_NAMES[r.mission_type]}"
                                   for r in results)
                print(f"vehicle {vehicle.system_id}: uploaded {vehicle.mission} "
                      f"({counts} item(s), {'not ' if args.no_verify else ''}verified)")
    return 0

"""`mavplan clear`: remove the vehicle's stored mission (or fence, rally, all)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    from mavplan.link.options import TYPE_CHOICES, add_link_arguments
    parser = subparsers.add_parser(
        "clear", help="clear the vehicle's mission, fence or rally points",
        description="Send MISSION_CLEAR_ALL for each type and wait for the vehicle's ACK.")
    parser.add_argument("--type", choices=TYPE_CHOICES, default="mission",
                        help="what to clear (default mission)")
    add_link_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mavplan.link.options import connect, session_from_args
    from mavplan.link.transfer import clear_types, describe_vehicle, mission_types
    session_from_args(args)
    with connect(args) as session:
        clear_types(session, mission_types(args.type))
        if not args.quiet:
            print(f"cleared {args.type} on {describe_vehicle(session)}")
    return 0

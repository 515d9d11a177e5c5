"""Command-line options shared by every subcommand that talks to a vehicle, and the
function that turns them into a connected Session.

    --connect URL         udpin:// | udpout:// | tcpout:// | tcpin:// | serial:// (default
                          udpin://0.0.0.0:14540); MAVProxy's forms too (udp:HOST:PORT, ...)
    --sysid N --compid N  our own ids (255 / 190)
    --target-system N     only accept this vehicle system id
    --timeout S           seconds to wait for the vehicle's heartbeat
    --signing-key FILE    MAVLink 2 signing key (64 hex characters); else $MAVPLAN_SIGNING_KEY
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import TYPE_CHECKING

from mavplan.cli.numbers import Number
from mavplan.errors import InputError, MavplanError
from mavplan.link.endpoints import DEFAULT_ENDPOINT, parse_endpoint
from mavplan.link.signing import SIGNING_KEY_ENV, load_signing_key

if TYPE_CHECKING:  # the session (and pymavlink) load when a command connects, not at start-up
    from mavplan.link.connection import Connection
    from mavplan.link.session import RawHook, Session

# `--type` of upload and clear: one mission type or all of them.
TYPE_CHOICES = ("mission", "fence", "rally", "all")


MAVLINK_ID = Number(1, 255, integer=True)
TIMEOUT_S = Number(0, 3600, low_open=True, unit="s")


def add_link_arguments(parser: argparse.ArgumentParser, *, timeout_s: float = 10.0) -> None:
    group = parser.add_argument_group("link")
    group.add_argument("--connect", default=DEFAULT_ENDPOINT, metavar="URL",
                       help=f"vehicle endpoint: udpin://HOST:PORT, udpout://HOST:PORT, "
                            f"tcpout://HOST:PORT, tcpin://HOST:PORT or "
                            f"serial:///dev/ttyX:BAUD (default {DEFAULT_ENDPOINT}); the "
                            "MAVProxy / pymavlink forms udp:HOST:PORT (listen), "
                            "udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, "
                            "/dev/ttyACM0,57600 and udp://:PORT are read as the same")
    group.add_argument("--sysid", type=MAVLINK_ID, default=255, metavar="N",
                       help=f"our MAVLink system id, {MAVLINK_ID.text} (255)")
    group.add_argument("--compid", type=MAVLINK_ID, default=190, metavar="N",
                       help=f"our MAVLink component id, {MAVLINK_ID.text} (190, "
                            "MAV_COMP_ID_MISSIONPLANNER)")
    group.add_argument("--target-system", type=MAVLINK_ID, default=None, metavar="N",
                       help=f"only talk to the vehicle with this system id, {MAVLINK_ID.text} "
                            "(default: the first autopilot heard)")
    group.add_argument("--timeout", type=TIMEOUT_S, default=timeout_s, metavar="S",
                       help=f"seconds to wait for the vehicle's heartbeat, {TIMEOUT_S.text} "
                            f"({timeout_s:g})")
    group.add_argument("--signing-key", type=Path, default=None, metavar="FILE",
                       help=f"sign with this MAVLink 2 key (64 hex characters; default "
                            f"${SIGNING_KEY_ENV} if set)")


def session_from_args(args: argparse.Namespace, raw_hook: RawHook | None = None) -> Session:
    """An unopened Session from the parsed options (InputError for a bad URL or key)."""
    from mavplan.link.session import Session

    endpoint = parse_endpoint(args.connect)
    if endpoint.url != args.connect:
        logging.getLogger(__name__).debug(f"{args.connect} is {endpoint.url}")
    key = load_signing_key(getattr(args, "signing_key", None))
    if not TIMEOUT_S.contains(args.timeout):
        raise InputError(None, f"must be in {TIMEOUT_S.text}", item="--timeout")
    return Session(endpoint, system_id=args.sysid, component_id=args.compid,
                   target_system=args.target_system, signing_key=key, raw_hook=raw_hook)


def connection_from_args(args: argparse.Namespace) -> Connection:
    """An unopened Connection to every vehicle on the link, from the parsed options
    (InputError for a bad URL or key); --target-system does not apply."""
    from mavplan.link.connection import Connection

    session = session_from_args(args)   # the same checks of URL, key and timeout
    return Connection(session.endpoint, system_id=args.sysid, component_id=args.compid,
                      signing_key=load_signing_key(getattr(args, "signing_key", None)))


def connect(args: argparse.Namespace, raw_hook: RawHook | None = None) -> Session:
    """An open Session whose vehicle has been found within --timeout (closed on failure)."""
    session = session_from_args(args, raw_hook)
    try:
        session.open()
        session.wait_vehicle(timeout_s=args.timeout)
    except (MavplanError, KeyboardInterrupt):
        session.close()
        raise
    return session

"""`mavplan replay TLOG --to URL`: re-emit a recorded flight so a ground station can watch it."""

from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from mavplan.cli.numbers import Number
from mavplan.errors import InputError
from mavplan.limits import MAX_GAP_S as DEFAULT_GAP_S
from mavplan.link.endpoints import parse_endpoint

if TYPE_CHECKING:  # the tlog reader loads pymavlink: only when the command runs
    from mavplan.tlog.reader import Tlog

SPEED = Number(0, 10_000, low_open=True, unit="x")
SYSID = Number(1, 255, integer=True)
GAP_S = Number(0, 86_400, unit="s")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "replay", help="re-emit a tlog's packets to an endpoint with the original timing",
        description="Re-emit a tlog's packets (good CRC only, byte for byte) to a MAVLink "
                    "endpoint with the original spacing divided by --speed, so QGroundControl, "
                    "MAVProxy or MAVSDK can watch an old flight as if it were live.")
    parser.add_argument("tlog", help="tlog file (QGC / Mission Planner / MAVProxy)")
    parser.add_argument("--connect", "--to", dest="to", required=True, metavar="URL",
                        help="endpoint: udpout://HOST:PORT (e.g. a ground station listening "
                             "on 14551), tcpout://HOST:PORT, or udpin://HOST:PORT (waits for a "
                             "peer to send first); any form `upload --connect` takes. Warns "
                             "when a live vehicle with the log's system id already talks "
                             "there (a simulator also sends to 14550). --to is the older name")
    parser.add_argument("--speed", type=SPEED, default=1.0, metavar="K",
                        help=f"time compression: 2 plays twice as fast, {SPEED.text} (default 1)")
    parser.add_argument("--max-gap", type=GAP_S, default=DEFAULT_GAP_S, metavar="S",
                        help="a forward jump of the log's clock longer than S log seconds is "
                             "replayed as S; packets stamped before an earlier one go out "
                             f"without waiting (both counted); {GAP_S.text} "
                             f"(default {DEFAULT_GAP_S:g})")
    parser.add_argument("--type", dest="types", action="append", metavar="NAME",
                        help="only this message type (repeatable), e.g. --type HEARTBEAT")
    parser.add_argument("--sysid", type=SYSID, metavar="N",
                        help=f"only packets from system N, {SYSID.text} (with --setpoints: the "
                             "vehicle whose recorded setpoints to re-fly)")
    parser.add_argument("--dialect", default="ardupilotmega", help="pymavlink dialect for CRCs")
    refly = parser.add_argument_group(
        "re-fly (--setpoints)",
        "Send only the recorded SET_POSITION_TARGET_LOCAL_NED stream to a vehicle at --to, "
        "through `mavplan fly`'s sequence and safety rules: health and home-range checks, "
        "take-off, lead-in, OFFBOARD/GUIDED, stop on Ctrl-C (hold), link loss, vehicle restart "
        "or an uncommanded mode change. The vehicle must be near the recording's home.")
    refly.add_argument("--setpoints", action="store_true", help="re-fly the recorded setpoints")
    refly.add_argument("--record", type=Path, default=None, metavar="FILE",
                       help="tlog of the re-flight (default refly-YYYYMMDD-HHMMSS.tlog here)")
    refly.add_argument("--force", action="store_true",
                       help="fly even if the vehicle is unhealthy, away from home or busy")
    parser.set_defaults(func=run)


def _refly(args: argparse.Namespace, tlog: Tlog) -> int:
    """Fly the recorded setpoint stream with `fly`'s sequence and safety stops."""
    from mavplan.cli.fly_cmd import print_flight_summary
    from mavplan.cli.progress import FlightDisplay
    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.session import Session
    from mavplan.tlog.refly import recorded_plan

    from mavplan.fileio import Output, check_outputs
    if args.speed != 1.0 or args.types:
        raise InputError(None, "--setpoints re-flies on the vehicle's clock: no --speed/--type")
    plan = recorded_plan(tlog, args.sysid)
    record = args.record or Path(time.strftime("refly-%Y%m%d-%H%M%S.tlog"))
    check_outputs([Output(record, "--record", new_only=True)], [args.tlog])
    parse_endpoint(args.to)
    display = FlightDisplay(sys.stderr, enabled=not args.quiet)
    options = FlyOptions(force=args.force, tlog_path=record, progress=display.progress,
                         events=display.event)
    logging.getLogger("mavplan.cli").info(
        f"re-flying {plan.duration_s:.1f} s of recorded setpoints from {args.tlog}")
    with Session(args.to) as session:
        try:
            summary = fly_plan(session, plan, options)
        finally:
            display.close()
    return print_flight_summary(summary, quiet=args.quiet)


def run(args: argparse.Namespace) -> int:
    from mavplan.fileio import Output, check_outputs
    from mavplan.tlog.reader import Tlog
    from mavplan.cli.progress import replay_progress
    from mavplan.tlog.replay import replay_to

    if args.setpoints and args.record is not None:
        check_outputs([Output(args.record, "--record", new_only=True)], [args.tlog])
    tlog = Tlog.open(args.tlog, args.dialect)
    if args.setpoints:
        return _refly(args, tlog)
    url = parse_endpoint(args.to).url
    progress, display = replay_progress(sys.stderr, enabled=not args.quiet)
    try:
        result = replay_to(tlog, args.to, speed=args.speed, types=args.types, sysid=args.sysid,
                           progress=progress, max_gap_s=args.max_gap)
    finally:
        display.close()
    gaps = (f"; {result.compressed_gaps} gap(s) over {args.max_gap:g} s compressed"
            if result.compressed_gaps else "")
    order = (f"; {result.out_of_order} packet(s) out of time order sent at once"
             if result.out_of_order else "")
    logging.getLogger("mavplan.cli").info(
        f"replayed {result.sent} packets ({result.log_span_s:.1f} s of log) in "
        f"{result.wall_s:.1f} s to {url}{gaps}{order}")
    return 0

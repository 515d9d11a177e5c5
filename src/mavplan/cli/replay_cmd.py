"""`mavplan replay TLOG --to URL`: re-emit a recorded flight so a ground station can watch it."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from mavplan.errors import InputError
from mavplan.link.endpoints import parse_endpoint

if TYPE_CHECKING:  # the tlog reader loads pymavlink: only when the command runs
    from mavplan.tlog.reader import Tlog


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "replay", help="re-emit a tlog's packets to an endpoint with the original timing",
        description="Re-emit a tlog's packets (good CRC only, byte for byte) to a MAVLink "
                    "endpoint with the original spacing divided by --speed, so QGroundControl, "
                    "MAVProxy or MAVSDK can watch an old flight as if it were live.")
    parser.add_argument("tlog", help="tlog file (QGC / Mission Planner / MAVProxy)")
    parser.add_argument("--to", required=True, metavar="URL",
                        help="endpoint: udpout://HOST:PORT (e.g. QGC on 14550), tcpout://HOST:PORT,"
                             " or udpin://HOST:PORT (waits for a peer to send first)")
    parser.add_argument("--speed", type=float, default=1.0, metavar="K",
                        help="time compression: 2 plays twice as fast (default 1)")
    parser.add_argument("--type", dest="types", action="append", metavar="NAME",
                        help="only this message type (repeatable), e.g. --type HEARTBEAT")
    parser.add_argument("--sysid", type=int, metavar="N",
                        help="only packets from system N (with --setpoints: the vehicle whose "
                             "recorded setpoints to re-fly)")
    parser.add_argument("--dialect", default="ardupilotmega", help="pymavlink dialect for CRCs")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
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
    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.session import Session
    from mavplan.tlog.refly import recorded_plan

    if args.speed != 1.0 or args.types:
        raise InputError(None, "--setpoints re-flies on the vehicle's clock: no --speed/--type")
    plan = recorded_plan(tlog, args.sysid)
    record = args.record or Path(time.strftime("refly-%Y%m%d-%H%M%S.tlog"))
    if record.exists():
        raise InputError(record, "already exists (a tlog is never overwritten)")
    parse_endpoint(args.to)
    shown = [0.0]

    def progress(reading: object) -> None:
        if not args.quiet and time.monotonic() >= shown[0]:
            shown[0] = time.monotonic() + 1.0
            print(reading.line(), file=sys.stderr)  # type: ignore[attr-defined]

    options = FlyOptions(force=args.force, tlog_path=record, progress=progress,
                         events=lambda text: print(text, file=sys.stderr))
    print(f"re-flying {plan.duration_s:.1f} s of recorded setpoints from {args.tlog}",
          file=sys.stderr)
    with Session(args.to) as session:
        summary = fly_plan(session, plan, options)
    return print_flight_summary(summary)


def run(args: argparse.Namespace) -> int:
    from mavplan.tlog.reader import Tlog
    from mavplan.tlog.replay import progress_bar, replay_to

    if not args.speed > 0:
        raise InputError(None, f"--speed must be > 0, got {args.speed}")
    tlog = Tlog.open(args.tlog, args.dialect)
    if args.setpoints:
        return _refly(args, tlog)
    url = parse_endpoint(args.to).url
    progress = None if args.quiet else progress_bar(sys.stderr)
    result = replay_to(tlog, args.to, speed=args.speed, types=args.types, sysid=args.sysid,
                       progress=progress)
    print(f"replayed {result.sent} packets ({result.log_span_s:.1f} s of log) in "
          f"{result.wall_s:.1f} s to {url}", file=sys.stderr)
    return 0

"""`python -m sitl` / `mavplan sitl`: a simulated PX4 quadrotor speaking MAVLink."""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

from sitl.autopilot.defaults import DEFAULT_ENDPOINTS
from sitl.autopilot.geo import parse_home
from sitl.autopilot.px4_params import ParamTable
from sitl.autopilot.signing import SigningKeyError, load_key

if TYPE_CHECKING:  # the server loads pymavlink: only when the simulator runs
    from sitl.autopilot.server import SitlConfig


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options shared by `python -m sitl` and `mavplan sitl`."""
    parser.add_argument("--mavlink", action="append", metavar="URL",
                        help="endpoint udpout://HOST:PORT, udpin://HOST:PORT or tcpin://HOST:PORT "
                             f"(repeatable; default {' and '.join(DEFAULT_ENDPOINTS)})")
    parser.add_argument("--home", default=None, metavar="LAT,LON,ALT",
                        help="home position, degrees and metres AMSL (default PX4 SITL's Zurich home)")
    parser.add_argument("--speed", type=float, default=1.0, metavar="K",
                        help="run K times faster than real time (0 = as fast as possible)")
    parser.add_argument("--wind", default=None, metavar="VN,VE[,VD]",
                        help="steady wind: velocity of the air in m/s NED")
    parser.add_argument("--gusts", type=float, default=0.0, metavar="W20",
                        help="Dryden turbulence intensity W20 in m/s (7.7 light, 15.4 moderate)")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the turbulence")
    parser.add_argument("--sysid", type=int, default=1, help="MAVLink system id (1..254)")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="set a PX4 parameter at start (repeatable), e.g. MIS_TAKEOFF_ALT=5")
    parser.add_argument("--signing-key", default=None, metavar="FILE",
                        help="MAVLink 2 signing: FILE holds the 32-byte key as 64 hex characters")


def config_from_args(args: argparse.Namespace) -> SitlConfig:
    """Build the configuration; raises ValueError with a one-line reason on bad options."""
    from sitl.autopilot.server import SitlConfig
    from sitl.autopilot.transport import parse_endpoint

    config = SitlConfig(seed=args.seed, sysid=args.sysid, speed=args.speed)
    if args.mavlink:
        for url in args.mavlink:
            parse_endpoint(url)
        config.endpoints = list(args.mavlink)
    if args.home:
        config.home = parse_home(args.home)
    if args.wind:
        parts = [float(p) for p in args.wind.split(",")]
        if len(parts) not in (2, 3):
            raise ValueError("--wind must be VN,VE or VN,VE,VD")
        config.wind_ned_m_s = (parts[0], parts[1], parts[2] if len(parts) == 3 else 0.0)
    if not 0.0 <= args.gusts < 100.0:
        raise ValueError("--gusts must be within 0..100 m/s")
    config.gusts_m_s = args.gusts
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--param {item!r}: expected NAME=VALUE")
        config.params[name.strip().upper()] = float(value)
    ParamTable(config.params)  # raises KeyError for unknown names
    if args.signing_key:
        config.signing_key = load_key(args.signing_key)
    return config


def run(args: argparse.Namespace) -> int:
    """Run until SIGINT/SIGTERM; exit status 2 on bad options, 0 on a clean stop."""
    from sitl.autopilot.server import Sitl

    try:
        config = config_from_args(args)
        sitl = Sitl(config)
    except (ValueError, SigningKeyError) as error:
        print(f"sitl: error: {error}", file=sys.stderr)
        return 2
    except KeyError as error:
        print(f"sitl: error: {error.args[0]}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"sitl: error: cannot open endpoint: {error.strerror or error}", file=sys.stderr)
        return 2

    def _stop(_signum: int, _frame: object) -> None:
        sitl._stop.set()

    previous = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    print(sitl.status_line(), flush=True)
    try:
        sitl.run()
    finally:
        sitl.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    print("sitl: stopped", flush=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sitl", description=__doc__)
    add_arguments(parser)
    return run(parser.parse_args(argv))

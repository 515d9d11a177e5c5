"""`python -m sitl` / `mavplan sitl`: a simulated quadrotor speaking MAVLink, as PX4 (default)
or as ArduPilot Copter (`--autopilot ardupilot`); `--vehicles N` simulates N of them on the
same endpoints."""

from __future__ import annotations

import argparse
import math
import re
import signal
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, NoReturn

from sitl.vehicle.defaults import DEFAULT_ENDPOINTS
from sitl.vehicle.fleet import DEFAULT_SPACING_M, MAX_SPACING_M, MAX_VEHICLES
from sitl.vehicle.geo import parse_home
from sitl.vehicle.signing import SigningKeyError, load_key

if TYPE_CHECKING:  # the server loads pymavlink: only when the simulator runs
    from sitl.server import SitlConfig

# Ranges of the numeric options (each value must also be finite): name -> (low, high).
MAX_SPEED = 1000.0          # × real time (0 = as fast as possible)
MAX_WIND_M_S = 50.0         # per NED component: a strong gale; the quadrotor cannot fly in more
MAX_GUSTS_M_S = 100.0       # Dryden W20, upper end exclusive
MAX_SEED = 2**32 - 1
_NUMBER_TEXT = 40           # characters: any float64, not a 400-digit integer
_UNSIGNED = r"(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?"
# A value starting with "-" that argparse must not take for an option: a negative number or
# a comma list of numbers (`--home -35.363262,149.165237,584`, `--wind -3,2`).
NEGATIVE_NUMBERS = re.compile(rf"^-{_UNSIGNED}(,[+-]?{_UNSIGNED})*$")


def finite(text: str, low: float, high: float, name: str = "", integer: bool = False) -> float:
    """`text` as a finite float within [low, high] (a whole number if `integer`);
    ValueError with a one-line reason starting with `name`."""
    stripped = str(text).strip()
    shown = str(text)[:_NUMBER_TEXT]
    want = "a whole number" if integer else "a finite number"
    prefix = f"{name} " if name else ""
    try:
        if len(stripped) > _NUMBER_TEXT or "_" in stripped:
            raise ValueError
        value = float(stripped)
    except ValueError:
        raise ValueError(f"{prefix}must be {want} within {low:g}..{high:g}, not {shown!r}") from None
    if not (math.isfinite(value) and low <= value <= high) or (integer and value != int(value)):
        raise ValueError(f"{prefix}must be {want} within {low:g}..{high:g}, not {shown!r}")
    return value


def _argument(low: float, high: float, name: str, integer: bool = False):
    """An argparse `type` for `finite`; argparse names the option itself."""
    def parse(text: str) -> float | int:
        try:
            value = finite(text, low, high, integer=integer)
        except ValueError as error:
            raise argparse.ArgumentTypeError(str(error)) from None
        return int(value) if integer else value
    parse.__name__ = "integer" if integer else "number"
    return parse


def _spacing(text: str) -> float:
    """An argparse `type` for --spacing: finite, above 0 (a fleet stacked at one point collides)
    and at most MAX_SPACING_M metres."""
    try:
        value = finite(text, 0.0, MAX_SPACING_M)
    except ValueError:
        value = 0.0
    if value <= 0.0:
        raise argparse.ArgumentTypeError(
            f"must be a finite number of metres above 0 (vehicles stacked at one point collide) "
            f"and at most {MAX_SPACING_M:g}, not {str(text)[:_NUMBER_TEXT]!r}")
    return value


_spacing.__name__ = "number"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options shared by `python -m sitl` and `mavplan sitl`."""
    parser.add_argument("--connect", "--mavlink", dest="mavlink", action="append", metavar="URL",
                        help="endpoint udpout://HOST:PORT, udpin://HOST:PORT or tcpin://HOST:PORT "
                             f"(repeatable; default {' and '.join(DEFAULT_ENDPOINTS)}); "
                             "--mavlink is the older name")
    parser.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4",
                        help="personality: PX4 (default) or ArduPilot Copter 4.x")
    parser.add_argument("--home", default=None, metavar="LAT,LON,ALT",
                        help="home position, degrees and metres AMSL (default PX4 SITL's Zurich home)")
    parser.add_argument("--speed", type=_argument(0.0, MAX_SPEED, "--speed"), default=1.0,
                        metavar="K", help="run K times faster than real time (0 = as fast as "
                                          f"possible), 0..{MAX_SPEED:g}")
    parser.add_argument("--wind", default=None, metavar="VN,VE[,VD]",
                        help="steady wind: velocity of the air in m/s NED, each within "
                             f"±{MAX_WIND_M_S:g}")
    parser.add_argument("--gusts", type=_argument(0.0, MAX_GUSTS_M_S, "--gusts"), default=0.0,
                        metavar="W20", help="Dryden turbulence intensity W20 in m/s (7.7 light, "
                                            f"15.4 moderate), 0..{MAX_GUSTS_M_S:g}")
    parser.add_argument("--seed", type=_argument(0, MAX_SEED, "--seed", integer=True), default=0,
                        help=f"random seed of the turbulence, 0..{MAX_SEED}")
    parser.add_argument("--sysid", type=_argument(1, 254, "--sysid", integer=True), default=1,
                        help="MAVLink system id (1..254); with --vehicles, the first one's")
    parser.add_argument("--vehicles", type=_argument(1, MAX_VEHICLES, "--vehicles", integer=True),
                        default=1, metavar="N",
                        help=f"simulate N vehicles (1..{MAX_VEHICLES}) on the same endpoints, system "
                             "ids --sysid.. --sysid+N-1, each its own autopilot with its own "
                             "parameters, missions and turbulence seed, all on one simulated clock; "
                             "messages go to the vehicle their target_system names (0: to all)")
    parser.add_argument("--spacing", type=_spacing, default=DEFAULT_SPACING_M, metavar="M",
                        help=f"with --vehicles: metres east between consecutive homes, the first at "
                             f"--home (default {DEFAULT_SPACING_M:g}; above 0, at most {MAX_SPACING_M:g})")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="set a PX4 parameter at start (repeatable), e.g. MIS_TAKEOFF_ALT=5")
    parser.add_argument("--signing-key", default=None, metavar="FILE",
                        help="MAVLink 2 signing: FILE holds the 32-byte key as 64 hex characters")
    parser.add_argument("--signing-state", default=None, metavar="FILE",
                        help="with --signing-key: where the newest accepted timestamp of every "
                             "stream and the vehicle's signing clock are kept across restarts, "
                             "so packets captured before a restart stay old "
                             "(default: the key file's name + .state)")


def config_from_args(args: argparse.Namespace) -> SitlConfig:
    """Build the configuration; raises ValueError with a one-line reason on bad options."""
    from sitl.personalities import personality
    from sitl.server import SitlConfig
    from sitl.vehicle.transport import parse_endpoint

    config = SitlConfig(seed=args.seed, sysid=args.sysid, speed=args.speed,
                        autopilot=getattr(args, "autopilot", "px4"),
                        vehicles=getattr(args, "vehicles", 1),
                        spacing_m=getattr(args, "spacing", DEFAULT_SPACING_M))
    if args.mavlink:
        for url in args.mavlink:
            parse_endpoint(url)
        config.endpoints = list(args.mavlink)
    if args.home is not None:   # `--home=` is an error, not the default
        config.home = parse_home(args.home)
    if args.wind is not None:
        texts = args.wind.split(",")
        if len(texts) not in (2, 3):
            raise ValueError("--wind must be VN,VE or VN,VE,VD")
        parts = [finite(t, -MAX_WIND_M_S, MAX_WIND_M_S, "--wind") for t in texts]
        config.wind_ned_m_s = (parts[0], parts[1], parts[2] if len(parts) == 3 else 0.0)
    config.gusts_m_s = finite(str(args.gusts), 0.0, MAX_GUSTS_M_S, "--gusts")
    if config.gusts_m_s >= MAX_GUSTS_M_S:
        raise ValueError(f"--gusts must be below {MAX_GUSTS_M_S:g} m/s")
    finite(str(args.speed), 0.0, MAX_SPEED, "--speed")
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--param {item[:80]!r}: expected NAME=VALUE")
        config.params[name.strip().upper()] = finite(value, -1e9, 1e9, f"--param {name[:40]}")
    personality(config.autopilot).params(config.params)  # raises KeyError for unknown names
    if args.signing_key:
        config.signing_key = load_key(args.signing_key)
        config.signing_state_path = args.signing_state or f"{args.signing_key}.state"
    elif args.signing_state:
        raise ValueError("--signing-state needs --signing-key")
    return config


def run(args: argparse.Namespace) -> int:
    """Run until SIGINT/SIGTERM; exit status 2 on bad options, 0 on a clean stop."""
    from sitl.server import Sitl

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

    quiet = getattr(args, "quiet", False)   # `mavplan sitl -q`
    previous = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)}
    if not quiet:
        print(sitl.status_line(), flush=True)
    try:
        sitl.run()
    finally:
        sitl.close()
        for s, handler in previous.items():
            signal.signal(s, handler)
    if not quiet:
        print("sitl: stopped", flush=True)
    return 0


class _OneLineParser(argparse.ArgumentParser):
    """A usage error is one line, like every other refusal of the simulator; a negative
    number or comma list (`--home -35.36,149.17,584`) is a value, not an option."""

    def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBERS

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"sitl: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The parser of `python -m sitl`."""
    parser = _OneLineParser(prog="python -m sitl", description=__doc__)
    add_arguments(parser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:   # usage error: argparse has printed it; --help: exit 0
        if not exit_.code:
            raise
        return exit_.code if isinstance(exit_.code, int) else 2
    return run(args)

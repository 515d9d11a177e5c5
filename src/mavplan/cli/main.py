"""Entry point of the `mavplan` command."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from mavplan import __version__
from mavplan.errors import MavplanError

# Subcommand modules in the order `mavplan --help` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "mavplan.cli.compile_cmd",
    "mavplan.cli.export_cmd",
    "mavplan.cli.upload_cmd",
    "mavplan.cli.download_cmd",
    "mavplan.cli.clear_cmd",
    "mavplan.cli.fly_cmd",
    "mavplan.cli.replay_cmd",
    "mavplan.cli.report_cmd",
    "mavplan.cli.demo_cmd",
    "mavplan.cli.sitl_cmd",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mavplan",
        description=(
            "MAVLink ground-station mission planner: compile waypoint missions "
            "(.yaml, QGC .plan, QGC WPL 110) into smooth quintic trajectories with "
            "closed-form optimal acceleration laws, upload and fly them, and replay "
            "and analyse tlogs."
        ),
    )
    parser.add_argument("--version", action="version", version=f"mavplan {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except MavplanError as error:
        print(f"mavplan: error: {error}", file=sys.stderr)
        return error.exit_status
    except KeyboardInterrupt:
        print("mavplan: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

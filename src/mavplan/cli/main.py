"""Entry point of the `mavplan` command."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

from mavplan import __version__
from mavplan.cli.numbers import NEGATIVE_NUMBERS
from mavplan.cli.output import add_output_arguments, command_logging, log_failure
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
    "mavplan.cli.campaign_cmd",
    "mavplan.cli.sitl_cmd",
)


class OneLineParser(argparse.ArgumentParser):
    """argparse with a usage error as one line, exit 2, in the style of every other error:
    `mavplan: error: --rate: must be a number in (0, 10000] Hz, not 'nan' (see mavplan
    export --help)`; `--help` still shows the usage. A value that starts with "-" and is a
    number or a comma list of numbers is a value, not an option (`--home -35.36,149.17,584`)."""

    def __init__(self, *args, **kwargs) -> None:  # type: ignore[no-untyped-def]
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBERS

    def error(self, message: str) -> NoReturn:
        text = " ".join(message.removeprefix("argument ").split())
        self.exit(2, f"mavplan: error: {text} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="mavplan",
        description=(
            "MAVLink ground-station mission planner: compile waypoint missions "
            "(.yaml, QGC .plan, QGC WPL 110) into smooth quintic trajectories with "
            "closed-form optimal acceleration laws, upload and fly them, and replay "
            "and analyse tlogs."
        ),
    )
    parser.add_argument("--version", action="version", version=f"mavplan {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True,
                                       parser_class=OneLineParser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    for command in subparsers.choices.values():   # the same output options everywhere
        add_output_arguments(command)
    return parser


def _one_line(text: str) -> str:
    return " ".join(str(text).split()) or "(no message)"


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command. Exit status: 0 success; 2 bad input or usage (InputError,
    InfeasibleError, argparse); 1 an operational failure (LinkError, an OS error, anything
    unexpected); 130 Ctrl-C. Every failure is one line on stderr, never a traceback."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:   # a usage error, already printed as one line
        if not exit_.code:
            raise                 # --help, --version: the usual exit 0
        return exit_.code if isinstance(exit_.code, int) else 2
    try:
        with command_logging(args) as log:
            status, line = _run(args)
            if line:
                log_failure(log, line)
    except MavplanError as error:   # the log file itself cannot be opened
        status, line = error.exit_status, f"mavplan: error: {_one_line(str(error))}"
    if line:
        print(line, file=sys.stderr)
    return status


def _run(args: argparse.Namespace) -> tuple[int, str]:
    """(exit status, the failure's one line or "")."""
    try:
        return int(args.func(args) or 0), ""
    except MavplanError as error:
        return error.exit_status, f"mavplan: error: {_one_line(str(error))}"
    except KeyboardInterrupt:
        return 130, "mavplan: interrupted"
    except OSError as error:   # a socket, a disk: the machine's state, not the user's input
        where = f"{error.filename}: " if error.filename else ""
        return 1, f"mavplan: error: {where}{_one_line(error.strerror or str(error))}"
    except MemoryError:
        return 1, "mavplan: error: out of memory"
    except Exception as error:  # noqa: BLE001 (the boundary: a bug is still one line)
        return 1, (f"mavplan: error: internal error ({type(error).__name__}: "
                   f"{_one_line(str(error))[:300]})")


if __name__ == "__main__":
    sys.exit(main())

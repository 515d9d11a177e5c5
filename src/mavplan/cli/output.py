"""The options every command has for what it prints besides its result, and the logging
they configure.

    -q, --quiet          nothing on success but warnings (no progress, no messages, no summary)
    -v, --verbose        debug messages too (= --log-level debug)
    --log-level LEVEL    debug | info (default) | warning | error: the least severe message shown
    --log-file FILE      also append every message, time-stamped, to FILE

Messages are `logging` records of the "mavplan" and "sitl" loggers. On stderr an info
message is its plain text and the others read `mavplan: warning: ...`; they are written
through `mavplan.cli.progress.write_line`, so a progress bar on the terminal is redrawn below
them instead of being broken. The handlers are attached for one command run and removed
after it (`command_logging`): nothing is configured at import, and the root logger is left
alone.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TextIO

LOGGER_NAMES = ("mavplan", "sitl")
LEVELS = {"debug": logging.DEBUG, "info": logging.INFO, "warning": logging.WARNING,
          "error": logging.ERROR}
FILE_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"
_STDERR = "mavplan_stderr"   # LogRecord attribute: False keeps a record off stderr


def add_output_arguments(parser: argparse.ArgumentParser) -> None:
    """-q, -v, --log-level and --log-file (every subcommand gets them from `mavplan.cli.main`)."""
    group = parser.add_argument_group("output")
    group.add_argument("-q", "--quiet", action="store_true",
                       help="print nothing on success but warnings: no progress, no messages, "
                            "no summary (a failure still says what happened; --json output "
                            "is still printed)")
    group.add_argument("-v", "--verbose", action="store_true",
                       help="also print debug messages (the same as --log-level debug)")
    group.add_argument("--log-level", type=str.lower, choices=tuple(LEVELS), default=None,
                       metavar="LEVEL",
                       help="the least severe message printed on stderr: debug, info "
                            "(default; warning with -q) or error")
    group.add_argument("--log-file", type=Path, default=None, metavar="FILE",
                       help="also append every message to FILE with a time stamp, at debug "
                            "level unless --log-level is given")


def stderr_level(args: argparse.Namespace) -> int:
    """The level of the stderr handler: --log-level, else -v (debug), -q (warning), info."""
    if getattr(args, "log_level", None):
        return LEVELS[args.log_level]
    if getattr(args, "verbose", False):
        return logging.DEBUG
    return logging.WARNING if getattr(args, "quiet", False) else logging.INFO


class _StderrFormatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        text = record.getMessage()
        if record.levelno == logging.INFO:
            return text
        if record.levelno < logging.INFO:
            return f"mavplan: debug: {record.name}: {text}"
        return f"mavplan: {record.levelname.lower()}: {text}"


class _StderrHandler(logging.Handler):
    """Writes each record as one line, above any progress bar."""

    def __init__(self, stream: TextIO, level: int) -> None:
        super().__init__(level)
        self.stream = stream
        self.setFormatter(_StderrFormatter())
        self.addFilter(lambda record: getattr(record, _STDERR, True))

    def emit(self, record: logging.LogRecord) -> None:
        from mavplan.cli.progress import write_line
        try:
            write_line(" ".join(self.format(record).split("\n")), self.stream)
        except Exception:  # noqa: BLE001 (logging must never end a command)
            self.handleError(record)


@contextmanager
def command_logging(args: argparse.Namespace, stream: TextIO | None = None
                    ) -> Iterator[logging.Logger]:
    """Attach the stderr (and --log-file) handlers to the mavplan and sitl loggers for the
    body of the `with`, then restore them as they were. Yields the "mavplan.cli" logger."""
    from mavplan.errors import InputError

    level = stderr_level(args)
    handlers: list[logging.Handler] = [_StderrHandler(stream or sys.stderr, level)]
    log_file = getattr(args, "log_file", None)
    if log_file is not None:
        try:
            file_handler = logging.FileHandler(log_file, mode="a", encoding="utf-8")
        except OSError as error:
            raise InputError(log_file, f"cannot write: {error.strerror or error}",
                             item="--log-file") from None
        file_handler.setLevel(LEVELS[args.log_level] if args.log_level else logging.DEBUG)
        file_handler.setFormatter(logging.Formatter(FILE_FORMAT))
        handlers.append(file_handler)
    loggers = [logging.getLogger(name) for name in LOGGER_NAMES]
    saved = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(min(h.level for h in handlers))
        for handler in handlers:
            logger.addHandler(handler)
    try:
        yield logging.getLogger("mavplan.cli")
    finally:
        for logger, old in zip(loggers, saved):
            for handler in handlers:
                logger.removeHandler(handler)
            logger.setLevel(old)
        for handler in handlers:
            handler.close()


def log_failure(logger: logging.Logger, text: str) -> None:
    """Record a failure line in --log-file only (the command prints it on stderr itself)."""
    logger.error(text, extra={_STDERR: False})

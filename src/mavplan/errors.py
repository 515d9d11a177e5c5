"""Errors the command line turns into one clear line and exit status 2.

Library code raises these; only `mavplan.cli` catches them, prints `str(error)` and exits.
"""

from __future__ import annotations

from pathlib import Path


class MavplanError(Exception):
    """Base class: an error a user can act on, shown as one line without a traceback."""

    exit_status = 2


class InputError(MavplanError):
    """Bad input: a file, an item in it, or an argument.

    `str()` reads `FILE: ITEM: PROBLEM`, e.g. `mission.plan: item 3: unsupported frame 11`.
    """

    def __init__(self, source: str | Path | None, problem: str, item: str | None = None) -> None:
        self.source = str(source) if source is not None else None
        self.item = item
        self.problem = problem
        parts = [p for p in (self.source, item, problem) if p]
        super().__init__(": ".join(parts))


class InfeasibleError(MavplanError):
    """The mission's limits cannot be met: names the segment and the limit."""

    def __init__(self, problem: str, segment: int | None = None, limit: str | None = None,
                 source: str | Path | None = None) -> None:
        self.segment = segment
        self.limit = limit
        where = [str(source)] if source is not None else []
        if segment is not None:
            where.append(f"segment {segment}")
        if limit is not None:
            where.append(f"limit {limit}")
        super().__init__(": ".join(where + [problem]))


class LinkError(MavplanError):
    """A MAVLink peer did not answer in time, refused, or the link was lost."""

    exit_status = 1

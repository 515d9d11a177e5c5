"""Progress display of every long command (fly, demo, replay, upload, download): one
implementation, on tqdm.

On a terminal a tqdm bar is redrawn in place with the elapsed time and the ETA (tqdm's
smoothed rate); messages are written above it (`write_line`) without breaking it. When the
stream is not a terminal (a pipe, a file, CI) there is no bar and no control character:
a plain line every `line_interval_s` seconds (the first after one interval, so a quick
transfer prints one line), one when the phase changes and one at the end, with the same
figures (tqdm's `format_meter`)::

    flying: 12.3/94.7 s (13 %), 00:03 elapsed, 00:21 left, segment 2/5, ...

The value shown never exceeds the total (a flight past its plan's end still reads
94.7/94.7 s). tqdm is imported when a display is first drawn, not when `mavplan` starts.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

DEFAULT_LINE_INTERVAL_S = 5.0


def write_line(text: str, stream: TextIO | None = None) -> None:
    """Write one line to `stream` (stderr); on a terminal any progress bar on it is cleared
    first and redrawn after, so messages and the bar do not overwrite each other."""
    stream = stream if stream is not None else sys.stderr
    if _isatty(stream):
        from tqdm import tqdm
        tqdm.write(text, file=stream)
    else:
        stream.write(text + "\n")
    stream.flush()


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):   # a closed or odd stream: no bar
        return False


def _terminal_width(stream: TextIO) -> int:
    """Columns of the terminal behind `stream` (0 when it does not say: a bare pty)."""
    import os
    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 0


class Progress:
    """One progress display: `update(done, ...)` with the absolute amount done of `total`
    (in `unit`, shown with `decimals`); `label` names the phase, a changed label starts the
    elapsed time and the ETA anew; `status` is free text after the figures. Disabled
    (`enabled=False`, e.g. with -q) it shows nothing. Use as a context manager or call
    `close()`."""

    def __init__(self, label: str, total: float | None = None, *, unit: str = "",
                 decimals: int = 0, stream: TextIO | None = None, enabled: bool = True,
                 line_interval_s: float = DEFAULT_LINE_INTERVAL_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.label = label
        self.total = total
        self.unit = unit
        self.decimals = decimals
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = enabled and _isatty(self.stream)
        self.line_interval_s = line_interval_s
        self.clock = clock
        self.done = 0.0
        self.status = ""
        self._started = clock()
        self._next_line = self._started + line_interval_s
        self._bar: Any = None
        self._shown_final = False
        self._updated = False

    # ------------------------------------------------------------------ updates
    def update(self, done: float, *, total: float | None = None, label: str | None = None,
               status: str | None = None) -> None:
        if not self.enabled:
            return
        if label is not None and label != self.label:
            self._new_phase(label)
        if total is not None:
            self.total = total
        if status is not None:
            self.status = status
        self.done = self._clamped(done)
        self._updated = True
        if self.tty:
            self._draw_bar()
        elif (self._finished() and not self._shown_final) or self.clock() >= self._next_line:
            self._plain_line()

    def close(self) -> None:
        """End the display: the bar is left on its own line; a plain display prints its
        last figures if they were not printed yet."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif not self.tty and self._updated and not self._shown_final:
            self._plain_line()
        self._updated = False

    def flush(self) -> None:
        """Off a terminal, print the figures not printed yet (before a message, so the lines
        keep their order); on a terminal the bar is current already."""
        if self.enabled and not self.tty and self._updated:
            self._plain_line()

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ text
    def text(self) -> str:
        """The current figures as one plain line (what a non-terminal display prints)."""
        from tqdm import tqdm

        elapsed = self.clock() - self._started
        total = self.total
        if total is None or total <= 0:
            percent = 100.0 if total is not None else math.nan
        else:
            percent = 100.0 * self.done / total
        rate = self.done / elapsed if elapsed > 0 and self.done > 0 else None
        shown_total = "?" if total is None else f"{total:.{self.decimals}f}"
        share = "" if math.isnan(percent) else f" ({percent:.0f} %)"
        unit = f" {self.unit}" if self.unit else ""
        bar_format = (f"{{desc}}: {self.done:.{self.decimals}f}/{shown_total}{unit}{share}, "
                      "{elapsed} elapsed, {remaining} left{postfix}")
        return tqdm.format_meter(self.done, total if total and total > 0 else None, elapsed,
                                 prefix=self.label, unit=self.unit, rate=rate,
                                 postfix=self.status or None, bar_format=bar_format)

    # ------------------------------------------------------------------ helpers
    def _clamped(self, done: float) -> float:
        value = float(done) if math.isfinite(done) else 0.0
        value = max(value, 0.0)
        return min(value, self.total) if self.total is not None and self.total >= 0 else value

    def _finished(self) -> bool:
        return self.total is not None and self.done >= self.total

    def _new_phase(self, label: str) -> None:
        self.close()                     # the last figures of the phase that ends
        self.label = label
        self.done = 0.0
        self._started = self.clock()
        self._next_line = self._started + self.line_interval_s
        self._shown_final = False

    def _plain_line(self) -> None:
        write_line(self.text(), self.stream)
        self._updated = False
        self._next_line = self.clock() + self.line_interval_s
        self._shown_final = self._finished()

    def _draw_bar(self) -> None:
        from tqdm import tqdm

        if self._bar is None:
            figures = (f"{{n:.{self.decimals}f}}/{{total:.{self.decimals}f}}"
                       if self.total is not None else f"{{n:.{self.decimals}f}}")
            unit = f" {self.unit}" if self.unit else ""
            width = _terminal_width(self.stream)
            self._bar = tqdm(total=self.total, desc=self.label, unit=self.unit,
                             file=self.stream, dynamic_ncols=width > 0,
                             ncols=None if width > 0 else 80, leave=True,
                             mininterval=0.1, bar_format=(
                                 "{desc}: {percentage:3.0f}%|{bar}| " + figures + unit +
                                 " [{elapsed}<{remaining}]{postfix}"))
        bar = self._bar
        if self.total is not None and bar.total != self.total:
            bar.total = self.total
        bar.set_postfix_str(self.status, refresh=False)
        bar.update(self.done - bar.n)
        if self._finished():
            bar.refresh()


class FlightDisplay:
    """`fly`'s and `demo`'s progress: `progress(reading)` takes a FlightProgress (plan time
    of the plan's duration, phase, segment, distance to the next waypoint, tracking error),
    `event(text)` logs one message above the bar."""

    def __init__(self, stream: TextIO | None = None, enabled: bool = True) -> None:
        import logging

        self.log = logging.getLogger("mavplan.fly")
        self.bar = Progress("take-off", None, unit="s", decimals=1, stream=stream,
                            enabled=enabled)

    def progress(self, reading: Any) -> None:
        self.bar.update(reading.plan_time_s, total=reading.duration_s, label=reading.phase,
                        status=(f"segment {reading.segment}/{reading.segments}, next waypoint "
                                f"{reading.distance_to_next_m:.2f} m, tracking error "
                                f"{reading.tracking_error_m:.2f} m"))

    def event(self, text: str) -> None:
        self.bar.flush()
        self.log.info(text)

    def close(self) -> None:
        self.bar.close()


def transfer_progress(label: str, stream: TextIO | None = None, enabled: bool = True
                      ) -> Callable[[str, int, int], None]:
    """The mission protocol's progress(stage, done, total) callback for upload/download:
    one bar per stage ("upload", then "verify" when the upload is read back and compared;
    "download")."""
    bar = Progress(label, None, unit="items", stream=stream, enabled=enabled)
    finished: set[tuple[str, int]] = set()

    def show(stage: str, done: int, total: int) -> None:
        if (stage, total) in finished:   # the protocol may report its last item twice
            return
        bar.update(done, total=total, label=f"{label} {stage}")
        if done >= total:
            finished.add((stage, total))
            bar.close()
    return show


def replay_progress(stream: TextIO | None = None, enabled: bool = True
                    ) -> tuple[Callable[[int, int, float], None], Progress]:
    """`replay`'s progress(done, total, log_s) callback, in packets, and its display (to
    close)."""
    bar = Progress("replay", None, unit="packets", stream=stream, enabled=enabled)

    def show(done: int, total: int, log_s: float) -> None:
        bar.update(done, total=total, status=f"{log_s:.1f} s of log")
    return show, bar

"""The one progress display (mavplan.cli.progress, on tqdm): plain lines with an ETA when the
stream is not a terminal, a tqdm bar on a real terminal (a pseudo-terminal here), and never a
value above the total."""

from __future__ import annotations

import fcntl
import io
import logging
import os
import pty
import re
import select
import struct
import termios

from mavplan.cli.output import command_logging
from mavplan.cli.progress import FlightDisplay, Progress, transfer_progress, write_line
from mavplan.link.flight_summary import FlightProgress


class Clock:
    """Simulated wall time for the display's intervals and ETA."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_plain_lines_every_interval_with_an_eta_and_one_at_the_end() -> None:
    stream, clock = io.StringIO(), Clock()
    bar = Progress("flying", 100.0, unit="s", decimals=1, stream=stream, clock=clock,
                   line_interval_s=5.0)
    for step in range(1, 41):                # 2.5 plan s per wall s, updates every 0.25 s
        clock.now += 0.25
        bar.update(step * 0.625, status=f"segment {step // 10 + 1}/5")
    bar.close()
    lines = stream.getvalue().splitlines()
    assert "\r" not in stream.getvalue() and "\x1b" not in stream.getvalue()
    assert lines == [
        "flying: 12.5/100.0 s (12 %), 00:05 elapsed, 00:35 left, segment 3/5",
        "flying: 25.0/100.0 s (25 %), 00:10 elapsed, 00:30 left, segment 5/5",
    ]


def test_a_flight_past_the_plan_end_never_shows_more_than_the_plan() -> None:
    stream, clock = io.StringIO(), Clock()
    display = FlightDisplay(stream)
    display.bar.clock = clock
    for t in (0.0, 50.0, 94.7, 95.3, 96.0):  # the end settle runs past the plan's end
        clock.now += 1.0
        display.progress(FlightProgress("flying", 5, 5, t, 94.7, 0.4, 0.02))
    display.close()
    text = stream.getvalue()
    shown = [float(v) for v in re.findall(r"(\d+\.\d)/94\.7 s", text)]
    assert shown and max(shown) == 94.7 and "95.3" not in text
    assert text.count("94.7/94.7 s (100 %)") == 1    # the end is printed once
    assert FlightProgress("flying", 5, 5, 95.3, 94.7, 0.4, 0.02).line().count("94.7/94.7") == 1


def test_a_phase_change_prints_the_last_figures_and_restarts_the_eta() -> None:
    stream, clock = io.StringIO(), Clock()
    bar = Progress("take-off", 10.0, unit="s", decimals=1, stream=stream, clock=clock)
    clock.now += 2.0
    bar.update(0.0, label="take-off", status="climbing")
    clock.now += 1.0
    bar.update(1.0, label="flying", total=10.0)
    clock.now += 1.0
    bar.update(2.0)
    bar.close()
    lines = stream.getvalue().splitlines()
    assert lines[0].startswith("take-off: 0.0/10.0 s (0 %), 00:03 elapsed, ? left")
    assert lines[1] == "flying: 2.0/10.0 s (20 %), 00:01 elapsed, 00:04 left, climbing"


def test_quick_transfers_print_one_line_per_stage_and_quiet_prints_nothing() -> None:
    stream = io.StringIO()
    show = transfer_progress("campus.waypoints", stream)
    for done in range(0, 6):
        show("upload", done, 5)
    show("upload", 5, 5)                         # the protocol may repeat its last report
    for done in range(1, 6):
        show("download", done, 5)
    lines = stream.getvalue().splitlines()
    assert [line.split(",")[0] for line in lines] == [
        "campus.waypoints upload: 5/5 items (100 %)",
        "campus.waypoints download: 5/5 items (100 %)"]
    quiet = io.StringIO()
    show = transfer_progress("x", quiet, enabled=False)
    show("upload", 5, 5)
    assert quiet.getvalue() == ""


def _read_all(fd: int) -> str:
    chunks = []
    while select.select([fd], [], [], 0.2)[0]:
        data = os.read(fd, 65536)
        if not data:
            break
        chunks.append(data)
    return b"".join(chunks).decode("utf-8", "replace")


def test_on_a_terminal_a_tqdm_bar_with_eta_and_messages_above_it() -> None:
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 100 columns
    terminal = os.fdopen(slave, "w", encoding="utf-8", buffering=1)
    try:
        assert terminal.isatty()
        bar = Progress("replay", 200, unit="packets", stream=terminal)
        bar.update(50)
        write_line("a message", terminal)
        bar.update(200)
        bar.close()
        screen = _read_all(master)
    finally:
        terminal.close()
        os.close(master)
    assert "\r" in screen and "%|" in screen                   # a bar redrawn in place
    assert re.search(r"\rreplay:   0%\|\s+\| 0/200 packets \[00:00<\?\]", screen)
    assert re.search(r"\rreplay: 100%\|█+\| 200/200 packets \[\d\d:\d\d<00:00\]", screen)
    assert "a message" in screen
    assert all(len(line) <= 100 for line in re.split(r"[\r\n]", screen))  # fits the terminal


def test_log_messages_go_through_the_same_display(capsys) -> None:
    import argparse

    args = argparse.Namespace(quiet=False, verbose=False, log_level=None, log_file=None)
    with command_logging(args):
        logging.getLogger("mavplan.fly").info("arming and taking off to 8.0 m")
        logging.getLogger("mavplan.link").debug("not shown at the default level")
        logging.getLogger("mavplan.link").warning("vehicle is busy")
    assert capsys.readouterr().err.splitlines() == [
        "arming and taking off to 8.0 m", "mavplan: warning: vehicle is busy"]

"""A report that never misleads: only tlogs are read, and times are the vehicle's."""

from __future__ import annotations

import json
import math
import random
from pathlib import Path

import numpy as np
import pytest

from mavplan.cli.main import main
from mavplan.report.build import build_report
from mavplan.report.clock import CLOCK_TOLERANCE_S, fit_report_clock
from mavplan.tlog.synthetic import START_US, flight_packets
from mavplan.tlog.writer import tlog_bytes


@pytest.mark.parametrize("name, content", [
    ("mission.plan", json.dumps({"fileType": "Plan", "mission": {"items": []}}).encode()),
    ("empty.tlog", b""),
    ("notes.txt", "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.39\t8.54\t488\t1\n".encode()),
    ("noise.bin", random.Random(7).randbytes(200_000)),
])
def test_anything_but_a_tlog_is_refused_and_nothing_written(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str, content: bytes) -> None:
    path = tmp_path / name
    path.write_bytes(content)
    out = tmp_path / "out"
    assert main(["report", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{path}: " in err[0] and "tlog" in err[0], err
    assert not out.exists()


def test_a_log_of_mostly_garbage_is_refused(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    """A few records at the start of a large binary file (a firmware image, a zip that holds
    a log) do not make it a tlog."""
    path = tmp_path / "image.tlog"
    path.write_bytes(tlog_bytes(flight_packets(1.0)) + random.Random(3).randbytes(500_000))
    assert main(["report", str(path), "-o", str(tmp_path / "out")]) == 2
    assert "bytes are MAVLink records with a valid checksum" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def _fast_sitl_log(path: Path, speed: float, duration_s: float = 60.0) -> None:
    """The synthetic flight as `sitl --speed K` logs it: the vehicle's clock (its time stamps)
    runs `speed` times faster than the ground station's, which stamps the records."""
    packets = flight_packets(duration_s)
    path.write_bytes(tlog_bytes((START_US + round((t - START_US) / speed), p)
                                for t, p in packets))


def test_durations_and_times_are_on_the_vehicle_clock(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "fast.tlog"
    _fast_sitl_log(log, 5.0)
    assert main(["report", str(log), "-o", str(tmp_path / "r"), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["clock"]["source"] == "vehicle"
    assert report["clock"]["rate"] == pytest.approx(5.0, rel=1e-4)
    assert report["duration_s"] == pytest.approx(60.0, abs=0.01)
    assert report["log_duration_s"] == pytest.approx(12.0, abs=0.01)
    # armed 0.5 .. 59.5 s of vehicle time; the heartbeats come once a vehicle second
    assert report["flight"]["armed_time_s"] == pytest.approx(59.0, abs=1.01)
    assert report["mission"]["items_reached"][0]["t_s"] == pytest.approx(30.0, abs=0.01)
    # speed is the vehicle's (m per vehicle second), and so is the time axis: one lap of
    # the 50 m circle in 0.6 × 60 s of vehicle time
    lap_speed = 50.0 * 2 * math.pi / 36.0
    assert report["flight"]["max_ground_speed_m_s"] == pytest.approx(lap_speed, abs=0.05)
    modes = report["modes"]
    assert [m["mode"] for m in modes] == ["GUIDED", "AUTO", "RTL"]
    assert modes[1]["t_s"] == pytest.approx(5.0, abs=0.01)
    assert modes[1]["duration_s"] == pytest.approx(49.0, abs=0.01)
    markdown = (tmp_path / "r" / "summary.md").read_text()
    assert "duration 60.0 s" in markdown
    assert "vehicle clock (time_boot_ms), 5× the log's clock" in markdown
    assert "the log's own timestamps span 12.0 s" in markdown


def test_the_text_summary_states_the_clock(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "fast.tlog"
    _fast_sitl_log(log, 5.0, 20.0)
    assert main(["report", str(log), "-o", str(tmp_path / "r"), "--no-plots"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert ": 20.0 s, " in lines[0]
    assert lines[1] == "times on the vehicle clock (time_boot_ms), 5× the log's clock"


def test_clock_fit_falls_back_to_the_log_clock_and_says_why() -> None:
    log_s = np.arange(100) * 0.1
    assert fit_report_clock(log_s, 7.0 + 2.0 * log_s).rate == pytest.approx(2.0)
    assert fit_report_clock(log_s[:5], log_s[:5]).note == "no vehicle time stamps"
    restarted = np.where(log_s < 4.0, 100.0 + log_s, log_s - 4.0)
    clock = fit_report_clock(log_s, restarted)
    assert clock.source == "log" and clock.rate == 1.0
    assert clock.note == "the vehicle clock restarted 4.0 s into the log"
    assert fit_report_clock(log_s, np.full(100, 3.0)).note == "the vehicle clock stood still"
    stray = 10.0 + log_s + np.where(np.arange(100) % 10 == 0, 3 * CLOCK_TOLERANCE_S, 0.0)
    clock = fit_report_clock(log_s, np.sort(stray))
    assert clock.source == "log" and "stray" in clock.note
    # a little jitter of the record times (link delay) keeps the vehicle clock
    jitter = np.random.default_rng(1).uniform(0.0, 0.2, 100)
    assert fit_report_clock(log_s + jitter, 10.0 + log_s).source == "vehicle"


def test_a_log_without_vehicle_time_stamps_keeps_its_own_clock(tmp_path: Path) -> None:
    packets = [(t, p) for t, p in flight_packets(10.0)
               if p[7] not in (33, 32)]   # no GLOBAL_POSITION_INT (33), LOCAL_POSITION_NED (32)
    log = tmp_path / "plain.tlog"
    log.write_bytes(tlog_bytes(packets))
    report = build_report(log, tmp_path / "r", plots_wanted=False)
    assert report["clock"] == {"source": "log", "rate": 1.0, "note": "no vehicle time stamps",
                               "text": "log clock (no vehicle time stamps)"}
    assert report["duration_s"] == report["log_duration_s"]

"""`mavplan campaign`: outputs, and bad input refused in one line with nothing written."""

from __future__ import annotations

import csv
import json
import socket
import time
from pathlib import Path

import pytest

from mavplan.cli.main import main


def _closed_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_writes_the_table_summary_and_plots(short_mission: Path, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    status = main(["campaign", str(short_mission), "--runs", "2", "--wind", "3,-2",
                   "--gusts", "1.5", "--latency", "30±10", "--loss", "0.02", "--seed", "5",
                   "--workers", "2", "-o", str(out)])
    assert status == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("campaign: 2 runs, 2 completed;") and "real time" in line
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert [row["outcome"] for row in rows] == ["completed", "completed"]
    assert {float(row["wind_north_m_s"]) for row in rows} == {3.0}
    summary = json.loads((out / "summary.json").read_text())
    rms = summary["figures"]["rms_tracking_error_m"]
    assert summary["runs"] == 2 and summary["outcomes"] == {"completed": 2}
    assert rms["p50"] <= rms["p95"] <= rms["p99"] <= rms["worst"]
    assert rms["worst_seed"] in {int(row["seed"]) for row in rows}
    assert summary["figures"]["min_fence_clearance_m"]["worst"] is None   # no fence
    assert (out / "distributions.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("arguments, problem", [
    (["--wind-random", "speed=0:5,gust=0:1"], "unknown key 'gust'"),
    (["--loss", "1"], "--loss"),
    (["--loss", "-0.1"], "--loss"),
    (["--latency", "40±90"], "--latency"),
    (["--scheduler", "http://x:1"], "--scheduler"),
    (["--outage", "2"], "--outage"),
    (["--autopilot", "inav"], "--autopilot"),
    (["--outage", "2,0"], "--outage"),
    (["--outage", "nan,3"], "--outage"),
])
def test_bad_arguments_exit_2_in_one_line(short_mission: Path, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str],
                                          arguments: list[str], problem: str) -> None:
    out = tmp_path / "out"
    status = main(["campaign", str(short_mission), "--runs", "2", *arguments, "-o", str(out)])
    error = capsys.readouterr().err.strip()
    assert status == 2 and problem in error and len(error.splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("runs", ["0", "-3", "2.5"])
def test_runs_must_be_a_positive_whole_number(short_mission: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str],
                                              runs: str) -> None:
    status = main(["campaign", str(short_mission), "--runs", runs, "-o", str(tmp_path / "o")])
    error = capsys.readouterr().err.strip()
    assert status == 2 and "--runs" in error and len(error.splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_a_scheduler_that_does_not_answer_exits_1_quickly(short_mission: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    started = time.monotonic()
    status = main(["campaign", str(short_mission), "--runs", "2", "--scheduler",
                   f"tcp://127.0.0.1:{_closed_port()}", "--scheduler-timeout", "1",
                   "-o", str(out)])
    error = capsys.readouterr().err.strip()
    assert status == 1 and "did not answer within 1 s" in error
    assert len(error.splitlines()) == 1
    assert time.monotonic() - started < 20
    assert not out.exists()


def test_outages_show_link_lost_runs_with_their_seeds(short_mission: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    status = main(["campaign", str(short_mission), "--runs", "4", "--outage", "4,3",
                   "--seed", "2", "--autopilot", "px4", "-o", str(out)])
    assert status == 0, capsys.readouterr().err
    rows = list(csv.DictReader((out / "runs.csv").open()))
    summary = json.loads((out / "summary.json").read_text())
    lost = [row for row in rows if row["outcome"] == "link lost"]
    assert lost and summary["outcomes"]["link lost"] == len(lost)
    assert {int(row["seed"]) for row in lost} <= set(summary["not_completed_seeds"])
    assert all(float(row["link_down_s"]) > 1.0 for row in lost)   # past the 1 s timeout
    assert summary["campaign"]["outage_rate_per_min"] == 4.0
    assert summary["campaign"]["autopilot"] == "px4"

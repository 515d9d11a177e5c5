"""`mavplan report` on every real tlog and on synthetic flights with known figures."""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path
from typing import Any

import pytest

from mavplan.cli.main import main
from mavplan.report.build import build_report
from mavplan.tlog.synthetic import flight_packets
from mavplan.tlog.writer import tlog_bytes

# name: (sysid, vehicle type, modes seen in order, mission items reached, max rel alt m ±1,
#        duration s, bad packets)
GOLDEN = {
    "bruno_20211202-132614.tlog": (10, "MAV_TYPE_QUADROTOR",
                                   ["STABILIZE", "ALT_HOLD", "LOITER", "AUTO"], 36, 31, 479, 0),
    # 630 s of log; its vehicle clock (the report's) runs 0.098 % slower: 629.35 s
    "codelever_2013-10-13_18-50-10.tlog": (1, "MAV_TYPE_QUADROTOR",
                                           ["STABILIZE", "LOITER", "AUTO"], 26, 101, 629, 0),
    "dronekit_flight.tlog": (1, "MAV_TYPE_QUADROTOR", ["STABILIZE", "LOITER", "AUTO", "RTL"], 0,
                             13, 1377, 1314),
    "uavlogviewer_vtol.tlog": (1, "MAV_TYPE_FIXED_WING", ["QLOITER", "CIRCLE", "GUIDED", "QLAND"],
                               2, 63, 208, 0),
    "ardusub_small.tlog": (1, "MAV_TYPE_SUBMARINE", ["MANUAL"], 0, 0, 263, 4),
    "bruno_2021-12-08-14-59-44.tlog": (10, "MAV_TYPE_QUADROTOR", ["STABILIZE"], 0, 7, 326, 0),
}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def reports(testdata: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("reports")
    return {name: (build_report(testdata / "tlogs" / name, out / name), out / name)
            for name in GOLDEN}


def _png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == PNG_MAGIC
    return struct.unpack(">II", data[16:24])


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_real_tlog_report(reports: dict[str, Any], name: str) -> None:
    sysid, kind, modes, reached, max_alt, duration, bad = GOLDEN[name]
    report, folder = reports[name]
    assert report["vehicle"]["sysid"] == sysid and report["vehicle"]["compid"] == 1
    assert report["vehicle"]["type"] == kind
    assert report["vehicle"]["autopilot"] == "MAV_AUTOPILOT_ARDUPILOTMEGA"
    assert report["modes_seen"] == modes
    assert report["mission"]["reached_count"] == reached
    assert abs(report["flight"]["max_altitude_rel_m"] - max_alt) < 1.0
    assert round(report["duration_s"]) == duration
    assert report["link"]["bad_crc"] + report["link"]["unknown_msgid"] == bad
    for key in ("track", "altitude_speed", "modes"):
        data = (folder / report["files"][key]).read_bytes()
        width, height = _png_size(data)
        assert width >= 600 and height >= 150 and len(data) > 10_000
    on_disk = json.loads((folder / "summary.json").read_text())
    assert on_disk["modes_seen"] == modes
    markdown = (folder / "summary.md").read_text()
    assert "![Track](track.png)" in markdown and "## Link quality" in markdown


def test_real_flight_figures(reports: dict[str, Any]) -> None:
    bruno = reports["bruno_20211202-132614.tlog"][0]
    # An AUTO survey of ~2.5 km at up to 10 m/s, armed 30 s .. 469 s.
    assert 2300 < bruno["flight"]["distance_m"] < 2600
    assert 9.5 < bruno["flight"]["max_ground_speed_m_s"] < 10.5
    assert [a["armed"] for a in bruno["arming"]] == [False, True, False]
    assert abs(bruno["flight"]["armed_time_s"] - 439.0) < 1.0
    assert any("Failsafe" in f["what"] for f in bruno["failsafes"])
    assert all(w["severity"] in ("EMERGENCY", "ALERT", "CRITICAL", "ERROR", "WARNING")
               for w in bruno["warnings"])
    assert bruno["mission"]["source"] == "MISSION_ITEM_REACHED"
    # The 2013 firmware announced progress only as STATUSTEXT "Reached Command #n".
    codelever = reports["codelever_2013-10-13_18-50-10.tlog"][0]
    assert codelever["mission"]["source"] == "STATUSTEXT"
    assert [r["seq"] for r in codelever["mission"]["items_reached"]] == list(range(1, 27))
    assert all("\x00" not in w["text"] for w in codelever["warnings"])
    dronekit = reports["dronekit_flight.tlog"][0]
    assert dronekit["link"]["bad_crc_by_msgid"] == {"142": 1314}
    assert dronekit["link"]["max_gap_s"] > 5.0
    mixed = reports["bruno_2021-12-08-14-59-44.tlog"][0]
    assert (mixed["link"]["mavlink1"], mixed["link"]["mavlink2"]) == (1079, 17872)
    assert mixed["flight"]["distance_scope"] == "whole log"  # never armed


SCHEMA = {
    "schema": str, "tlog": str, "start_utc": (str, type(None)), "duration_s": float,
    "vehicle": dict,
    "flight": dict, "modes": list, "modes_seen": list, "arming": list, "mission": dict,
    "failsafes": list, "warnings": list, "link": dict, "message_counts": dict, "plan": type(None),
    "files": dict,
}
FLIGHT_KEYS = {"track_source", "track_samples", "origin", "distance_m", "distance_scope",
               "max_ground_speed_m_s", "max_vertical_speed_m_s", "max_altitude_rel_m",
               "min_altitude_rel_m", "max_distance_from_origin_m", "armed_time_s"}
LINK_KEYS = {"records", "good_packets", "bad_crc", "bad_crc_by_msgid", "unknown_msgid",
             "garbage_bytes", "truncated_tail_bytes", "backward_jumps",
             "largest_backward_jump_s", "mavlink1", "mavlink2", "signed", "telemetry_gaps",
             "telemetry_gap_count", "max_gap_s", "seq_lost", "seq_loss_pct"}


def _synthetic(path: Path, gap_at_s: float | None = None) -> None:
    packets = flight_packets(60.0)
    if gap_at_s is not None:
        cut = 1_700_000_000_000_000 + int(gap_at_s * 1e6)
        packets = [(t, p) for t, p in packets if not cut <= t < cut + 3_000_000]
    path.write_bytes(tlog_bytes(packets))


def test_cli_json_schema_and_synthetic_figures(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    log = tmp_path / "synthetic.tlog"
    _synthetic(log, gap_at_s=30.0)
    assert main(["report", str(log), "-o", str(tmp_path / "out"), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    for key, kind in SCHEMA.items():
        assert isinstance(report[key], kind), key
    assert set(report["flight"]) == FLIGHT_KEYS and set(report["link"]) == LINK_KEYS
    assert report["schema"] == "mavplan.flight-report/1"
    assert report == json.loads((tmp_path / "out" / "summary.json").read_text())
    f = report["flight"]
    # Circle of 50 m radius, one lap over 0.6 × 60 s, flown 5..54 s, 20 m up.
    speed = 50.0 * 2 * math.pi / 36.0
    assert abs(f["max_ground_speed_m_s"] - speed) < 0.05
    assert abs(f["max_altitude_rel_m"] - 20.0) < 0.01
    # The arc, then RTL's straight line home from the last circle point (54 s).
    end = 2 * math.pi * 49.0 / 36.0
    home_leg = math.hypot(50 * math.sin(end), 50 * (1 - math.cos(end)))
    assert abs(f["distance_m"] - (speed * 49.0 + home_leg)) < 3.0
    assert report["modes_seen"] == ["GUIDED", "AUTO", "RTL"]
    assert [a["armed"] for a in report["arming"]] == [False, True, False]
    assert report["mission"]["items_reached"] == [{"t_s": pytest.approx(30.0, abs=1e-3),
                                                   "seq": 1}] or \
        report["mission"]["reached_count"] == 0  # the 3 s cut may remove it
    gaps = report["link"]["telemetry_gaps"]
    assert len(gaps) == 1 and abs(gaps[0]["length_s"] - 3.02) < 0.03
    assert abs(gaps[0]["t_s"] - 29.98) < 0.03


def test_synthetic_warning_and_reached(tmp_path: Path) -> None:
    log = tmp_path / "clean.tlog"
    _synthetic(log)
    report = build_report(log, tmp_path / "r", plots_wanted=False)
    # on the vehicle clock (time_boot_ms, whole ms), fitted against the log's: within 1 ms
    assert report["mission"]["items_reached"] == [{"t_s": pytest.approx(30.0, abs=1e-3),
                                                   "seq": 1}]
    assert report["clock"]["source"] == "vehicle"
    assert report["clock"]["rate"] == pytest.approx(1.0, abs=1e-5)
    assert [w["text"] for w in report["warnings"]] == ["Synthetic battery warning"]
    assert report["link"]["telemetry_gaps"] == [] and report["link"]["seq_lost"] == 0
    assert report["files"] == {"markdown": "summary.md", "json": "summary.json"}


def test_cli_bad_input_writes_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "never"
    assert main(["report", str(tmp_path / "missing.tlog"), "-o", str(out)]) == 2
    assert "cannot read tlog" in capsys.readouterr().err
    assert not out.exists()

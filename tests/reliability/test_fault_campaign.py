"""Fault injection: each campaign scenario of bench/reliability.py, once or twice, seeded.

The bench runs each scenario 20+ times for the published table; these runs check the same
properties on fixed seeds: nothing lost, the figures sane."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import reliability  # noqa: E402


def test_200_item_mission_under_30_percent_loss_is_whole_or_refused(tmp_path) -> None:
    seed = 2
    result = reliability.mission_transfer(seed, tmp_path)
    print(f"\nseed {seed}: {result.detail} {result.figures}")
    assert result.lost == [] and result.passed
    if result.figures["failed_cleanly"]:
        assert "after 5 retries" in result.detail
    else:
        assert result.detail.startswith("vehicle holds the new mission; uploaded, verified")
    assert result.figures["dropped"] > 100


def test_fly_under_loss_and_latency_completes_with_tracking_error(tmp_path) -> None:
    result = reliability.fly_lossy(3, tmp_path)
    print(f"\n{result.detail} {result.figures}")
    assert result.passed and result.lost == []
    assert result.detail.startswith("completed: plan flown")
    assert result.figures["dropped"] > 50
    # The relay adds 30-70 ms of vehicle time each way (6-14 ms wall at 5x): TIMESYNC
    # measures a round trip of about twice that, and setpoints are computed ahead by
    # about the mean delay of both ways (roughly 80 ms of vehicle time).
    # (the upper bounds leave room for a loaded machine's own delays)
    assert 12.0 < result.figures["round_trip_ms"] < 60.0
    assert 50.0 < result.figures["lead_ms"] < 200.0
    # Without the lead this flight tracks at about 0.57 m RMS (the "lossy-nolead" row).
    assert 0.0 < result.figures["rms_m"] < 0.2


def test_link_cut_triggers_the_vehicle_failsafe_and_no_blind_streaming(tmp_path) -> None:
    result = reliability.link_cut(4, tmp_path)
    print(f"\n{result.detail} {result.figures}")
    assert result.passed and result.lost == []
    assert "link lost" in result.detail or "failsafe" in result.detail
    assert "heard again after 3." in result.detail or "failsafe" in result.detail
    assert result.figures["blind_setpoints"] == 0 and result.figures["commands"] == 0
    assert "vehicle then in AUTO.LAND" in result.detail
    # COM_OF_LOSS_T is 1 s: the failsafe acts about then, and the ground station ends its
    # stream after as long a silence (plus a tick or two), with fly's defaults
    assert 0.9 <= result.figures["failsafe_s"] <= 1.6
    assert 0.9 <= result.figures["stopped_s"] < 1.6


def test_link_cut_during_the_end_action_sends_no_command_once_the_stream_ended(tmp_path) -> None:
    """The end-of-plan LAND goes out just inside the cut and is lost; its re-sends would
    reach the vehicle after the cut, in its failsafe: none is sent once the stream ended."""
    plan = reliability.fault_plan(tmp_path)
    result = reliability.link_cut(8, tmp_path, cut_at_s=plan.duration_s + 0.8)
    print(f"\n{result.detail} {result.figures}")
    assert result.passed and result.lost == []
    assert result.figures["commands"] == 0 and result.figures["blind_setpoints"] == 0
    assert "link lost" in result.detail and "vehicle then in AUTO.LAND" in result.detail


def test_link_dropout_under_the_setpoint_timeout_is_ridden_out(tmp_path) -> None:
    result = reliability.link_dropout(4, tmp_path)
    print(f"\n{result.detail} {result.figures}")
    assert result.passed and result.lost == []
    assert result.detail.startswith("dropout at plan t=") and "completed: plan flown" in result.detail


def test_killed_ground_station_leaves_a_landed_vehicle_and_a_whole_tlog(tmp_path) -> None:
    result = reliability.gcs_killed(5, tmp_path, kill_after_s=1.5)
    print(f"\n{result.detail} {result.figures}")
    assert result.passed and result.lost == []
    assert 0.9 <= result.figures["failsafe_s"] <= 1.6
    assert result.figures["records"] > 200 and result.figures["tlog_gap_s"] < 0.5


def test_vehicle_restart_is_reported_and_stops_the_flight(tmp_path) -> None:
    result = reliability.vehicle_restart(6, tmp_path)
    print(f"\n{result.detail} {result.figures}")
    assert result.passed and result.lost == []
    assert "time_boot_ms went back" in result.detail


def test_table_lists_every_run_and_what_was_lost() -> None:
    ok = reliability.RunResult(7, True, figures={"rms_m": 0.2, "max_m": 0.4})
    bad = reliability.RunResult(8, False, ["flight link lost"], figures={"rms_m": 0.3})
    text = reliability.table({"lossy": [ok, bad]}, "python bench/reliability.py --runs 2")
    row = text.splitlines()[2]
    assert row.startswith("| `fly` under loss and latency |") and "| 2 | 1 |" in row
    assert "seed 8: flight link lost" in row and "| 7, 8 |" in row
    assert text.rstrip().endswith("`python bench/reliability.py --runs 2`.")


def test_vehicle_restart_during_the_end_action_is_reported_as_a_restart(tmp_path) -> None:
    """The new vehicle answers the end-of-plan LAND with a refusal: still a restart, and
    nothing is commanded to the rebooted vehicle."""
    plan = reliability.fault_plan(tmp_path)
    result = reliability.vehicle_restart(7, tmp_path, restart_at_s=plan.duration_s - 0.3)
    print(f"\n{result.detail} {result.figures}")
    assert result.passed and result.lost == []
    assert "vehicle restarted" in result.detail and "failsafe is in charge" in result.detail

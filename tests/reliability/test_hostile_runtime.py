"""Hostile input at run time: resource bombs in tlogs, absurd timestamps in replays, a
simulator given non-finite state, outputs that alias inputs or devices. Each test asserts
the exact counted outcome; none measures wall time (bench/attack_campaign.py does)."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from mavplan.tlog import Tlog
from mavplan.tlog.synthetic import flight_packets
from mavplan.tlog.walk import walk_records
from mavplan.tlog.writer import tlog_bytes

GARBAGE_BYTES = 5_000_000


def _good_prefix(records: int = 50) -> bytes:
    return tlog_bytes(flight_packets(2.0)[:records])


def test_five_megabytes_of_start_markers_after_a_good_log_are_one_counted_skip() -> None:
    # Every byte is a MAVLink 2 start marker, none preceded by a plausible Unix time: the
    # resync used to search to the end of the buffer at every byte (quadratic, > 120 s).
    good = _good_prefix()
    data = good + b"\xfd" * GARBAGE_BYTES
    walk = walk_records(data)
    assert walk.epoch_timestamps
    assert len(walk.offsets) == 50
    assert walk.garbage_bytes + walk.truncated_tail_bytes == GARBAGE_BYTES
    assert walk.resyncs == 1


def test_five_megabytes_of_start_markers_alone_are_walked_as_counted_bad_records() -> None:
    # No plausible time anywhere: timestamps are not Unix times, every marker is a
    # candidate record, and none of them has a good CRC.
    tlog = Tlog(b"\xfd" * GARBAGE_BYTES)
    stats = tlog.stats()
    assert not tlog._walk.epoch_timestamps
    assert stats.good == 0
    assert stats.records == len(tlog) > 0
    assert int(tlog.packet_len.sum()) + 8 * len(tlog) + stats.garbage_bytes \
        + stats.truncated_tail_bytes == GARBAGE_BYTES


def test_alternating_markers_and_random_garbage_between_good_logs_are_counted() -> None:
    rng = random.Random(7)
    noise = bytes(rng.choice((0xFD, 0xFE, rng.randrange(256))) for _ in range(200_000))
    good = _good_prefix()
    data = good + noise + good
    walk = walk_records(data)
    offsets = walk.offsets
    assert walk.epoch_timestamps
    # both good halves are found whole; everything between is garbage or a false record
    assert np.count_nonzero(offsets < len(good)) == 50
    second = len(good) + len(noise) + np.cumsum([0] + [8 + len(p) for _, p in
                                                      flight_packets(2.0)[:49]])
    assert np.isin(second, offsets).all()          # the second log is found record by record
    assert walk.resyncs > 0
    assert 0 < walk.garbage_bytes <= len(noise)


# ---------------------------------------------------------------- replay gap policy
from mavplan.tlog.replay import MAX_GAP_S, replay, replay_timeline  # noqa: E402

YEAR_US = 365 * 86_400 * 1_000_000


def _replay_simulated(tlog: Tlog, **kwargs: object) -> tuple[object, list[float]]:
    """Replay on a simulated clock; returns the result and the planned sleeps."""
    now = [0.0]
    sleeps: list[float] = []

    def sleep(s: float) -> None:
        sleeps.append(s)
        now[0] += s

    result = replay(tlog, lambda _: None, clock=lambda: now[0], sleep=sleep, **kwargs)
    return result, sleeps


def test_a_record_31_years_ahead_is_one_compressed_gap_not_a_31_year_wait() -> None:
    packets = flight_packets(2.0)[:200]
    stamps = [t for t, _ in packets]
    stamps[100] += 31 * YEAR_US
    tlog = Tlog(tlog_bytes(zip(stamps, (p for _, p in packets))))
    assert len(tlog) == 200
    result, sleeps = _replay_simulated(tlog)
    assert result.compressed_gaps == 1
    assert result.out_of_order == 99      # everything after it is stamped before it
    normal_s = (stamps[99] - stamps[0]) * 1e-6
    assert result.log_span_s == pytest.approx(normal_s + MAX_GAP_S)
    assert sum(sleeps) == pytest.approx(normal_s + MAX_GAP_S)


def test_shuffled_timestamps_replay_within_the_log_time_range() -> None:
    packets = flight_packets(20.0)
    stamps = [t for t, _ in packets]
    rng = random.Random(3)
    rng.shuffle(stamps)
    tlog = Tlog(tlog_bytes(zip(stamps, (p for _, p in packets))))
    result, sleeps = _replay_simulated(tlog, speed=2.0)
    assert result.sent == len(packets)
    span_s = (max(stamps) - min(stamps)) * 1e-6
    assert sum(sleeps) <= span_s / 2.0 + 1e-9
    assert result.out_of_order > len(packets) // 2
    timeline = replay_timeline(np.asarray(stamps))
    assert (np.diff(timeline.schedule_s) >= 0).all()
    assert (np.diff(timeline.schedule_s) <= MAX_GAP_S).all()


# ---------------------------------------------------------------- simulator ranges, ARM refusal
import time  # noqa: E402

from sitl.cli import main as sitl_main  # noqa: E402

from tests.sitl.sitl_ap_helpers import Gcs, running_sitl, wait_until  # noqa: E402


@pytest.mark.parametrize("argv", [
    ["--wind", "nan,0"], ["--wind", "1e308,0"], ["--wind", "0,0,inf"], ["--wind", "51,0"],
    ["--speed", "nan"], ["--speed", "-1"], ["--speed", "1e308"], ["--gusts", "nan"],
    ["--gusts", "100"], ["--home", "nan,8,400"], ["--home", "47,8,1e308"],
    ["--sysid", "255"], ["--sysid", "1.5"], ["--seed", "9" * 400], ["--param", "MPC_XY_P=nan"],
    ["--param", "MPC_XY_P=1e308"],
])
def test_sitl_refuses_out_of_range_options_before_starting(
        argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    try:
        status = sitl_main(argv + ["--mavlink", "udpin://127.0.0.1:0"])
    except SystemExit as exit_:          # argparse
        status = exit_.code
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2
    assert "Traceback" not in "\n".join(err)
    assert any(option in err[-1] for option in ("--wind", "--speed", "--gusts", "--home",
                                                "--sysid", "--seed", "--param")), err


def test_a_diverged_simulator_refuses_arm_even_forced() -> None:
    # Built directly (the command line refuses this wind): drag of a 1e308 m/s wind makes
    # every state number NaN within a few steps.
    with running_sitl(wind_ned_m_s=(1e308, 0.0, 0.0), speed=0) as sitl:
        def diverged() -> bool:
            with sitl.lock:
                return not all(map(math.isfinite, sitl.autopilot.state.position_ned_m))
        wait_until(diverged, 5.0)
        gcs = Gcs(sitl.ports[0])
        for force in (0.0, 21196.0):
            ack = gcs.command(400, 1.0, force)
            assert ack is not None and ack.result == 2      # MAV_RESULT_DENIED
        with sitl.lock:
            assert not sitl.autopilot.armed
            texts = [text for _, _, text in sitl.autopilot.statustexts]
        assert texts.count("Arming denied: simulator state not finite") == 2


# ---------------------------------------------------------------- outputs
import io  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from contextlib import redirect_stderr, redirect_stdout  # noqa: E402
from pathlib import Path  # noqa: E402

from mavplan.cli.main import main  # noqa: E402
from mavplan.errors import InputError  # noqa: E402
from mavplan.fileio import Output, write_outputs  # noqa: E402

MISSIONS = Path(__file__).resolve().parents[2] / "missions"


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        status = main([str(a) for a in argv])
    return status, out.getvalue(), err.getvalue()


def _listing(folder: Path) -> dict[str, bytes]:
    return {p.name: (p.read_bytes() if p.is_file() and not p.is_fifo() else b"<special>")
            for p in sorted(folder.iterdir())}


@pytest.fixture()
def mission(tmp_path: Path) -> Path:
    path = tmp_path / "m.yaml"
    path.write_bytes((MISSIONS / "paper_three_sections.yaml").read_bytes())
    return path


def _refused(argv: list[str], folder: Path, named: str) -> str:
    before = _listing(folder)
    status, out, err = run_cli(argv)
    lines = err.strip().splitlines()
    assert status == 2, err
    assert len(lines) == 1 and lines[0].startswith("mavplan: error: ") and "Traceback" not in err
    assert named in lines[0], lines[0]
    assert out == ""
    assert _listing(folder) == before, "a refused command changed the folder"
    return lines[0]


def test_compile_plot_that_cannot_be_written_leaves_no_plan(mission: Path, tmp_path: Path) -> None:
    line = _refused(["compile", mission, "-o", tmp_path / "ok.json", "--plot", "/proc/x.png"],
                    tmp_path, "/proc/x.png")
    assert "--plot" in line
    assert not (tmp_path / "ok.json").exists()


def test_compile_output_and_plot_on_the_same_file_is_refused(mission: Path, tmp_path: Path) -> None:
    line = _refused(["compile", mission, "-o", tmp_path / "x", "--plot", tmp_path / "x"],
                    tmp_path, str(tmp_path / "x"))
    assert "is also the output of -o" in line


def test_an_existing_plan_is_never_replaced_by_its_own_plot(mission: Path, tmp_path: Path) -> None:
    plan = tmp_path / "p.json"
    assert run_cli(["compile", mission, "-o", plan, "-q"])[0] == 0
    link = tmp_path / "alias.png"
    os.link(plan, link)                               # a hard link: another name, same file
    _refused(["compile", mission, "-o", plan, "--plot", link], tmp_path, "alias.png")


@pytest.mark.parametrize("kind", ["fifo", "device", "link-to-device", "directory"])
def test_outputs_that_are_not_regular_files_are_never_replaced(mission: Path, tmp_path: Path,
                                                                kind: str) -> None:
    target = tmp_path / "target"
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "device":
        target = Path("/dev/null")
    elif kind == "link-to-device":
        os.symlink("/dev/null", target)
    else:
        target.mkdir()
    line = _refused(["compile", mission, "-o", target], tmp_path, str(target))
    assert "only regular files are replaced" in line or "is a directory" in line
    if kind == "fifo":
        assert target.is_fifo()
    if kind in ("device", "link-to-device"):
        assert Path("/dev/null").is_char_device()


def test_export_onto_its_own_plan_is_refused(mission: Path, tmp_path: Path) -> None:
    plan = tmp_path / "p.json"
    assert run_cli(["compile", mission, "-o", plan, "-q"])[0] == 0
    line = _refused(["export", plan, "--csv", plan], tmp_path, str(plan))
    assert "would overwrite the input" in line
    link = tmp_path / "plan-link.csv"
    os.symlink(plan, link)
    _refused(["export", plan, "--csv", link], tmp_path, "plan-link.csv")


def test_report_never_writes_over_its_tlog_or_plan(tmp_path: Path) -> None:
    tlog = tmp_path / "summary.md"                    # a tlog named like a report file
    tlog.write_bytes(tlog_bytes(flight_packets(2.0)))
    _refused(["report", tlog, "-o", tmp_path, "--no-plots"], tmp_path, "summary.md")


def test_report_folder_that_is_a_file_is_refused_before_reading(tmp_path: Path) -> None:
    tlog = tmp_path / "f.tlog"
    tlog.write_bytes(tlog_bytes(flight_packets(2.0)))
    blocker = tmp_path / "out"
    blocker.write_text("not a folder")
    _refused(["report", tlog, "-o", blocker, "--no-plots"], tmp_path, "out")


def test_fly_and_refly_tlogs_are_checked_before_anything(mission: Path, tmp_path: Path) -> None:
    os.mkfifo(tmp_path / "pipe.tlog")
    _refused(["fly", mission, "--tlog", tmp_path / "pipe.tlog", "--connect-timeout", "0.1"],
             tmp_path, "pipe.tlog")
    _refused(["fly", mission, "--tlog", mission], tmp_path, str(mission))
    tlog = tmp_path / "f.tlog"
    tlog.write_bytes(tlog_bytes(flight_packets(2.0)))
    _refused(["replay", tlog, "--to", "udpout://127.0.0.1:9", "--setpoints", "--record", tlog],
             tmp_path, "f.tlog")


def test_download_output_is_checked_before_connecting(tmp_path: Path) -> None:
    _refused(["download", tmp_path / "none" / "m.plan", "--timeout", "0.1"], tmp_path, "none")
    (tmp_path / "d.plan").mkdir()
    _refused(["download", tmp_path / "d.plan", "--timeout", "0.1"], tmp_path, "d.plan")


def test_write_outputs_is_all_or_nothing_and_leaves_no_temporary_file(tmp_path: Path) -> None:
    good, bad = tmp_path / "a.txt", tmp_path / "sub"
    bad.mkdir()
    bad.chmod(0o500)
    try:
        if os.access(bad, os.W_OK):               # root: make the write fail another way
            bad.chmod(0o700)
            bad_file = Path("/proc/self/attr/x")
        else:
            bad_file = bad / "b.txt"
        with pytest.raises(InputError):
            write_outputs([(Output(good, "-o"), "a"), (Output(bad_file, "--b"), "b")])
    finally:
        bad.chmod(0o700)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sub"]
    assert list(bad.iterdir()) == []
    write_outputs([(Output(good, "-o"), "a"), (Output(bad / "b.txt", "--b"), "b")])
    assert good.read_text() == "a" and (bad / "b.txt").read_text() == "b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "sub"]



@pytest.mark.parametrize("umask", [0o022, 0o077, 0o002])
def test_outputs_get_the_mode_open_gives_and_the_umask_is_never_touched(
        tmp_path: Path, umask: int) -> None:
    # In a child process: the umask is process-wide, this test must not change its own.
    target = tmp_path / "out.txt"
    probe = ("import os, sys\n"
             f"os.umask({umask:#o})\n"
             "from mavplan.fileio import Output, write_outputs\n"
             "after_import = os.umask(0o011); os.umask(after_import)\n"
             f"write_outputs([(Output({str(target)!r}, '-o'), 'plan')])\n"
             "after_write = os.umask(0o011)\n"
             "print(oct(after_import), oct(after_write))")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=60, check=True, env={**os.environ, "PYTHONPATH": os.pathsep
                                                       .join(sys.path)})
    assert done.stdout.split() == [oct(umask), oct(umask)]
    assert target.read_text() == "plan"
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]   # no temporary file left


# ---------------------------------------------------------------- signed replay after a restart
from mavplan.link.session import Session  # noqa: E402

from tests.reliability.test_security_signing import (  # noqa: E402
    AUTOPILOT_VERSION_ID, KEY, REQUEST_MESSAGE, _arm_and_capture, attacker_socket, vehicle,
    vehicle_state, wait_sim_s)


def _replay_after_restart(state_path: Path | None) -> tuple[bool, Session, object]:
    """Capture a signed ARM, restart the vehicle on the same port, replay the ARM from
    another address; returns whether the restarted vehicle armed."""
    with vehicle(signing_state_path=state_path) as sitl:
        port = sitl.ports[0]
        gcs = Session(f"udpout://127.0.0.1:{port}", signing_key=KEY)
        gcs.open()
        gcs.wait_vehicle(timeout_s=5.0)
        arm = _arm_and_capture(sitl, gcs)
    with vehicle(port=port, signing_state_path=state_path) as rebooted:
        wait_sim_s(rebooted, 0.6)                     # GPS fix: arming would be allowed
        attacker = attacker_socket()
        try:
            attacker.sendto(arm, ("127.0.0.1", port))
            wait_sim_s(rebooted, 0.5)
            armed = vehicle_state(rebooted)[0]
            # the genuine ground station goes on commanding the restarted vehicle
            answer = gcs.autopilot.commands.long(REQUEST_MESSAGE, (AUTOPILOT_VERSION_ID,))
        finally:
            attacker.close()
            gcs.close()
    return armed, gcs, answer


def test_a_signed_arm_replayed_after_a_restart_is_refused_when_state_is_kept(
        tmp_path: Path) -> None:
    state = tmp_path / "key.state"
    armed, _gcs, answer = _replay_after_restart(state)
    assert not armed
    assert answer.result == 0
    doc = __import__("json").loads(state.read_text())
    assert KEY.hex() not in state.read_text()                  # a fingerprint, never the key
    assert any(k.endswith(",255,190") for k in doc["streams"])  # the ground station's stream


def test_without_kept_state_the_same_replay_arms_the_restarted_vehicle() -> None:
    # The attack is real: this is what the state file prevents (the spec's one-minute
    # window for a new stream lets a packet captured before the restart in).
    armed, _gcs, _answer = _replay_after_restart(None)
    assert armed


def test_sitl_keeps_its_signing_state_beside_the_key_by_default(tmp_path: Path) -> None:
    import argparse

    from sitl.cli import add_arguments, config_from_args
    key = tmp_path / "k.key"
    key.write_text(KEY.hex())
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    config = config_from_args(parser.parse_args(["--signing-key", str(key)]))
    assert config.signing_state_path == f"{key}.state"
    elsewhere = config_from_args(parser.parse_args(["--signing-key", str(key),
                                                    "--signing-state", str(tmp_path / "s")]))
    assert elsewhere.signing_state_path == str(tmp_path / "s")
    status = sitl_main(["--signing-key", str(key), "--signing-state",
                        str(tmp_path / "none" / "s"), "--mavlink", "udpin://127.0.0.1:0"])
    assert status == 2                                    # cannot be written: refused at start


def test_upload_of_more_items_than_mavlink_can_count_is_refused_before_connecting(
        tmp_path: Path) -> None:
    """MISSION_COUNT.count is 16 bits (and ArduPilot adds its home as item 0): 65 535 items
    (the home row and 65 535 waypoints: the file's home is not uploaded) are refused in one line, before any link is opened."""
    rows = [f"{i}\t0\t3\t16\t0\t0\t0\t0\t{47 + (i % 200) * 1e-4:.7f}\t{8 + (i // 200) * 1e-4:.7f}"
            f"\t20\t1" for i in range(1, 65_536)]
    path = tmp_path / "many.waypoints"
    path.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47\t8\t488\t1\n" + "\n".join(rows) + "\n")
    err = _refused(["upload", path, "--connect", "udpout://127.0.0.1:9", "--timeout", "0.5"],
                   tmp_path, "many.waypoints")
    assert "65535 mission items: MAVLink's mission protocol carries at most 65534" in err

"""A signed flight with the command line: `python -m sitl --signing-key FILE` as its own
process, `mavplan fly --signing-key FILE`, `mavplan upload` with $MAVPLAN_SIGNING_KEY, and
`mavplan report` on the flight's tlog. The key never appears in any output or file."""

from __future__ import annotations

import json
import os
import re
import select
import subprocess
import sys
from pathlib import Path

import pytest

from mavplan.cli.main import main
from mavplan.compiler import compile_mission
from mavplan.demo import vehicle_params_for
from mavplan.mission import load_mission
from mavplan.plan import save_plan
from mavplan.tlog import Tlog

KEY_HEX = "c0ffee00" * 4 + "0badf00d" * 4
SHORT_MISSION = """
name: signed-hop
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
frame: local
waypoints:
  - {north_m: 0, east_m: 0, alt_m: 5}
  - {north_m: 15, east_m: 0, alt_m: 5}
limits: {horizontal_speed_m_s: 6.0, vertical_speed_m_s: 2.0,
         horizontal_acceleration_m_s2: 4.0, vertical_acceleration_m_s2: 3.0}
end: hold
"""
_PORT = re.compile(r"udpin://127\.0\.0\.1:(\d+)")


def leaks(data: bytes) -> list[str]:
    """Which forms of the key occur in `data`."""
    key = bytes.fromhex(KEY_HEX)
    forms = {"hex": KEY_HEX.encode(), "HEX": KEY_HEX.upper().encode(), "bytes": key,
             "half hex": KEY_HEX[:32].encode(), "repr": repr(key).encode()[2:30]}
    return [name for name, form in forms.items() if form in data]


@pytest.fixture
def signed_vehicle(tmp_path: Path):
    """A signed simulator process on a free loopback port; yields (port, process, its status line)."""
    key_file = tmp_path / "vehicle.key"
    key_file.write_text(KEY_HEX + "\n")
    plan = compile_mission(load_mission_text(tmp_path))
    command = [sys.executable, "-m", "sitl", "--speed", "8", "--mavlink", "udpin://127.0.0.1:0",
               "--signing-key", str(key_file)]
    for name, value in vehicle_params_for(plan).items():
        command += ["--param", f"{name}={value:g}"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        ready, _, _ = select.select([process.stdout], [], [], 15.0)
        line = process.stdout.readline().decode() if ready else ""
        match = _PORT.search(line)
        assert match, f"simulator did not start: {line!r}"
        yield int(match.group(1)), process, line
    finally:
        process.terminate()
        try:
            out, err = process.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            out, err = process.communicate()
        assert not leaks(out + err)


def load_mission_text(folder: Path):
    path = folder / "hop.yaml"
    path.write_text(SHORT_MISSION)
    return load_mission(path)


def test_security_signed_fly_upload_and_report_never_show_the_key(
        tmp_path: Path, signed_vehicle, capsys: pytest.CaptureFixture,
        monkeypatch: pytest.MonkeyPatch) -> None:
    port, _process, status_line = signed_vehicle
    assert not leaks(status_line.encode())
    key_file = tmp_path / "gcs.key"
    key_file.write_text(KEY_HEX)
    plan_path = tmp_path / "hop.mavplan.json"
    save_plan(compile_mission(load_mission_text(tmp_path)), plan_path)
    url = f"udpout://127.0.0.1:{port}"
    monkeypatch.delenv("MAVPLAN_SIGNING_KEY", raising=False)

    # the mission on the vehicle, key from the environment
    monkeypatch.setenv("MAVPLAN_SIGNING_KEY", KEY_HEX)
    assert main(["upload", str(plan_path), "--connect", url, "--timeout", "5"]) == 0
    upload_out = capsys.readouterr()
    assert "verified" in upload_out.out
    monkeypatch.delenv("MAVPLAN_SIGNING_KEY")

    # a signed flight, key from a file
    tlog = tmp_path / "signed.tlog"
    status = main(["fly", str(plan_path), "--connect", url, "--signing-key", str(key_file),
                   "--tlog", str(tlog), "--quiet", "--connect-timeout", "5"])
    fly_out = capsys.readouterr()
    assert status == 0, fly_out.err
    log = Tlog.open(tlog)
    stats = log.stats()
    assert stats.signed > 100 and stats.signed == stats.mavlink2   # every packet signed
    assert len(log.select("SETUP_SIGNING")) == 0

    # without the key the same vehicle does not answer at all
    assert main(["upload", str(plan_path), "--connect", url, "--timeout", "1"]) == 1
    refused = capsys.readouterr()
    assert "no vehicle heartbeat" in refused.err

    report_dir = tmp_path / "report"
    assert main(["report", str(tlog), "-o", str(report_dir), "--no-plots"]) == 0
    report_out = capsys.readouterr()
    summary = json.loads((report_dir / "summary.json").read_text())
    assert summary["flight"]["max_altitude_rel_m"] > 3.0        # it really flew
    assert summary["flight"]["distance_m"] > 10.0

    texts = [upload_out.out, upload_out.err, fly_out.out, fly_out.err, refused.out, refused.err,
             report_out.out, report_out.err]
    assert not leaks("".join(texts).encode())
    written = [p for p in tmp_path.rglob("*") if p.is_file() and not p.name.endswith(".key")]
    assert tlog in written and (report_dir / "summary.json").exists()
    for path in written:
        assert not leaks(path.read_bytes()), path


def test_security_bad_keys_are_refused_without_echo(tmp_path: Path, capsys: pytest.CaptureFixture,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    mission = tmp_path / "hop.yaml"
    mission.write_text(SHORT_MISSION)
    almost = KEY_HEX[:-1] + "g"
    bad_file = tmp_path / "bad.key"
    bad_file.write_text(almost)
    cases = [(["--signing-key", str(bad_file)], None, str(bad_file)),
             ([], almost, "$MAVPLAN_SIGNING_KEY"),
             ([], KEY_HEX[:40], "$MAVPLAN_SIGNING_KEY")]
    for options, env, named in cases:
        if env is None:
            monkeypatch.delenv("MAVPLAN_SIGNING_KEY", raising=False)
        else:
            monkeypatch.setenv("MAVPLAN_SIGNING_KEY", env)
        status = main(["upload", str(mission), "--connect", "udpout://127.0.0.1:9", *options])
        err = capsys.readouterr().err
        assert status == 2 and named in err and len(err.strip().splitlines()) == 1
        assert almost[:16] not in err and KEY_HEX[:16] not in err
    assert sorted(os.listdir(tmp_path)) == ["bad.key", "hop.yaml"]   # nothing written


def test_security_command_line_without_the_right_key_changes_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture, monkeypatch: pytest.MonkeyPatch) -> None:
    """`mavplan upload` and `mavplan fly` with no key, a wrong key file or a wrong key in the
    environment against a signed vehicle: exit 1 with one line, the vehicle (read in
    process) still disarmed, in its mode, with no mission; no tlog is left behind."""
    from sitl.server import Sitl, SitlConfig

    plan_path = tmp_path / "hop.mavplan.json"
    save_plan(compile_mission(load_mission_text(tmp_path)), plan_path)
    wrong_file = tmp_path / "wrong.key"
    wrong_file.write_text("ab" * 32)
    sitl = Sitl(SitlConfig(endpoints=["udpin://127.0.0.1:0"], speed=5.0,
                           signing_key=bytes.fromhex(KEY_HEX)))
    sitl.start()
    try:
        with sitl.lock:
            before = (sitl.autopilot.armed, sitl.autopilot.mode, len(sitl.autopilot.protocol.plans[0]))
        url = f"udpout://127.0.0.1:{sitl.ports[0]}"
        monkeypatch.delenv("MAVPLAN_SIGNING_KEY", raising=False)
        attempts = [(["upload", str(plan_path), "--connect", url, "--timeout", "0.7"], None),
                    (["upload", str(plan_path), "--connect", url, "--timeout", "0.7",
                      "--signing-key", str(wrong_file)], None),
                    (["upload", str(plan_path), "--connect", url, "--timeout", "0.7"], "cd" * 32),
                    (["fly", str(plan_path), "--connect", url, "--connect-timeout", "0.7",
                      "--signing-key", str(wrong_file), "--tlog", str(tmp_path / "w.tlog"),
                      "--quiet"], None)]
        for argv, env in attempts:
            if env is not None:
                monkeypatch.setenv("MAVPLAN_SIGNING_KEY", env)
            assert main(argv) == 1
            err = capsys.readouterr().err.strip().splitlines()
            assert len(err) == 1 and err[0].startswith("mavplan: error: "), err
            assert any("no vehicle" in line or "heartbeat" in line for line in err), err
            monkeypatch.delenv("MAVPLAN_SIGNING_KEY", raising=False)
        with sitl.lock:
            after = (sitl.autopilot.armed, sitl.autopilot.mode, len(sitl.autopilot.protocol.plans[0]))
        assert after == before == (False, before[1], 0)
        assert not (tmp_path / "w.tlog").exists()
    finally:
        sitl.stop()

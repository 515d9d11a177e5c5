"""MAVLink 2 signing with --signing-key, and the command line (`python -m sitl`, `mavplan sitl`)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sitl_ap_helpers import Gcs, running_sitl

from sitl.vehicle.signing import SigningKeyError, load_key

KEY_HEX = "3f" * 16 + "a5" * 16


def test_signed_link(tmp_path: Path) -> None:
    key_file = tmp_path / "key"
    key_file.write_text(KEY_HEX + "\n")
    key = load_key(key_file)
    with running_sitl(speed=4.0, signing_key=key) as sitl:
        port = sitl.ports[0]
        unsigned = Gcs(port)
        wrong = Gcs(port, signing_key=bytes(32 * [7]))
        good = Gcs(port, signing_key=key)
        try:
            hb = good.recv("HEARTBEAT", 3.0)
            assert hb is not None and hb._signed  # everything the vehicle sends is signed
            assert good.command(512, 148).result == 0
            for gcs in (unsigned, wrong):
                gcs.heartbeat()
                gcs.mav.command_long_send(1, 1, 512, 0, 148, 0, 0, 0, 0, 0, 0)
            time.sleep(0.3)
            # never answered, and never even sent to: the vehicle only talks to proven peers
            assert unsigned.recv(["HEARTBEAT", "COMMAND_ACK"], 0.5) is None
            assert wrong.recv(["HEARTBEAT", "COMMAND_ACK"], 0.5) is None
            good.drain()  # not read for over a second: its socket buffer is full
            assert good.command(512, 242).result == 0
        finally:
            for gcs in (unsigned, wrong, good):
                gcs.close()
        assert sitl.links[0].rx_errors >= 4


def test_bad_key_files(tmp_path: Path) -> None:
    for text in ("abc", "zz" * 32, KEY_HEX + "00"):
        path = tmp_path / "k"
        path.write_text(text)
        with pytest.raises(SigningKeyError) as info:
            load_key(path)
        assert text not in str(info.value)
    with pytest.raises(SigningKeyError):
        load_key(tmp_path / "missing")


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_cli_runs_and_stops_cleanly(tmp_path: Path) -> None:
    key_file = tmp_path / "key"
    key_file.write_text(KEY_HEX)
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(5.0)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "sitl", "--mavlink", f"udpout://127.0.0.1:{listener.getsockname()[1]}",
         "--home", "47.0,8.0,500", "--speed", "5", "--param", "MIS_TAKEOFF_ALT=4", "--signing-key",
         str(key_file)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    try:
        line = proc.stdout.readline().decode()
        assert "udpout://127.0.0.1:" in line and "home 47.0000000,8.0000000,500.0" in line and "speed 5x" in line
        data, _ = listener.recvfrom(512)  # the vehicle transmits at once on udpout
        assert data[0] == 0xFD and data[2] & 1  # MAVLink 2, signed
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        listener.close()
    assert proc.returncode == 0
    assert KEY_HEX not in line + out.decode() + err.decode()
    assert "stopped" in out.decode()


@pytest.mark.parametrize("args, message", [
    (["--mavlink", "serial:///dev/null"], "scheme"),
    (["--home", "95,8,500"], "out of range"),
    (["--param", "NOPE=1"], "unknown parameter"),
    (["--param", "MPC_TILTMAX_AIR=95"], "within"),
    (["--speed", "-1"], "speed"),
    (["--signing-key", "/nonexistent/key"], "cannot read"),
])
def test_cli_bad_options_exit_2(args: list[str], message: str, capsys: pytest.CaptureFixture) -> None:
    from sitl.cli import main

    assert main(["--mavlink", f"udpin://127.0.0.1:{_free_udp_port()}", *args]) == 2
    captured = capsys.readouterr()
    assert message in captured.err and len(captured.err.strip().splitlines()) == 1
    assert captured.out == ""


def test_mavplan_sitl_subcommand_has_the_same_options() -> None:
    from mavplan.cli.main import build_parser

    args = build_parser().parse_args(["sitl", "--speed", "3", "--mavlink", "udpin://127.0.0.1:0",
                                      "--param", "NAV_ACC_RAD=2"])
    assert args.speed == 3.0 and args.mavlink == ["udpin://127.0.0.1:0"] and args.param == ["NAV_ACC_RAD=2"]


def test_cli_options_reach_the_vehicle() -> None:
    import argparse

    from sitl.server import Sitl
    from sitl.cli import add_arguments, config_from_args

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["--mavlink", "udpin://127.0.0.1:0", "--wind", "3,-1", "--gusts", "7.7",
                              "--seed", "5", "--sysid", "9", "--param", "nav_acc_rad=2.5", "--home", "10,20,30"])
    sitl = Sitl(config_from_args(args))
    try:
        sim = sitl.autopilot.sim
        assert sim.wind_params.steady_ned_m_s == (3.0, -1.0, 0.0)
        assert sim.wind_params.turbulence_w20_m_s == 7.7 and sim.seed == 5
        assert sitl.autopilot.sysid == 9 and sitl.autopilot.mav.srcSystem == 9
        assert sitl.autopilot.params["NAV_ACC_RAD"] == 2.5 and sitl.autopilot.params["MAV_SYS_ID"] == 9
        assert (sitl.autopilot.home.lat_deg, sitl.autopilot.home.lon_deg, sitl.autopilot.home.alt_m) == (10, 20, 30)
        assert sitl.ports[0] > 0
    finally:
        sitl.close()

"""The conventions every `mavplan` command shares: negative numbers in comma lists, the same
output and link options, logging to stderr and a log file, and the connection strings of
MAVProxy, pymavlink and MAVSDK."""

from __future__ import annotations

import argparse
import logging
import socket
import threading
import time
from pathlib import Path

import pytest

from mavplan.cli.main import build_parser, main
from mavplan.errors import InputError
from mavplan.link.endpoints import FORMS, parse_endpoint

CMAC_HOME = "-35.363262,149.165237,584"   # ArduPilot SITL's default home, south and east


def subcommands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def options_of(parser: argparse.ArgumentParser) -> set[str]:
    return {s for a in parser._actions for s in a.option_strings}


# -- item 2: a value that starts with "-" ---------------------------------------------------

def test_southern_home_and_westward_wind_are_values_not_options() -> None:
    from sitl.cli import build_parser as sitl_parser
    from sitl.cli import config_from_args

    for parser, argv in ((build_parser(), ["sitl"]), (sitl_parser(), [])):
        args = parser.parse_args(argv + ["--home", CMAC_HOME, "--wind", "-3,2"])
        config = config_from_args(args)
        assert (config.home.lat_deg, config.home.lon_deg) == (-35.363262, 149.165237)
        assert config.wind_ned_m_s == (-3.0, 2.0, 0.0)
    demo = build_parser().parse_args(["demo", "--wind", "-3,2", "--speed", "2"])
    assert demo.wind == (-3.0, 2.0, 0.0)            # demo's NumberList: ranged and finite
    west = build_parser().parse_args(["compile", "m.yaml", "-o", "p.json", "--home",
                                      "-0.5,-78.5,2800"])
    assert west.home == (-0.5, -78.5, 2800.0)


@pytest.mark.parametrize("argv, words", [
    (["demo", "--wind", "-60,2"], "VN must be a number in [-50, 50] m/s, not '-60'"),
    (["demo", "--wind", "-nan,2"], "--wind"),
    (["compile", "m.yaml", "-o", "p.json", "--home", "-91,0,0"], "LAT must be a number in"),
    (["compile", "m.yaml", "-o", "p.json", "--home", "-1,2"], "expected LAT,LON,ALT"),
])
def test_negative_lists_are_still_checked_by_their_ranges(argv, words, capsys) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and words in err, err


def test_an_option_name_after_a_list_option_is_still_an_option(capsys) -> None:
    assert main(["demo", "--wind", "-x"]) == 2          # not a number: an (unknown) option
    assert "expected one argument" in capsys.readouterr().err


# -- item 3: the same options everywhere ----------------------------------------------------

def test_every_command_has_the_output_options_and_link_commands_the_link_options() -> None:
    commands = subcommands()
    assert len(commands) >= 10
    for name, parser in commands.items():
        assert {"-q", "--quiet", "-v", "--verbose", "--log-level", "--log-file"} <= \
            options_of(parser), name
    link = {"--connect", "--sysid", "--compid", "--target-system", "--timeout",
            "--signing-key"}
    for name in ("upload", "download", "clear", "fly"):
        assert link <= options_of(commands[name]), name
    for name in ("replay", "sitl"):    # one name for the endpoint everywhere
        assert "--connect" in options_of(commands[name]), name
    assert "--to" in options_of(commands["replay"])             # older names still work
    assert "--mavlink" in options_of(commands["sitl"])
    fly = build_parser().parse_args(["fly", "p.json", "--connect-timeout", "4"])
    assert fly.timeout == 4.0
    fly = build_parser().parse_args(["fly", "p.json", "--sysid", "250", "--compid", "191",
                                     "--target-system", "3", "--timeout", "7"])
    assert (fly.sysid, fly.compid, fly.target_system, fly.timeout) == (250, 191, 3, 7.0)


def test_quiet_compile_prints_nothing_and_a_log_file_gets_messages_and_failures(
        missions_dir: Path, tmp_path: Path, capsys) -> None:
    mission = missions_dir / "campus_loop.waypoints"
    assert main(["compile", str(mission), "-o", str(tmp_path / "a.json"), "-q"]) == 0
    assert capsys.readouterr() == ("", "")
    log = tmp_path / "mavplan.log"
    assert main(["compile", str(mission), "-o", str(tmp_path / "b.json"), "--json",
                 "--log-file", str(log)]) == 0
    out, err = capsys.readouterr()
    assert out.lstrip().startswith("{") and err == f"wrote {tmp_path / 'b.json'}\n"
    assert main(["compile", str(tmp_path / "missing.yaml"), "-o", str(tmp_path / "c.json"),
                 "--log-file", str(log), "-q"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1 and "missing.yaml" in err
    lines = log.read_text().splitlines()
    assert len(lines) == 2                                     # appended, time-stamped
    assert lines[0].endswith(f"INFO mavplan.cli: wrote {tmp_path / 'b.json'}")
    assert lines[1].endswith(err.strip()) and " ERROR " in lines[1]
    for handler_owner in ("mavplan", "sitl"):               # nothing is left configured
        assert logging.getLogger(handler_owner).handlers == []


def test_log_levels_choose_what_stderr_shows(tmp_path: Path, capsys) -> None:
    # a refused connection string is an input error at any level; -v adds the debug lines
    argv = ["clear", "--connect", "udp:127.0.0.1:9", "--timeout", "0.2"]
    assert main(argv + ["-v"]) == 1
    err = capsys.readouterr().err
    assert "mavplan: debug: mavplan.link.options: udp:127.0.0.1:9 is udpin://127.0.0.1:9" in err
    assert main(argv + ["--log-level", "error"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mavplan: error: no vehicle heartbeat")
    assert main(argv + ["--log-level", "loud"]) == 2
    assert "--log-level" in capsys.readouterr().err
    assert main(argv + ["--log-file", str(tmp_path)]) == 2     # a folder: one line, exit 2
    assert "cannot write" in capsys.readouterr().err


# -- item 4: connection strings ----------------------------------------------------------

@pytest.mark.parametrize("text, url", [
    ("udp:127.0.0.1:14550", "udpin://127.0.0.1:14550"),        # MAVProxy / pymavlink
    ("udpin:0.0.0.0:14540", "udpin://0.0.0.0:14540"),
    ("udpout:10.0.0.2:14550", "udpout://10.0.0.2:14550"),
    ("tcp:host:5760", "tcpout://host:5760"),
    ("tcpin:0.0.0.0:5760", "tcpin://0.0.0.0:5760"),
    ("/dev/ttyACM0,57600", "serial:///dev/ttyACM0:57600"),
    ("/dev/ttyUSB0:921600", "serial:///dev/ttyUSB0:921600"),
    ("/dev/ttyACM0", "serial:///dev/ttyACM0:57600"),
    ("COM3,115200", "serial://COM3:115200"),
    ("udp://:14540", "udpin://0.0.0.0:14540"),                  # MAVSDK before 2.0
    ("udp://192.168.1.5:14540", "udpin://192.168.1.5:14540"),
    ("tcp://127.0.0.1:5760", "tcpout://127.0.0.1:5760"),
    ("udpin://:14540", "udpin://0.0.0.0:14540"),
    ("tcpin://127.0.0.1:5760", "tcpin://127.0.0.1:5760"),
    ("serial:///dev/ttyAMA0:57600", "serial:///dev/ttyAMA0:57600"),
])
def test_familiar_connection_strings_mean_the_same_endpoint(text: str, url: str) -> None:
    assert parse_endpoint(text).url == url
    assert parse_endpoint(url).url == url                       # the MAVSDK form is stable


@pytest.mark.parametrize("text, words", [
    ("bogus:1.2.3.4:5", "unsupported connection string (use udpin://HOST:PORT"),
    ("udpout://:14550", "udpout needs the host to reach"),
    ("udp:127.0.0.1", "must look like udpin://HOST:PORT"),
    ("tcp:host:70000", "port 1-65535"),
    ("/dev/ttyACM0,0", "baud rate 0"),
    ("x" * 400, "a connection string of 400 characters"),
])
def test_unknown_connection_strings_answer_with_the_forms_to_use(text: str, words: str) -> None:
    with pytest.raises(InputError) as caught:
        parse_endpoint(text)
    assert words in str(caught.value)
    if "unsupported" in words:
        assert all(form in str(caught.value) for form in FORMS)


def test_tcpin_waits_for_a_vehicle_that_connects() -> None:
    from pymavlink import mavutil

    from mavplan.link.session import Session

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    heard_gcs = threading.Event()
    stop = threading.Event()

    def vehicle() -> None:  # a pymavlink PX4-like vehicle that connects as a TCP client
        deadline = time.monotonic() + 10.0
        conn = None
        while conn is None and time.monotonic() < deadline and not stop.is_set():
            try:
                conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=7,
                                                  source_component=1, retries=0)
            except OSError:
                time.sleep(0.05)
        assert conn is not None
        try:
            while not stop.is_set() and time.monotonic() < deadline:
                conn.mav.heartbeat_send(2, 12, 0, 0, 3)      # quadrotor, PX4
                message = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
                if message is not None and message.get_srcSystem() == 255:
                    heard_gcs.set()
        finally:
            conn.close()

    with Session(f"tcpin://127.0.0.1:{port}") as session:
        thread = threading.Thread(target=vehicle, daemon=True)
        thread.start()
        try:
            found = session.wait_vehicle(timeout_s=8.0)
            assert (found.system_id, found.autopilot_type, found.vehicle_type) == (7, 12, 2)
            assert heard_gcs.wait(5.0)                 # and our heartbeat reached it
        finally:
            stop.set()
            thread.join(5.0)

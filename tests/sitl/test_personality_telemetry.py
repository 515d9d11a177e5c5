"""Each personality's telemetry set, in-process on simulated time (no sockets): ArduCopter's
stream groups at their SR0_* rates, REQUEST_DATA_STREAM, ArduPilot's own messages and what it
sends only on request; PX4's set unchanged and deaf to REQUEST_DATA_STREAM."""

from __future__ import annotations

from collections import Counter

from pymavlink.dialects.v20 import ardupilotmega, common

from sitl.ardupilot.copter import Copter
from sitl.ardupilot.params import CopterParams
from sitl.core.sim import Simulator
from sitl.px4.autopilot import Autopilot
from sitl.server import CONTROL_DT_S
from sitl.vehicle.geo import Home

HOME = Home(-35.363262, 149.165237, 584.0)
GCS = (255, 190)


class Recorder:
    """A vehicle's outgoing packets decoded with ArduPilot's dialect (a superset of common)."""

    def __init__(self) -> None:
        self.parser = ardupilotmega.MAVLink(None)
        self.messages: list = []

    def write(self, data: bytes) -> None:
        self.messages.extend(self.parser.parse_buffer(data) or [])

    def counts(self) -> Counter:
        return Counter(m.get_type() for m in self.messages)


def _run(vehicle, seconds: float) -> None:  # type: ignore[no-untyped-def]
    for _ in range(int(round(seconds / CONTROL_DT_S))):
        vehicle.tick(CONTROL_DT_S, 5)


def _copter(params: dict[str, float] | None = None) -> tuple[Copter, Recorder]:
    rec = Recorder()
    return Copter(Simulator(rate_hz=500.0), rec, home=HOME, params=CopterParams(params)), rec


def test_copter_sends_its_stream_groups_at_their_sr0_rates() -> None:
    copter, rec = _copter()
    _run(copter, 10.0)
    n = rec.counts()
    # EXT_STAT 2 Hz, POSITION 10 Hz, RC_CHAN 2 Hz, EXTRA1 10 Hz, EXTRA2 4 Hz, EXTRA3 2 Hz
    expected = {"SYS_STATUS": 20, "POWER_STATUS": 20, "MEMINFO": 20, "MISSION_CURRENT": 20,
                "GPS_RAW_INT": 20, "NAV_CONTROLLER_OUTPUT": 20, "GLOBAL_POSITION_INT": 100,
                "LOCAL_POSITION_NED": 100, "SERVO_OUTPUT_RAW": 20, "RC_CHANNELS": 20,
                "ATTITUDE": 100, "VFR_HUD": 40, "SYSTEM_TIME": 20, "BATTERY_STATUS": 20,
                "EKF_STATUS_REPORT": 20, "HEARTBEAT": 10}
    for kind, count in expected.items():
        assert abs(n[kind] - count) <= 1, (kind, n[kind])
    # in no group: only on request
    for kind in ("HOME_POSITION", "EXTENDED_SYS_STATE", "ATTITUDE_QUATERNION",
                 "POSITION_TARGET_LOCAL_NED", "AUTOPILOT_VERSION"):
        assert n[kind] == 0, kind
    ekf = [m for m in rec.messages if m.get_type() == "EKF_STATUS_REPORT"][-1]
    assert ekf.flags & ardupilotmega.EKF_POS_HORIZ_ABS      # the GPS has its fix by now
    servo = [m for m in rec.messages if m.get_type() == "SERVO_OUTPUT_RAW"][-1]
    assert (servo.servo1_raw, servo.servo4_raw) == (1000, 1000)   # disarmed: motors stopped


def test_sr0_parameters_set_the_boot_rates_and_zero_silences_a_group() -> None:
    copter, rec = _copter({"SR0_POSITION": 0, "SR0_EXTRA1": 5})
    _run(copter, 4.0)
    n = rec.counts()
    assert n["GLOBAL_POSITION_INT"] == 0 and n["LOCAL_POSITION_NED"] == 0
    assert abs(n["ATTITUDE"] - 20) <= 1 and n["HEARTBEAT"] >= 3


def test_request_data_stream_sets_a_group_or_all_and_stops_them() -> None:
    copter, rec = _copter()
    _run(copter, 1.0)
    ask = common.MAVLink_request_data_stream_message
    copter.handle(ask(1, 1, 6, 3, 1), GCS)              # POSITION at 3 Hz
    copter.handle(ask(1, 1, 10, 0, 0), GCS)             # EXTRA1 stopped
    rec.messages.clear()
    _run(copter, 4.0)
    n = rec.counts()
    assert abs(n["GLOBAL_POSITION_INT"] - 12) <= 1 and n["ATTITUDE"] == 0
    assert abs(n["VFR_HUD"] - 16) <= 1                  # untouched group keeps its rate
    copter.handle(ask(1, 1, 0, 80, 1), GCS)             # all streams, capped at 50 Hz
    rec.messages.clear()
    _run(copter, 1.0)
    n = rec.counts()
    assert abs(n["ATTITUDE"] - 50) <= 1 and abs(n["SYS_STATUS"] - 50) <= 1
    assert n["HEARTBEAT"] == 1                          # the heartbeat stays at 1 Hz
    copter.handle(ask(2, 1, 0, 4, 1), GCS)              # for another system: ignored
    rec.messages.clear()
    _run(copter, 1.0)
    assert abs(rec.counts()["ATTITUDE"] - 50) <= 1


def test_copter_answers_requests_for_what_it_does_not_stream() -> None:
    copter, rec = _copter()
    _run(copter, 1.0)
    command = common.MAVLink_command_long_message
    rec.messages.clear()
    copter.handle(command(1, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0), GCS)        # REQUEST_MESSAGE home
    ack, home = rec.messages[0], rec.messages[1]
    assert (ack.get_type(), ack.command, ack.result) == ("COMMAND_ACK", 512, 0)
    assert home.get_type() == "HOME_POSITION" and home.latitude == round(HOME.lat_deg * 1e7)
    copter.handle(command(1, 1, 511, 0, 245, 500_000, 0, 0, 0, 0, 0), GCS)  # landed state at 2 Hz
    assert rec.messages[-1].get_type() == "COMMAND_ACK" and rec.messages[-1].result == 0
    rec.messages.clear()
    _run(copter, 3.0)
    n = rec.counts()
    assert abs(n["EXTENDED_SYS_STATE"] - 6) <= 1 and n["HOME_POSITION"] == 0


def test_copter_reports_its_guided_target_only_in_guided() -> None:
    copter, rec = _copter()
    _run(copter, 1.0)
    command = common.MAVLink_command_long_message
    copter.handle(command(1, 1, 511, 0, 85, 200_000, 0, 0, 0, 0, 0), GCS)   # 5 Hz when there is one
    _run(copter, 1.0)
    assert rec.counts()["POSITION_TARGET_LOCAL_NED"] == 0                  # STABILIZE
    copter.handle(command(1, 1, 176, 0, 1, 4, 0, 0, 0, 0, 0), GCS)          # GUIDED
    copter.handle(command(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0), GCS)          # arm
    copter.handle(command(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, 5.0), GCS)         # take off to 5 m
    rec.messages.clear()
    _run(copter, 2.0)
    targets = [m for m in rec.messages if m.get_type() == "POSITION_TARGET_LOCAL_NED"]
    assert abs(len(targets) - 10) <= 1 and targets[-1].z == -5.0


def test_px4_keeps_its_set_and_ignores_request_data_stream() -> None:
    rec = Recorder()
    px4 = Autopilot(Simulator(rate_hz=500.0), rec, home=HOME)
    _run(px4, 2.0)
    n = rec.counts()
    # mavlink_main.cpp MAVLINK_MODE_NORMAL (positions faster: sitl.px4.telemetry)
    expected = {"ATTITUDE": 30, "ATTITUDE_QUATERNION": 20, "EXTENDED_SYS_STATE": 2, "HOME_POSITION": 1,
                "GPS_RAW_INT": 2, "SYS_STATUS": 2, "VFR_HUD": 8, "RC_CHANNELS": 10,
                "SERVO_OUTPUT_RAW": 2, "NAV_CONTROLLER_OUTPUT": 2, "BATTERY_STATUS": 1,
                "GLOBAL_POSITION_INT": 20, "LOCAL_POSITION_NED": 20, "HEARTBEAT": 2}
    for kind, count in expected.items():
        assert abs(n[kind] - count) <= 1, (kind, n[kind])
    assert n["MEMINFO"] == 0 and n["EKF_STATUS_REPORT"] == 0 and n["POWER_STATUS"] == 0
    px4.handle(common.MAVLink_request_data_stream_message(1, 1, 0, 1, 0), GCS)   # stop all
    rec.messages.clear()
    _run(px4, 1.0)
    assert abs(rec.counts()["ATTITUDE"] - 15) <= 1

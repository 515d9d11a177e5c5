"""Arming and mode switches whose every COMMAND_ACK is lost succeed when the HEARTBEAT
shows the result; a switch that did not happen is still an error."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests" / "link"))
from lossy_relay import Impairment, LossyRelay  # noqa: E402

from mavplan.demo import start_sitl  # noqa: E402
from mavplan.errors import LinkError  # noqa: E402
from mavplan.link.autopilot import FlightMode  # noqa: E402
from mavplan.link.commands import CommandSender  # noqa: E402
from mavplan.link.session import Session  # noqa: E402

COMMAND_ACK = 77


def test_arm_and_set_mode_with_every_ack_lost_trust_the_heartbeat() -> None:
    no_acks = Impairment(drop_message_ids=frozenset({COMMAND_ACK}))
    with start_sitl(speed=5.0) as sitl, \
            LossyRelay(("127.0.0.1", sitl.port), down=no_acks, seed=1, record=True) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        session.wait_vehicle(5.0)
        time.sleep(0.3)                                   # the simulated GPS fix
        autopilot = session.autopilot.with_commands(
            CommandSender(session, timeout_s=0.2, retries=1))
        autopilot.arm()                                   # no ACK ever arrives
        assert autopilot.is_armed()
        autopilot.set_mode(FlightMode.LAND)
        assert autopilot.current_mode() is FlightMode.LAND
        # A switch the vehicle refuses (OFFBOARD without a setpoint stream) stays an error.
        with pytest.raises(LinkError, match="no COMMAND_ACK"):
            autopilot.set_mode(FlightMode.OFFBOARD)
        assert autopilot.current_mode() is FlightMode.LAND
    dropped = [r for r in relay.log if COMMAND_ACK in r.message_ids]
    assert len(dropped) >= 2 and not any(r.forwarded for r in dropped)


def test_takeoff_with_every_ack_lost_climbs() -> None:
    no_acks = Impairment(drop_message_ids=frozenset({COMMAND_ACK}))
    with start_sitl(speed=5.0) as sitl, \
            LossyRelay(("127.0.0.1", sitl.port), down=no_acks, seed=2) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        session.wait_vehicle(5.0)
        time.sleep(0.3)
        autopilot = session.autopilot.with_commands(
            CommandSender(session, timeout_s=0.2, retries=1))
        autopilot.takeoff(5.0)
        deadline = time.monotonic() + 5.0
        while -session.latest("LOCAL_POSITION_NED").z < 4.5:
            assert time.monotonic() < deadline, "no climb"
            time.sleep(0.05)

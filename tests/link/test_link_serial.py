"""serial:// endpoints over a pseudo-terminal pair: the vehicle end is the pty master."""

from __future__ import annotations

import os
import select
import threading
import tty

import pytest

from mavplan.link._mavlink import mavlink
from mavplan.link.commands import CommandSender
from mavplan.link.session import Session

pytest.importorskip("serial")


class PtyVehicle:
    """Heartbeats at 10 Hz on the pty master; ACKs every COMMAND_LONG."""

    def __init__(self) -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.device = os.ttyname(slave)
        self._slave = slave
        self.mav = mavlink.MAVLink(self, srcSystem=3, srcComponent=1)
        self.commands: list[int] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def write(self, data: bytes) -> None:
        os.write(self.master, data)

    def _run(self) -> None:
        parser = mavlink.MAVLink(None)
        while not self._stop.is_set():
            self.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
                                    1, 4 << 16, mavlink.MAV_STATE_STANDBY)
            readable, _, _ = select.select([self.master], [], [], 0.1)
            if not readable:
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            for message in parser.parse_buffer(data) or []:
                if message.get_type() == "COMMAND_LONG":
                    self.commands.append(message.command)
                    self.mav.command_ack_send(message.command, mavlink.MAV_RESULT_ACCEPTED, 0, 0,
                                              message.get_srcSystem(),
                                              message.get_srcComponent())

    def __enter__(self) -> "PtyVehicle":
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        os.close(self.master)
        os.close(self._slave)


def test_serial_endpoint_discovers_and_commands_over_a_pty() -> None:
    with PtyVehicle() as vehicle, Session(f"serial://{vehicle.device}:57600") as session:
        found = session.wait_vehicle(timeout_s=3.0)
        assert (found.system_id, found.autopilot_type) == (3, mavlink.MAV_AUTOPILOT_PX4)
        ack = CommandSender(session).long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,))
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert vehicle.commands == [mavlink.MAV_CMD_COMPONENT_ARM_DISARM]

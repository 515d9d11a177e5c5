"""A take-off command delayed past PX4's pre-flight auto-disarm still takes off."""

from __future__ import annotations

import time

from mavplan.demo import start_sitl
from mavplan.link._mavlink import mavlink
from mavplan.link.session import Session

SPEED = 5.0


def test_takeoff_command_arriving_after_the_preflight_auto_disarm_arms_again() -> None:
    # COM_DISARM_PRFLT 1 s of vehicle time; NAV_TAKEOFF goes out 0.5 s wall (2.5 s vehicle)
    # after arming, as when a lossy link made the commands retry for seconds.
    with start_sitl(speed=SPEED, params={"COM_DISARM_PRFLT": 1.0}) as sitl, \
            Session(sitl.url) as session:
        session.wait_vehicle(5.0)
        autopilot = session.autopilot
        time.sleep(0.5)                                  # the simulated GPS fix
        commands, send = autopilot.commands, autopilot.commands.long
        disarmed: list[bool] = []

        def delayed(command: int, *args, **kwargs):
            if command == mavlink.MAV_CMD_NAV_TAKEOFF and not disarmed:
                time.sleep(0.5)
                disarmed.append(not autopilot.is_armed())
            return send(command, *args, **kwargs)
        commands.long = delayed
        autopilot.takeoff(5.0)
        deadline = time.monotonic() + 20.0 / SPEED
        while -session.latest("LOCAL_POSITION_NED").z < 4.5:
            assert time.monotonic() < deadline, "no climb after the take-off command"
            time.sleep(0.05)
        assert disarmed == [True] and autopilot.is_armed()

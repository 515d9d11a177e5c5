"""`mavplan sitl`: the built-in simulated quadrotor, PX4 or ArduPilot Copter (same options as
`python -m sitl`)."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    from sitl.cli import add_arguments, run

    parser = subparsers.add_parser(
        "sitl", help="run the built-in simulated quadrotor (PX4 or ArduPilot) on MAVLink",
        description="A simulated quadrotor with a PX4 (default) or ArduPilot Copter "
                    "(--autopilot ardupilot) personality: sends to udp 127.0.0.1:14540 and :14550 "
                    "by default and answers whoever talks to it. --vehicles N simulates N of them "
                    "on the same endpoints (system ids 1..N). Stop it with Ctrl-C.")
    add_arguments(parser)
    parser.set_defaults(func=run)

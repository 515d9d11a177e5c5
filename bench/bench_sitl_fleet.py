"""Real-time factor of `python -m sitl --vehicles N`: N simulated vehicles hovering on one endpoint.

The simulator runs in its own process at `--speed K` (0 = as fast as it can) on udpin loopback;
a pymavlink ground station in this process arms every vehicle, takes each off to 5 m and,
once all hover, decodes every message for a window of wall time. The figure per vehicle is its
simulated seconds (ATTITUDE.time_boot_ms) over the window's wall seconds: at --speed K it should
be K for all of them (one loop, one clock), below K when the machine cannot keep up.

    python bench/bench_sitl_fleet.py [--vehicles 5 10] [--speed 1] [--window 10] [--autopilot px4]
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

TAKEOFF_ALT_M = 5.0


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def measure(vehicles: int, speed: float, window_s: float, autopilot: str) -> dict[int, float]:
    """{sysid: simulated s per wall s} over `window_s` of hovering."""
    port = free_udp_port()
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "--vehicles", str(vehicles), "--speed", f"{speed:g}",
                             "--autopilot", autopilot, "--mavlink", f"udpin://127.0.0.1:{port}",
                             *([] if autopilot == "ardupilot" else ["--param", f"MIS_TAKEOFF_ALT={TAKEOFF_ALT_M:g}"])],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        sysids = list(range(1, vehicles + 1))
        altitude: dict[int, float] = {}
        deadline = time.monotonic() + 60.0
        last_heartbeat = 0.0
        commanded = False
        while time.monotonic() < deadline:
            if time.monotonic() - last_heartbeat > 1.0:
                last_heartbeat = time.monotonic()
                gcs.mav.heartbeat_send(6, 8, 0, 0, 0)
                if len(altitude) == vehicles:   # every vehicle is talking: (re)command the laggards
                    for sysid in sysids:
                        if altitude[sysid] < TAKEOFF_ALT_M - 0.5:
                            arm_and_take_off(gcs, sysid, autopilot)
                    commanded = True
            msg = gcs.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=0.2)
            if msg is not None:
                altitude[msg.get_srcSystem()] = msg.relative_alt / 1000.0
            if commanded and len(altitude) == vehicles and min(altitude.values()) > TAKEOFF_ALT_M - 0.5:
                break
        else:
            raise SystemExit(f"the vehicles did not all take off: {altitude}")
        # (wall s at receipt, simulated s) of each vehicle's first and latest ATTITUDE
        first: dict[int, tuple[float, float]] = {}
        last: dict[int, tuple[float, float]] = {}
        wall0 = time.monotonic()
        while time.monotonic() - wall0 < window_s:
            msg = gcs.recv_match(type="ATTITUDE", blocking=True, timeout=0.2)
            if msg is None:
                continue
            stamp = (time.monotonic(), msg.time_boot_ms / 1000.0)
            first.setdefault(msg.get_srcSystem(), stamp)
            last[msg.get_srcSystem()] = stamp
        return {sysid: (last[sysid][1] - first[sysid][1]) / (last[sysid][0] - first[sysid][0])
                for sysid in sorted(first)}
    finally:
        proc.terminate()
        proc.wait(10)
        gcs.close()


def arm_and_take_off(gcs, sysid: int, autopilot: str) -> None:  # noqa: ANN001
    if autopilot == "ardupilot":
        gcs.mav.set_mode_send(sysid, 1, 4)                                         # GUIDED
        gcs.mav.command_long_send(sysid, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        gcs.mav.command_long_send(sysid, 1, 22, 0, 0, 0, 0, 0, 0, 0, TAKEOFF_ALT_M)
    else:
        gcs.mav.command_long_send(sysid, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        gcs.mav.command_long_send(sysid, 1, 22, 0, 0, 0, 0, float("nan"), float("nan"), float("nan"),
                                  float("nan"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, nargs="+", default=[5, 10])
    parser.add_argument("--speed", type=float, default=1.0)
    parser.add_argument("--window", type=float, default=10.0, help="wall seconds measured")
    parser.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4")
    args = parser.parse_args()
    for vehicles in args.vehicles:
        factors = measure(vehicles, args.speed, args.window, args.autopilot)
        values = list(factors.values())
        print(f"{args.autopilot} --vehicles {vehicles} --speed {args.speed:g}: real-time factor "
              f"min {min(values):.3f} mean {sum(values) / len(values):.3f} max {max(values):.3f} "
              f"over {len(values)} vehicles, {args.window:g} s wall, hovering at {TAKEOFF_ALT_M:g} m",
              flush=True)


if __name__ == "__main__":
    main()

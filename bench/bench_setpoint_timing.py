"""Setpoint stream timing at 50 Hz over loopback UDP: the deadline streamer paced on the
vehicle clock, beside a naive `send(); sleep(0.02)` loop, measured in the same run.

A stand-in vehicle runs in a child process: it sends HEARTBEAT and 50 Hz ATTITUDE stamped
with its own `time_boot_ms` (optionally K× faster than the wall clock) and time-stamps every
SET_POSITION_TARGET_LOCAL_NED it receives on its own clock. Figures per row: effective rate,
p50/p99/max interval error and cumulative drift over the run (vehicle-clock seconds).

    python bench/bench_setpoint_timing.py [--duration 10] [--speed 5] [--load N]

`--load N` runs N busy-looping processes during the measurement (a machine under full
CPU load); the load average before and after is printed either way.

`--flights` then shows what the timing buys end to end: a short box mission flown by
`fly_plan` against `python -m sitl` at 1x, 5x and 10x; the flown tracks, compared at equal
plan times, are the same trajectory whatever the simulator's speed.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import socket
import time
from typing import Any

import numpy as np

RATE_HZ = 50.0
PERIOD_S = 1.0 / RATE_HZ


def vehicle_process(conn: Any, speed: float) -> None:
    """Stand-in vehicle: telemetry out, setpoint arrival times (vehicle clock) back on `conn`."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink.dialects.v20 import common as mavlink

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.002)
    conn.send(sock.getsockname()[1])
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    boot = time.monotonic()

    def vehicle_s() -> float:
        return (time.monotonic() - boot) * speed

    peer = None
    arrivals: list[tuple[float, int, float]] = []   # (vehicle time, tick k, phase)
    next_telemetry = time.monotonic()
    next_heartbeat = next_telemetry
    while not conn.poll():
        now = time.monotonic()
        if peer is not None and now >= next_telemetry:
            ms = int(vehicle_s() * 1000)
            sock.sendto(mav.attitude_encode(ms, 0, 0, 0, 0, 0, 0).pack(mav), peer)
            next_telemetry += PERIOD_S / speed
        if peer is not None and now >= next_heartbeat:
            sock.sendto(mav.heartbeat_encode(2, 12, 1, 0, 4).pack(mav), peer)
            next_heartbeat += 1.0
        try:
            data, peer = sock.recvfrom(2048)
        except socket.timeout:
            continue
        stamp = vehicle_s()
        for message in mav.parse_buffer(data) or ():
            if message.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                arrivals.append((stamp, int(message.y), message.x))
    conn.recv()
    conn.send(np.array(arrivals))
    sock.close()


def start_vehicle(speed: float) -> tuple[Any, Any, int]:
    parent, child = mp.Pipe()
    process = mp.get_context("spawn").Process(target=vehicle_process, args=(child, speed),
                                              daemon=True)
    process.start()
    port = parent.recv()
    return process, parent, port


def stop_vehicle(process: Any, pipe: Any) -> np.ndarray:
    pipe.send("done")
    arrivals = pipe.recv()
    process.join(5)
    if process.is_alive():
        process.kill()
    return arrivals


def figures(arrivals: np.ndarray, phase: float) -> dict[str, float]:
    rows = arrivals[arrivals[:, 2] == phase]
    t, k = rows[:, 0], rows[:, 1]
    error_ms = (np.diff(t) - np.diff(k) * PERIOD_S) * 1000
    span_s = t[-1] - t[0]
    return {"n": len(t), "rate_hz": (len(t) - 1) / span_s,
            "p50_ms": float(np.percentile(np.abs(error_ms), 50)),
            "p99_ms": float(np.percentile(np.abs(error_ms), 99)),
            "max_ms": float(np.max(np.abs(error_ms))),
            "drift_ms": float((span_s - (k[-1] - k[0]) * PERIOD_S) * 1000),
            "span_s": span_s, "missed": int(k[-1] - k[0] + 1 - len(t))}


def run(speed: float, duration_s: float, naive: bool) -> np.ndarray:
    from mavplan.link.pacing import VehicleClock
    from mavplan.link.session import Session
    from mavplan.link.streamer import SetpointNed, SetpointStreamer, encode_setpoint
    from mavplan.link.telemetry_watch import TelemetryWatch

    process, pipe, port = start_vehicle(speed)
    try:
        with Session(f"udpout://127.0.0.1:{port}") as session:
            vehicle = session.wait_vehicle(timeout_s=5.0)
            if naive:   # the baseline: wall-clock sleep after each send
                end = time.monotonic() + duration_s
                k = 0
                while time.monotonic() < end:
                    session.send(encode_setpoint(session.mav, SetpointNed((1.0, k, 0.0)),
                                                 0, vehicle.system_id, 1))
                    k += 1
                    time.sleep(PERIOD_S)
            else:
                clock = VehicleClock()
                watch = TelemetryWatch(session, clock)
                deadline = time.monotonic() + 5.0
                while not clock.ready or clock.span_s < 1.0:
                    if time.monotonic() > deadline:
                        raise SystemExit("no vehicle clock")
                    time.sleep(0.05)
                streamer = SetpointStreamer(mav=session.mav, send=session.send, clock=clock,
                                            source=lambda t: None, target_system=1,
                                            rate_hz=RATE_HZ, watch=watch)
                end_s = clock.vehicle_s(time.monotonic()) + duration_s * speed

                def source(t_s: float) -> SetpointNed | None:
                    if t_s > end_s:
                        return None
                    return SetpointNed((2.0, float(streamer.pacer.tick), 0.0))
                streamer.source = source
                streamer.start()
                streamer.join(duration_s * 2 + 5)
                watch.close()
                if streamer.error:
                    raise streamer.error
    finally:
        arrivals = stop_vehicle(process, pipe)
    return arrivals


BOX_MISSION = """
name: timing-box
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}
frame: local
waypoints:
  - {north_m: 0, east_m: 0, alt_m: 10}
  - {north_m: 40, east_m: 0, alt_m: 15}
  - {north_m: 40, east_m: 40, alt_m: 15}
end: hold
"""


def flights(speeds: tuple[float, ...] = (1.0, 5.0, 10.0)) -> None:
    """Fly the box at each simulator speed; print tracking and track-to-track differences."""
    import tempfile
    from pathlib import Path

    from mavplan.compiler import compile_mission
    from mavplan.demo import format_figures, start_sitl, vehicle_params_for
    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.session import Session
    from mavplan.mission import load_mission

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "box.yaml"
        path.write_text(BOX_MISSION)
        plan = compile_mission(load_mission(path))
    tracks = {}
    for speed in speeds:
        with start_sitl(speed=speed, home=plan.home, params=vehicle_params_for(plan)) as sitl, \
                Session(sitl.url) as session:
            summary = fly_plan(session, plan, FlyOptions())
        print(f"fly at {speed:4g}x: {format_figures(summary)}")
        tracks[speed] = summary.track
    t = np.linspace(0.0, plan.duration_s, 1000)
    base = tracks[speeds[0]]
    for speed in speeds[1:]:
        track = tracks[speed]
        gap = np.linalg.norm(np.stack([np.interp(t, track[:, 0], track[:, i])
                                       - np.interp(t, base[:, 0], base[:, i])
                                       for i in (1, 2, 3)], axis=1), axis=1)
        print(f"flown track at {speed:g}x against {speeds[0]:g}x: RMS difference "
              f"{np.sqrt(np.mean(gap * gap)):.3f} m, max {gap.max():.3f} m")


def _spin() -> None:
    while True:
        pass


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per row")
    parser.add_argument("--speed", type=float, default=5.0, help="vehicle speed of row 3")
    parser.add_argument("--load", type=int, default=0, metavar="N",
                        help="busy-looping processes to run meanwhile (default 0)")
    parser.add_argument("--flights", action="store_true",
                        help="also fly a box in the simulator at 1x, 5x and 10x and compare")
    args = parser.parse_args()
    load_before = os.getloadavg()
    hogs = [mp.get_context("spawn").Process(target=_spin, daemon=True) for _ in range(args.load)]
    for hog in hogs:
        hog.start()
    try:
        rows = [("naive send(); sleep(0.02), 1x vehicle", run(1.0, args.duration, True), 1.0),
                ("deadline on vehicle clock, 1x vehicle", run(1.0, args.duration, False), 2.0),
                (f"deadline on vehicle clock, {args.speed:g}x vehicle",
                 run(args.speed, args.duration, False), 2.0)]
    finally:
        for hog in hogs:
            hog.kill()
            hog.join(5)
    load_after = os.getloadavg()
    print(f"setpoint stream at {RATE_HZ:g} Hz (vehicle clock), loopback UDP, "
          f"{args.duration:g} s wall per row; load average {load_before[0]:.2f} before, "
          f"{load_after[0]:.2f} after, {os.cpu_count()} CPUs, {args.load} busy processes added")
    print(f"{'':42s} {'rate Hz':>9s} {'p50 ms':>7s} {'p99 ms':>7s} {'max ms':>7s} "
          f"{'drift ms':>9s} {'missed':>6s}")
    for name, arrivals, phase in rows:
        f = figures(arrivals, phase)
        print(f"{name:42s} {f['rate_hz']:9.3f} {f['p50_ms']:7.3f} {f['p99_ms']:7.3f} "
              f"{f['max_ms']:7.2f} {f['drift_ms']:9.2f} {f['missed']:6d}")
    print("interval error and drift are in vehicle-clock ms; drift = elapsed - ticks x period")
    if args.flights:
        flights()


if __name__ == "__main__":
    main()

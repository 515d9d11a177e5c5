"""Real-time factor of the simulated PX4 and ArduPilot Copter flying a mission end to end over
loopback MAVLink.

The vehicle runs as `python -m sitl --speed 0` (as fast as it can) in its own process with
telemetry at the default rates; a pymavlink ground station in this process uploads a mission,
arms, starts it, and decodes every message until the vehicle has landed and disarmed. The
figure is simulated seconds (from the vehicle's time_boot_ms) per wall second. Beside it, in
the same run: the same autopilot stepped in-process without sockets, and the bare closed loop
(sitl.core physics + controller) flying the same waypoints. Both personalities fly the same
mission in the same run: PX4 armed then MISSION_START; ArduPilot (item 0 = home, a take-off
item) armed in GUIDED then MISSION_START, which switches it to AUTO.

    python bench/bench_sitl_mavlink.py
"""

from __future__ import annotations

import math
import os
import statistics
import subprocess
import sys
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

from sitl.autopilot.mission import MissionItem  # noqa: E402
from sitl.autopilot.modes import Mode  # noqa: E402
from sitl.autopilot.server import CONTROL_DT_S, DEFAULT_HOME, personality  # noqa: E402
from sitl.core.sim import Setpoint, Simulator  # noqa: E402

HOME = DEFAULT_HOME
ALT_M = 20.0
# a 150 m x 100 m circuit with a diagonal, then land at the last waypoint
WAYPOINTS_NE = [(150.0, 0.0), (150.0, 100.0), (0.0, 100.0), (75.0, 50.0), (0.0, 0.0)]


def mission_items(autopilot: str = "px4") -> list[MissionItem]:
    home = (int(HOME.lat_deg * 1e7), int(HOME.lon_deg * 1e7))
    items = [] if autopilot == "px4" else [MissionItem(0, 0, 16, 0, 1, 0, 0, 0, 0, *home, 0.0)]
    items.append(MissionItem(len(items), 6, 22, 1, 1, math.nan, math.nan, math.nan, math.nan,
                             *home, ALT_M))
    for n, e in WAYPOINTS_NE:
        lat, lon, _ = HOME.to_geodetic(n, e, 0.0)
        items.append(MissionItem(len(items), 6, 16, 0, 1, 0.0, 2.0, 0.0, math.nan,
                                 int(round(lat * 1e7)), int(round(lon * 1e7)), ALT_M))
    items.append(MissionItem(len(items), 6, 21, 0, 1, 0.0, 0.0, 0.0, math.nan, 0, 0, 0.0))
    return items


# The commands that start the mission: (command, params) in order.
START = {"px4": ((400, (1,)), (300, (0, 0))),
         "ardupilot": ((176, (1, 4)), (400, (1,)), (300, (0, 0)))}


def over_mavlink(autopilot: str = "px4") -> tuple[float, float, int]:
    """(simulated s, wall s, messages decoded) for the whole flight over UDP loopback."""
    probe = mavutil.mavlink_connection("udpin:127.0.0.1:0")
    port = probe.port.getsockname()[1]
    probe.close()
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "--speed", "0", "--autopilot", autopilot,
                             "--mavlink", f"udpin://127.0.0.1:{port}",
                             "--home", f"{HOME.lat_deg},{HOME.lon_deg},{HOME.alt_m}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255, source_component=190)
    try:
        deadline = time.monotonic() + 10
        while gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2) is None:
            gcs.mav.heartbeat_send(6, 8, 0, 0, 0)
            if time.monotonic() > deadline:
                raise RuntimeError("vehicle did not start")
        items = mission_items(autopilot)
        gcs.mav.mission_count_send(1, 1, len(items), 0)
        while True:
            m = gcs.recv_match(type=["MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=3)
            if m is None:
                raise RuntimeError("upload stalled")
            if m.get_type() == "MISSION_ACK":
                break
            it = items[m.seq]
            gcs.mav.mission_item_int_send(1, 1, it.seq, it.frame, it.command, it.current, it.autocontinue,
                                          it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z, 0)
        while True:  # wait for GPS fix (pre-arm health bit)
            s = gcs.recv_match(type="SYS_STATUS", blocking=True, timeout=3)
            if s is not None and s.onboard_control_sensors_health & 0x10000000:
                break
        t_sim0 = None
        wall0 = time.perf_counter()
        for command, params in START[autopilot]:
            gcs.mav.command_long_send(1, 1, command, 0, *(list(params) + [0] * (7 - len(params))))
            if gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=3,
                              condition=f"COMMAND_ACK.command=={command}") is None:
                raise RuntimeError(f"command {command} not answered")
        count, armed_seen, t_sim = 0, False, 0.0
        while True:
            m = gcs.recv_match(blocking=True, timeout=5)
            if m is None:
                raise RuntimeError("vehicle went silent")
            count += 1
            if hasattr(m, "time_boot_ms"):
                t_sim = m.time_boot_ms / 1000.0
                t_sim0 = t_sim if t_sim0 is None else t_sim0
            if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 1:
                armed = bool(m.base_mode & 128)
                armed_seen |= armed
                if armed_seen and not armed:
                    break
        wall = time.perf_counter() - wall0
        return t_sim - (t_sim0 or 0.0), wall, count
    finally:
        gcs.close()
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()


class _Null:
    def write(self, _data: bytes) -> None:
        pass


def in_process_autopilot(autopilot: str = "px4") -> tuple[float, float]:
    """Same mission, same autopilot and telemetry encoding, no sockets."""
    cls, _ = personality(autopilot)
    ap = cls(Simulator(), _Null(), home=HOME)
    ap.protocol.plans[0] = mission_items(autopilot)
    ap._on_plan_changed(0)     # as the mission protocol does once an upload completes
    while not ap.prearm_ok:
        ap.tick(CONTROL_DT_S, 10)
    wall0 = time.perf_counter()
    sim0 = ap.now_s
    if autopilot == "px4":
        ap.arm()
        ap.set_mode(Mode.MISSION)
    else:
        for command, params in START[autopilot]:
            result = ap.execute_command(command, list(params) + [0.0] * (7 - len(params)), (255, 190))
            if result != 0:
                raise RuntimeError(f"command {command}: result {result}")
    while ap.armed and ap.now_s - sim0 < 600:
        ap.tick(CONTROL_DT_S, 10)
    return ap.now_s - sim0, time.perf_counter() - wall0


def bare_closed_loop(duration_s: float) -> tuple[float, float]:
    """sitl.core only: physics + cascade controller following the same waypoints."""
    sim = Simulator()
    sim.arm()
    sim.set_limits(horizontal_speed_m_s=5.0, up_speed_m_s=3.0, down_speed_m_s=1.5, tilt_max_deg=45.0)
    targets = [(0.0, 0.0, -ALT_M)] + [(n, e, -ALT_M) for n, e in WAYPOINTS_NE]
    i = 0
    wall0 = time.perf_counter()
    while sim.time_s < duration_s:
        s = sim.state
        t = targets[min(i, len(targets) - 1)]
        if math.dist(s.position_ned_m, t) < 2.0:
            i += 1
        sim.set_setpoint(Setpoint(position_ned_m=t))
        sim.step(10)
    return sim.time_s, time.perf_counter() - wall0


def main() -> None:
    runs = 3
    print(f"mission: take-off to {ALT_M:.0f} m, {len(WAYPOINTS_NE)} waypoints (~580 m), land; physics 1 kHz; "
          f"median of {runs} runs")
    bare_rtf = math.nan
    for autopilot in ("px4", "ardupilot"):
        link, inproc, bare = [], [], []
        for _ in range(runs):
            sim_s, wall_s, n = over_mavlink(autopilot)
            link.append((sim_s / wall_s, sim_s, wall_s, n))
            a_sim, a_wall = in_process_autopilot(autopilot)
            inproc.append(a_sim / a_wall)
            if autopilot == "px4":
                b_sim, b_wall = bare_closed_loop(a_sim)
                bare.append(b_sim / b_wall)
        if bare:
            bare_rtf = statistics.median(bare)
        rtf = statistics.median(r[0] for r in link)
        sim_s, wall_s, n = sorted(link)[runs // 2][1:]
        print(f"{autopilot}: sitl over loopback MAVLink (separate process, default telemetry): {rtf:6.1f}x "
              f"real time ({sim_s:.0f} s simulated in {wall_s:.1f} s wall, {n} messages decoded, "
              f"{n / wall_s:.0f} msg/s)")
        print(f"{autopilot}: same autopilot in-process, no sockets: {statistics.median(inproc):6.1f}x")
        print(f"{autopilot}: MAVLink/autopilot overhead vs the bare loop: {bare_rtf / rtf:.2f}x slower; "
              f"target >= 20x")
    print(f"bare closed loop (sitl.core physics + controller), same waypoints: {bare_rtf:6.1f}x")


if __name__ == "__main__":
    main()

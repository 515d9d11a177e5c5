"""The reliability campaign's flight scenarios: `fly` under loss and latency, a link cut and
a shorter dropout, the ground station killed, the vehicle restarted (see bench/reliability.py).
Each takes (seed, work directory) and returns a RunResult."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "link"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from lossy_relay import Impairment, LossyRelay  # noqa: E402

from reliability_rig import (MODE_COMMAND_IDS, SET_POSITION_TARGET_LOCAL_NED, Observer,  # noqa: E402
                             RunResult, fault_plan, flight_rig, setpoints_after, start_vehicle)


def fly_lossy(seed: int, work_dir: Path, *, speed: float = 5.0, loss: float = 0.1,
              latency_s: float = 0.05, jitter_s: float = 0.02,
              latency_lead: bool = True) -> RunResult:
    """Fly the plan through `loss` each way and latency_s ± jitter_s (vehicle time);
    `latency_lead` False flies without computing setpoints ahead by the measured delay."""
    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.session import Session
    plan = fault_plan(work_dir)
    rule = Impairment(loss=loss, latency_s=(latency_s - jitter_s) / speed,
                      jitter_s=2 * jitter_s / speed)
    with flight_rig(plan, speed, seed) as (vehicle, _observer), \
            LossyRelay(("127.0.0.1", vehicle.ports[0]), up=rule, down=rule, seed=seed) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        summary = fly_plan(session, plan, FlyOptions(tlog_path=work_dir / f"lossy-{seed}.tlog",
                                                     latency_lead=latency_lead))
        dropped = relay.stats["up"].dropped + relay.stats["down"].dropped
    result = RunResult(seed, passed=summary.completed, detail=summary.headline,
                       figures={"rms_m": summary.rms_tracking_error_m,
                                "max_m": summary.max_tracking_error_m, "dropped": dropped,
                                "round_trip_ms": summary.round_trip_ms,
                                "lead_ms": summary.setpoint_lead_ms})
    if not summary.completed:
        result.lost.append(f"flight {summary.outcome}")
    if not math.isfinite(summary.rms_tracking_error_m):
        result.lost.append("no tracking error")
        result.passed = False
    return result


def link_cut(seed: int, work_dir: Path, *, speed: float = 5.0, cut_s: float = 3.0,
             cut_at_s: float | None = None) -> RunResult:
    """Cut the link both ways for `cut_s` (vehicle time) a seeded moment into the plan (or
    at plan time `cut_at_s`, up to its end + 1 s when the end action is commanded); `fly`
    runs with its default options.

    Checked: the vehicle's offboard-loss failsafe acted (seen on the observer link); the
    ground station reported the loss, sent no setpoint after the cut ended, and no command
    reached the vehicle after the cut began (its failsafe landing is left alone)."""
    import random

    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.session import Session
    plan = fault_plan(work_dir)
    if cut_at_s is None:
        cut_at_s = random.Random(seed).uniform(1.0, plan.duration_s - 5.0)
    with flight_rig(plan, speed, seed) as (vehicle, observer), \
            LossyRelay(("127.0.0.1", vehicle.ports[0]), seed=seed, record=True) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        def progress(reading: Any) -> None:
            if reading.phase == "flying" and reading.plan_time_s >= cut_at_s and not relay.cuts:
                relay.cut(cut_s / speed)
        summary = fly_plan(session, plan, FlyOptions(
            progress=progress, progress_interval_s=0.01, tlog_path=work_dir / f"cut-{seed}.tlog"))
        returned = time.monotonic()
        if not relay.cuts:
            return RunResult(seed, False, [f"no cut: flight {summary.outcome}"], summary.headline)
        cut_start, cut_end = relay.cuts[0]
        failsafe = observer.wait("Failsafe: offboard control lost", 5.0, after_s=cut_start)
        landing = observer.wait("mode AUTO.LAND", 2.0, after_s=cut_start)
        time.sleep(max(0.0, cut_end + 1.0 / speed - time.monotonic()))
        blind = setpoints_after(relay, cut_end)
        commands = sum(1 for r in list(relay.log) if r.direction == "up" and r.forwarded
                       and r.wall_s >= cut_start and set(r.message_ids) & MODE_COMMAND_IDS)
        last_setpoint = max((r.wall_s for r in relay.log if r.direction == "up"
                             and SET_POSITION_TARGET_LOCAL_NED in r.message_ids), default=math.nan)
        final_mode = observer.last("mode")
    result = RunResult(seed, passed=False, detail=f"cut at plan t={cut_at_s:.1f} s; "
                       f"{summary.headline}; vehicle then in {final_mode}")
    if failsafe is None or landing is None:
        result.lost.append("no offboard-loss failsafe")
    if summary.outcome not in ("link lost", "failsafe"):
        result.lost.append(f"not reported (outcome {summary.outcome})")
    if blind:
        result.lost.append(f"{blind} setpoints streamed after the cut")
    if commands or final_mode != "AUTO.LAND":
        result.lost.append(f"failsafe landing overridden ({commands} commands, vehicle in "
                           f"{final_mode})")
    result.passed = not result.lost
    result.figures = {"stopped_s": (last_setpoint - cut_start) * speed,
                      "returned_s": (returned - cut_start) * speed,
                      "failsafe_s": ((failsafe or math.nan) - cut_start) * speed,
                      "blind_setpoints": float(blind), "commands": float(commands)}
    return result


def link_dropout(seed: int, work_dir: Path, *, speed: float = 5.0,
                 dropout_s: float = 0.5) -> RunResult:
    """Cut the link both ways for `dropout_s` (vehicle time, under the vehicle's 1 s
    setpoint timeout) a seeded moment into the plan: the flight must ride it out."""
    import random

    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.session import Session
    plan = fault_plan(work_dir)
    cut_at_s = random.Random(seed).uniform(1.0, plan.duration_s - 3.0)
    with flight_rig(plan, speed, seed) as (vehicle, observer), \
            LossyRelay(("127.0.0.1", vehicle.ports[0]), seed=seed) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        def progress(reading: Any) -> None:
            if reading.phase == "flying" and reading.plan_time_s >= cut_at_s and not relay.cuts:
                relay.cut(dropout_s / speed)
        summary = fly_plan(session, plan, FlyOptions(progress=progress, progress_interval_s=0.01))
        failsafe = observer.seen("Failsafe: offboard control lost")
    result = RunResult(seed, passed=False, detail=f"dropout at plan t={cut_at_s:.1f} s; "
                       f"{summary.headline}", figures={"rms_m": summary.rms_tracking_error_m,
                                                       "max_m": summary.max_tracking_error_m})
    if not relay.cuts:
        result.lost.append("no dropout")
    if not summary.completed:
        result.lost.append(f"flight {summary.outcome}")
    if failsafe is not None:
        result.lost.append("vehicle failsafe")
    result.passed = not result.lost
    return result


def check_tlog(path: Path) -> tuple[int, float, list[str]]:
    """(complete records, Unix time of the last one, problems): every record but a partial
    last one must be whole and CRC-good, read alike by mavplan.tlog and pymavlink."""
    from pymavlink import mavutil

    from mavplan.tlog import Tlog
    log = Tlog.open(path, "common")
    stats = log.stats()
    problems = []
    if stats.garbage_bytes or stats.resyncs:
        problems.append(f"{stats.garbage_bytes} unreadable bytes")
    if stats.bad_crc or stats.unknown_msgid:
        problems.append(f"{stats.bad_crc + stats.unknown_msgid} corrupt records")
    reader = mavutil.mavlink_connection(str(path), dialect="common")
    try:
        count = 0
        while reader.recv_msg() is not None:
            count += 1
    finally:
        reader.close()
    if count != stats.good:
        problems.append(f"pymavlink read {count} messages, mavplan.tlog {stats.good}")
    last_s = (stats.last_time_us or 0) * 1e-6
    return stats.good, last_s, problems


def gcs_killed(seed: int, work_dir: Path, *, speed: float = 5.0,
               kill_after_s: float | None = None) -> RunResult:
    """SIGKILL a `mavplan fly` process a seeded moment into the plan: the vehicle must land
    and disarm by its own failsafe; the tlog must read to its last record."""
    import random

    from mavplan.plan import save_plan
    plan = fault_plan(work_dir)
    plan_path = save_plan(plan, work_dir / f"fault-box-{seed}.mavplan.json")
    tlog = work_dir / f"killed-{seed}.tlog"
    if kill_after_s is None:
        kill_after_s = random.Random(seed).uniform(1.0, plan.duration_s)
    result = RunResult(seed, passed=False)
    with flight_rig(plan, speed, seed) as (vehicle, observer):
        fly = subprocess.Popen([sys.executable, "-m", "mavplan", "fly", str(plan_path),
                                "--connect", vehicle.url(0), "--tlog", str(tlog), "--quiet"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            offboard = observer.wait("mode OFFBOARD", 30.0)
            if offboard is None:
                return RunResult(seed, False, ["never reached offboard"], "")
            time.sleep(kill_after_s / speed)
            fly.send_signal(signal.SIGKILL)
            killed, killed_unix_s = time.monotonic(), time.time()
            fly.wait(5.0)
        finally:
            if fly.poll() is None:
                fly.kill()
                fly.wait(5.0)
        failsafe = observer.wait("Failsafe: offboard control lost", 3.0 + 5.0 / speed, killed)
        landed = observer.wait("landed on ground", 5.0 + 60.0 / speed, killed)
        disarmed = observer.wait("armed False", 3.0 + 10.0 / speed, killed)
    if failsafe is None:
        result.lost.append("no offboard-loss failsafe")
    if landed is None or disarmed is None:
        result.lost.append("vehicle did not land and disarm")
    if not tlog.is_file():
        result.lost.append("no tlog")
        return result
    records, last_s, problems = check_tlog(tlog)
    result.lost += [f"tlog: {p}" for p in problems]
    if killed_unix_s - last_s > 0.5:   # telemetry arrives at 50+ Hz: nothing held back
        result.lost.append(f"tlog ends {killed_unix_s - last_s:.1f} s before the kill")
    result.passed = not result.lost
    result.detail = (f"killed {kill_after_s:.1f} s after offboard; tlog {records} records")
    result.figures = {"failsafe_s": ((failsafe or math.nan) - killed) * speed,
                      "disarmed_s": ((disarmed or math.nan) - killed) * speed,
                      "records": float(records), "tlog_gap_s": killed_unix_s - last_s}
    return result


def vehicle_restart(seed: int, work_dir: Path, *, speed: float = 5.0,
                    restart_at_s: float | None = None) -> RunResult:
    """Kill the simulator a seeded moment (or `restart_at_s`) into the plan and start a new
    one on the same port: the ground station must report a restart and stop; the new vehicle
    stays on the ground, disarmed."""
    import random

    from mavplan.link.fly import FlyOptions, fly_plan
    from mavplan.link.session import Session
    plan = fault_plan(work_dir)
    if restart_at_s is None:
        restart_at_s = random.Random(seed).uniform(1.0, plan.duration_s - 2.0)
    vehicles = [start_vehicle(plan, speed=speed, seed=seed)]
    rebooted: list[float] = []
    try:
        with LossyRelay(("127.0.0.1", vehicles[0].ports[0]), seed=seed, record=True) as relay, \
                Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
            def progress(reading: Any) -> None:
                if reading.phase == "flying" and reading.plan_time_s >= restart_at_s \
                        and not rebooted:
                    vehicles[0].kill()
                    rebooted.append(time.monotonic())
                    vehicles.append(start_vehicle(plan, speed=speed, seed=seed,
                                                  port=vehicles[0].ports[0]))
            summary = fly_plan(session, plan, FlyOptions(progress=progress,
                                                         progress_interval_s=0.01))
            returned = time.monotonic()
            late = setpoints_after(relay, returned)
        after = None
        if len(vehicles) == 2:
            observer = Observer(vehicles[1])
            time.sleep(0.5)
            after = {key: observer.last(key) for key in ("mode", "armed", "landed")}
            observer.close()
    finally:
        for vehicle in vehicles:
            vehicle.stop()
    result = RunResult(seed, passed=False, detail=f"restart at plan t={restart_at_s:.1f} s; "
                       f"{summary.headline}")
    if summary.outcome != "vehicle restarted" or "stopped streaming" not in summary.message:
        result.lost.append(f"restart not reported (outcome {summary.outcome})")
    if late:
        result.lost.append(f"{late} setpoints after the flight ended")
    if after is None or after.get("armed") or after.get("landed") != "on ground":
        result.lost.append(f"new vehicle not idle on the ground ({after})")
    result.passed = not result.lost
    if rebooted:
        result.figures = {"noticed_wall_s": returned - rebooted[0]}
    return result

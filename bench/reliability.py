"""Reliability campaign: mission transfers and flights under injected faults, as a table.

    python bench/reliability.py                      # every scenario, 20 runs each
    python bench/reliability.py --runs 5 --scenario cut --scenario kill -o table.md

Each run gets a seed (relay randomness and simulator turbulence seed: `--seed0` + run
index), printed in the table, so any run can be repeated. Traffic goes through the seeded
lossy relay (tests/link/lossy_relay.py) on 127.0.0.1; vehicles are the built-in simulator
(`python -m sitl`, in a child process for flights, in-process for mission transfers so its
stored mission can be read directly). The relay works on the wall clock while the simulator
runs K times faster, so latencies and cuts are given in the vehicle's time and divided by K
on the relay. "Lost" counts what must never happen: a corrupted or partial mission on the
vehicle, a setpoint streamed blindly after a cut, an unreadable tlog record, an unreported
restart, a vehicle left flying without a ground station.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "link"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from lossy_relay import Impairment, LossyRelay  # noqa: E402
from link_mission_samples import survey  # noqa: E402

from mavplan.errors import LinkError  # noqa: E402
from reliability_flights import (fly_lossy, gcs_killed, link_cut, link_dropout,  # noqa: E402
                                 vehicle_restart)
from reliability_rig import RunResult, fault_plan  # noqa: E402

__all__ = ["RunResult", "fault_plan", "fly_lossy", "gcs_killed", "link_cut", "link_dropout",
           "mission_transfer", "table", "vehicle_restart"]


# --------------------------------------------------------------------------- missions
def _wire(items: Any) -> list[Any]:
    """Items (mavplan MissionItem or the simulator's stored items) at wire precision."""
    from types import SimpleNamespace

    from mavplan.link.mission_wire import WireItem, decode_item
    out = []
    for item in items:
        if isinstance(item.x, int):   # the simulator stores MISSION_ITEM_INT fields
            item = decode_item(SimpleNamespace(**vars(item), get_type=lambda: "MISSION_ITEM_INT"))
        out.append(WireItem.of(item))
    return out


def mission_transfer(seed: int, work_dir: Path, *, loss: float = 0.3, count: int = 200,
                     item_timeout_s: float = 0.02, timeout_s: float = 0.2) -> RunResult:
    """Upload `count` items over an old 12-item mission, then download, through `loss` each
    way. The vehicle's stored mission is read in-process every few ms during the transfer:
    it must always be the whole old or the whole new mission."""
    from mavplan.link.mission_client import MissionClient
    from mavplan.link.session import Session
    from sitl.server import Sitl, SitlConfig
    old, new = survey(12, lat0=47.3960), survey(count)
    old_wire, new_wire = _wire(old), _wire(new)
    result = RunResult(seed, passed=False)
    sitl = Sitl(SitlConfig(endpoints=["udpin://127.0.0.1:0"], speed=0.2, seed=seed)).start()
    seen_other: list[int] = []
    done = threading.Event()

    def stored() -> list[Any]:
        with sitl.lock:
            return list(sitl.autopilot.protocol.plans[0])

    def watch() -> None:   # never a partial or mixed mission, at any instant
        last = None
        while not done.wait(0.005):
            with sitl.lock:
                plan = sitl.autopilot.protocol.plans[0]
            if plan is not last:
                last = plan
                if _wire(plan) not in (old_wire, new_wire):
                    seen_other.append(len(plan))
    try:
        with LossyRelay(("127.0.0.1", sitl.ports[0]), seed=seed) as relay, \
                Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
            session.wait_vehicle(5.0)
            client = MissionClient(session, item_timeout_s=item_timeout_s, timeout_s=timeout_s)
            client.upload(old)   # before the impairment
            watcher = threading.Thread(target=watch, daemon=True)
            watcher.start()
            relay.up = Impairment(loss=loss)
            relay.down = Impairment(loss=loss)
            started = time.monotonic()
            errors = []
            try:
                upload = client.upload(new)
                if not upload.verified:
                    errors.append("upload not verified")
            except LinkError as error:
                errors.append(f"upload: {error}")
            result.figures["upload_s"] = time.monotonic() - started
            on_vehicle = _wire(stored())
            if not errors and on_vehicle != new_wire:
                result.lost.append("upload reported verified but the vehicle holds another "
                                   "mission")
            started = time.monotonic()
            try:
                down = client.download()
                if _wire(down.items) != on_vehicle:
                    result.lost.append("download differs from the vehicle's stored mission")
            except LinkError as error:
                errors.append(f"download: {error}")
            result.figures["download_s"] = time.monotonic() - started
            done.set()
            watcher.join(2.0)
            result.figures["dropped"] = relay.stats["up"].dropped + relay.stats["down"].dropped
    finally:
        done.set()
        sitl.stop()
    if seen_other:
        result.lost.append(f"the vehicle held a partial/mixed mission ({seen_other[0]} items)")
    final = "new" if on_vehicle == new_wire else "old" if on_vehicle == old_wire else "other"
    result.passed = not result.lost
    result.detail = (f"vehicle holds the {final} mission; "
                     + ("; ".join(errors) if errors else "uploaded, verified, downloaded"))
    result.figures["failed_cleanly"] = float(bool(errors))
    return result


# --------------------------------------------------------------------------- campaign
@dataclass(frozen=True)
class Scenario:
    title: str
    conditions: str
    run: Callable[[int, Path], RunResult]
    figures: Callable[[list[RunResult]], str]


def _median(results: list[RunResult], key: str) -> float:
    values = sorted(r.figures[key] for r in results
                    if key in r.figures and math.isfinite(r.figures[key]))
    return values[len(values) // 2] if values else math.nan


def _largest(results: list[RunResult], key: str) -> float:
    values = [r.figures[key] for r in results if math.isfinite(r.figures.get(key, math.nan))]
    return max(values) if values else math.nan


SCENARIOS: dict[str, Scenario] = {
    "mission": Scenario(
        "mission upload + download, 200 items",
        "30 % loss each way over an old 12-item mission; client item timeout 0.02 s, "
        "transaction 0.2 s, 5 retries (loopback); stored mission read in-process every 5 ms",
        mission_transfer,
        lambda rs: (f"{sum(1 for r in rs if not r.figures.get('failed_cleanly'))} verified, "
                    f"{sum(1 for r in rs if r.figures.get('failed_cleanly'))} failed with a "
                    f"clear error; upload median {_median(rs, 'upload_s'):.1f} s, download "
                    f"{_median(rs, 'download_s'):.1f} s")),
    "clean": Scenario(
        "`fly` on a clean link (baseline)",
        "relay in the path, no loss, no added latency, 5x",
        lambda seed, work: fly_lossy(seed, work, loss=0.0, latency_s=0.0, jitter_s=0.0),
        lambda rs: (f"tracking error RMS median {_median(rs, 'rms_m'):.3f} m, worst max "
                    f"{_largest(rs, 'max_m'):.3f} m")),
    "lossy": Scenario(
        "`fly` under loss and latency",
        "10 % loss each way, latency 50 ± 20 ms of vehicle time (10 ± 4 ms wall at 5x)",
        fly_lossy,
        lambda rs: (f"tracking error RMS median {_median(rs, 'rms_m'):.3f} m, worst max "
                    f"{_largest(rs, 'max_m'):.3f} m; round trip median "
                    f"{_median(rs, 'round_trip_ms'):.0f} ms wall, setpoints computed "
                    f"{_median(rs, 'lead_ms'):.0f} ms (vehicle) ahead")),
    "lossy-nolead": Scenario(
        "`fly` under loss and latency, no lead (baseline)",
        "as above, with setpoints computed for the estimated vehicle time now "
        "(`FlyOptions(latency_lead=False)`)",
        lambda seed, work: fly_lossy(seed, work, latency_lead=False),
        lambda rs: (f"tracking error RMS median {_median(rs, 'rms_m'):.3f} m, worst max "
                    f"{_largest(rs, 'max_m'):.3f} m")),
    "cut": Scenario(
        "3 s link cut mid-flight",
        "both ways, 3 s of vehicle time (0.6 s wall at 5x); `fly` defaults; vehicle "
        "COM_OF_LOSS_T 1 s, COM_OBL_ACT Land",
        link_cut,
        lambda rs: (f"vehicle failsafe {_median(rs, 'failsafe_s'):.1f} s, ground station "
                    f"stopped streaming {_median(rs, 'stopped_s'):.1f} s after the cut began "
                    f"(median, vehicle time); setpoints after the cut: "
                    f"{_largest(rs, 'blind_setpoints'):.0f}; commands reaching the vehicle "
                    f"after the cut began: {_largest(rs, 'commands'):.0f}; the vehicle kept "
                    f"landing")),
    "dropout": Scenario(
        "0.5 s link dropout mid-flight",
        "both ways, 0.5 s of vehicle time (0.1 s wall at 5x), under the vehicle's 1 s "
        "COM_OF_LOSS_T; `fly` defaults",
        link_dropout,
        lambda rs: (f"flight completed without a failsafe; tracking error RMS median "
                    f"{_median(rs, 'rms_m'):.3f} m, worst max {_largest(rs, 'max_m'):.3f} m")),
    "kill": Scenario(
        "ground station killed mid-flight",
        "SIGKILL of `mavplan fly` at a seeded moment, 5x; COM_OF_LOSS_T 1 s, Land",
        gcs_killed,
        lambda rs: (f"failsafe {_median(rs, 'failsafe_s'):.1f} s, disarmed on the ground "
                    f"{_median(rs, 'disarmed_s'):.1f} s after the kill (median, vehicle time); "
                    f"every tlog read to its last record, which is at most "
                    f"{_largest(rs, 'tlog_gap_s') * 1000:.0f} ms (wall) before the kill")),
    "restart": Scenario(
        "vehicle restarted mid-flight",
        "simulator killed and started again on the same port at a seeded moment, 5x "
        "(the new vehicle is up about 0.3 s wall, 1.5 s vehicle time, later)",
        vehicle_restart,
        lambda rs: (f"reported and stopped {_median(rs, 'noticed_wall_s'):.1f} s (wall, "
                    f"median) after the kill, including the new vehicle's start-up")),
}


def run_one(name: str, seed: int, keep: Path | None = None) -> RunResult:
    """One run of a scenario in a fresh temporary directory; a crash is a failed run. The
    files of a failed run (tlogs, plan) are copied to `keep`/NAME-SEED when given."""
    import shutil
    with tempfile.TemporaryDirectory(prefix=f"mavplan-{name}-") as work:
        try:
            result = SCENARIOS[name].run(seed, Path(work))
        except Exception as error:  # noqa: BLE001 (the table must show it, not stop)
            result = RunResult(seed, False, [f"run failed: {type(error).__name__}: {error}"])
        if keep is not None and not result.passed:
            shutil.copytree(work, keep / f"{name}-{seed}", dirs_exist_ok=True)
        return result


def _seeds(seeds: list[int]) -> str:
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))) and len(seeds) > 2:
        return f"{seeds[0]}–{seeds[-1]}"
    return ", ".join(map(str, seeds))


def table(results: dict[str, list[RunResult]], command: str) -> str:
    """The Markdown reliability table."""
    lines = ["| Scenario | Conditions | Runs | Passed | Lost | Figures | Seeds |",
             "|---|---|---|---|---|---|---|"]
    for name, runs in results.items():
        scenario = SCENARIOS[name]
        lost = [f"seed {r.seed}: {', '.join(r.lost)}" for r in runs if r.lost]
        lines.append(f"| {scenario.title} | {scenario.conditions} | {len(runs)} | "
                     f"{sum(r.passed for r in runs)} | {'; '.join(lost) or 'nothing'} | "
                     f"{scenario.figures(runs)} | {_seeds([r.seed for r in runs])} |")
    lines += ["", f"Measured with `{command}`."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=20, help="runs per scenario (20)")
    parser.add_argument("--scenario", action="append", choices=list(SCENARIOS),
                        help="scenario to run (repeatable; default all)")
    parser.add_argument("--seed0", type=int, default=1, help="seed of the first run (1)")
    parser.add_argument("-o", "--output", type=Path, help="also write the table (Markdown)")
    parser.add_argument("--keep", type=Path, metavar="DIR",
                        help="copy the files (tlogs) of failed runs to DIR/SCENARIO-SEED")
    args = parser.parse_args(argv)
    command = "python bench/reliability.py " + " ".join(argv if argv is not None else
                                                        sys.argv[1:])
    results: dict[str, list[RunResult]] = {}
    for name in args.scenario or list(SCENARIOS):
        results[name] = []
        for seed in range(args.seed0, args.seed0 + args.runs):
            started = time.monotonic()
            result = run_one(name, seed, args.keep)
            results[name].append(result)
            print(f"{name:8s} seed {seed:3d} {'pass' if result.passed else 'FAIL'} "
                  f"({time.monotonic() - started:4.1f} s) {result.detail}"
                  + (f" LOST: {', '.join(result.lost)}" if result.lost else ""), flush=True)
    text = table(results, command.strip())
    print("\n" + text, end="")
    if args.output:
        from mavplan.fileio import write_atomic
        write_atomic(args.output, text)
    return 0 if all(r.passed for rs in results.values() for r in rs) else 1


if __name__ == "__main__":
    os.environ.setdefault("MAVLINK20", "1")
    # On SIGTERM unwind through the finally blocks, so no simulator is left running.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    sys.exit(main())

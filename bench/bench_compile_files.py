"""`mavplan compile` of mission files at scale: reading, maths and writing against the in-process
compile, for WPL, .plan and YAML files of 3 … 100 000 waypoints.

Usage: python bench/bench_compile_files.py [--sizes 3,1000,10000,100000] [--repeat N]

Each mission is a seeded, gently turning random walk of 2-3 m legs at 10-30 m above home, inside a 1.5 km
square around home (so even 100 000 waypoints fly within a plan file's day), written by
mavplan's own writers (`format_wpl`, `format_qgc_plan`) and as native YAML (frame local).
Times are CPU time (user + system) of this process, and of the child for the CLI, best of
--repeat runs: the machine is shared, and contention only ever slows a run down, but wall-clock
time under load mostly measures the other processes (each row's log line also gives the
CLI's wall-clock time). For each file, in this process:
- read: `load_mission(FILE)` (text, parse, every field ranged, Mission built);
- maths: `compile_mission(mission)` (trajectory, exact limits, certificate);
- write: `save_plan(plan, FILE)` (the plan file, fsynced and renamed);
and, in a child process, `mavplan compile FILE -o PLAN -q` end to end (best of --repeat, at
least 3; 100 000 waypoints: once). "cost over
3 waypoints" is the end-to-end time less that of the 3-waypoint file of the same format;
"/ maths" divides it by the in-process compile of the same mission: the issue's measure
(at most 5×, goal 2×).
"""

from __future__ import annotations

import argparse
import math
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from mavplan.compiler import compile_mission
from mavplan.mission import load_mission
from mavplan.mission.geodesy import ned_to_geodetic
from mavplan.mission.model import GeodeticPoint, MissionItem
from mavplan.mission.qgc_plan import format_qgc_plan
from mavplan.mission.wpl import format_wpl
from mavplan.plan import save_plan

HOME = GeodeticPoint(47.397742, 8.545594, 488.0)
BOX_M = 750.0


def walk(n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) north, east, height above home: legs of 4-8 m, reflected inside the box."""
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(0.0, 0.05, n))
    length = rng.uniform(2.0, 3.0, n)
    north = np.cumsum(length * np.cos(heading))
    east = np.cumsum(length * np.sin(heading))
    fold = lambda v: BOX_M - np.abs(np.mod(v + BOX_M, 4 * BOX_M) - 2 * BOX_M)  # noqa: E731
    up = 20.0 + 10.0 * np.sin(np.arange(n) / 50.0)
    points = np.stack([fold(north), fold(east), up], axis=1)
    points[0] = (0.0, 0.0, 20.0)
    return points


def write_missions(folder: Path, n: int) -> dict[str, Path]:
    points = walk(n)
    lat, lon, _ = ned_to_geodetic(points[:, 0], points[:, 1], -points[:, 2], HOME)
    items = [MissionItem(seq=k + 1, frame=3, command=16, x=float(a), y=float(b), z=float(h))
             for k, (a, b, h) in enumerate(zip(np.atleast_1d(lat), np.atleast_1d(lon),
                                               points[:, 2]))]
    paths = {"wpl": folder / f"walk{n}.waypoints", "plan": folder / f"walk{n}.plan",
             "yaml": folder / f"walk{n}.yaml"}
    paths["wpl"].write_text(format_wpl(HOME, items))
    paths["plan"].write_text(format_qgc_plan(HOME, items))
    doc = {"name": f"walk{n}", "home": {"lat_deg": HOME.lat_deg, "lon_deg": HOME.lon_deg,
                                        "alt_m": HOME.alt_m},
           "frame": "local",
           "waypoints": [{"north_m": round(float(a), 3), "east_m": round(float(b), 3),
                          "alt_m": round(float(h), 3)} for a, b, h in points.tolist()]}
    paths["yaml"].write_text(yaml.safe_dump(doc, default_flow_style=None, width=200))
    return paths


def best_s(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    """The least CPU time of `repeat` calls of `fn`, s."""
    times = []
    for _ in range(repeat):
        start = time.process_time()
        fn()
        times.append(time.process_time() - start)
    return min(times)


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def cli_s(path: Path, out: Path, repeat: int = 3) -> tuple[float, float, float]:
    """(least CPU time, least wall-clock time, most CPU time) of `repeat` runs of
    `mavplan compile`, s: the spread of the CPU times is the scatter a difference of two
    end-to-end figures (the cost over 3 waypoints) cannot be read finer than."""
    command = [sys.executable, "-m", "mavplan", "compile", str(path), "-o", str(out), "-q"]
    cpu, wall = [], []
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), _children_cpu_s()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
        wall.append(time.perf_counter() - start)
        cpu.append(_children_cpu_s() - start_cpu)
    return min(cpu), min(wall), max(cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="3,1000,10000,100000")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        base: dict[str, float] = {}
        for n in sizes:
            paths = write_missions(folder, n)
            for kind, path in paths.items():
                repeat = max(1, args.repeat if n <= 10_000 else 1)
                mission = load_mission(path)
                read = best_s(lambda: load_mission(path), repeat)
                plan = compile_mission(mission)
                maths = best_s(lambda: compile_mission(mission), repeat)
                out = folder / f"{path.name}.mavplan.json"
                write = best_s(lambda: save_plan(plan, out), repeat)
                end_to_end, wall, worst = cli_s(path, folder / f"{path.name}.cli.json",
                                                max(3, args.repeat) if n <= 10_000 else 1)
                if kind not in base:
                    base[kind] = end_to_end
                over = end_to_end - base[kind]
                rows.append((n, kind, len(mission.waypoints), read, maths, write, end_to_end,
                             over, over / maths if n > sizes[0] else math.nan))
                print(f"{n:>7} {kind:<5} read {read * 1e3:8.1f} ms  maths {maths * 1e3:8.1f} ms"
                      f"  write {write * 1e3:8.1f} ms  cli {end_to_end * 1e3:8.1f} ms  "
                      f"over 3 wp {over * 1e3:8.1f} ms  (cli wall-clock {wall * 1e3:.0f} ms,"
                      f" its CPU runs {end_to_end * 1e3:.0f}-{worst * 1e3:.0f} ms)",
                      flush=True)
    print("\nCPU time, best of the runs:")
    print("\n| waypoints | file | read (ms) | maths: compile_mission (ms) | write plan (ms) "
          "| `mavplan compile` (ms) | cost over 3 waypoints (ms) | / maths |")
    print("|---:|---|---:|---:|---:|---:|---:|---:|")
    for n, kind, wps, read, maths, write, cli, over, ratio in rows:
        print(f"| {n:,} | {kind} | {read * 1e3:.1f} | {maths * 1e3:.1f} | {write * 1e3:.1f} "
              f"| {cli * 1e3:.0f} | {over * 1e3:.0f} | "
              f"{'' if math.isnan(ratio) else f'{ratio:.1f}×'} |")


if __name__ == "__main__":
    main()

"""Campaign throughput: N runs of the paper mission in 5 m/s wind with gusts, on 2 local
worker processes and then through a local Dask cluster of 2 workers, in the same run.

Prints, per backend, the wall time, the simulated seconds flown and the aggregate
real-time factor (simulated s / wall s), and the Dask overhead ratio (Dask wall / local
wall); checks that both backends gave the same figures for every seed.

    python bench/bench_campaign.py [--runs 200] [--workers 2] [--seed 1]
"""

from __future__ import annotations

import argparse
import os
import time

from mavplan.campaign import ConditionSpec, run_campaign
from mavplan.campaign.run import PHYSICS_RATE_HZ
from mavplan.compiler import compile_mission
from mavplan.demo import default_mission_path
from mavplan.mission import load_mission


def load() -> str:
    """The machine's load average (1, 5, 15 min): the figures are shared-machine figures."""
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def timed(label: str, **kwargs) -> tuple[list, float]:
    print(f"{label}: starting, {load()}")
    started = time.perf_counter()
    results = run_campaign(**kwargs)
    wall_s = time.perf_counter() - started
    simulated_s = sum(r.flight_s for r in results)
    completed = sum(r.outcome == "completed" for r in results)
    print(f"{label:<24} {len(results)} runs ({completed} completed) in {wall_s:7.1f} s wall, "
          f"{simulated_s:8.0f} s simulated: {simulated_s / wall_s:6.1f}x real time "
          f"({simulated_s / sum(r.wall_s for r in results):.1f}x per run)")
    return results, wall_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=200)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    from distributed import Client, LocalCluster

    plan = compile_mission(load_mission(default_mission_path()))
    spec = ConditionSpec(wind_ne_m_s=(5.0, 0.0), gusts_w20_m_s=3.0)
    common = dict(plan=plan, spec=spec, runs=args.runs, seed=args.seed)
    print(f"{plan.name}: {plan.duration_s:.1f} s plan, wind 5 m/s "
          f"(VN=5), gusts W20 3 m/s, {args.runs} runs, {args.workers} workers, "
          f"{PHYSICS_RATE_HZ:g} Hz physics, {os.cpu_count()} CPUs")
    local, local_wall_s = timed(f"local ({args.workers} processes)", workers=args.workers,
                                **common)
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, \
            Client(cluster, set_as_default=False) as client:
        client.wait_for_workers(args.workers, timeout=60)
        on_dask, dask_wall_s = timed(f"dask LocalCluster ({args.workers})", scheduler=client,
                                     **common)
    print(f"done, {load()}")
    same = [a.figures() for a in local] == [b.figures() for b in on_dask]
    print(f"dask / local wall: {dask_wall_s / local_wall_s:.2f}; same figures for every "
          f"seed: {same}")


if __name__ == "__main__":
    main()

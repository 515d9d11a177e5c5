"""Benchmark: exact pairwise separation of a 250-vehicle fleet against 10 Hz dense sampling.

250 seeded random walks of 100 waypoints each (legs of 20–80 m in random headings, starting
anywhere in a 3 km × 3 km square, altitude 10–60 m drifting by ~2 m per leg), built by
`build_trajectory` (exact limits, default speeds: ~15 min per flight), start delays 0–60 s,
all in one frame: 31 125 pairs. It times the 10 Hz sampler (`sampled_separations`) on every
pair, then for the horizontal-only rule (5 m) and for 5 m horizontal + 2 m vertical the exact
certification of every pair (`fleet.schedule.certify_pairs`: the tracks, every pair's closest
approach, and with the vertical rule the vertical separation of the pairs within 5 m), in the
same process, and compares: every conflict the sampler finds must be certified (asserted),
and it prints the conflicts the sampler misses and how much it overestimates the closest
approaches.

Run: python bench/bench_fleet.py [--vehicles 250] [--waypoints 100]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from mavplan.trajectory.build import build_trajectory
from mavplan.trajectory.quintic import local_to_tau
from mavplan.fleet.schedule import (FleetConflict, SeparationRule, certify_pairs,
                                    schedule_starts)
from mavplan.trajectory.separation import sampled_separations, stack_tracks

SEPARATION_M = 5.0
VERTICAL_M = 2.0
SAMPLE_HZ = 10.0


def random_walk(n: int, rng: np.random.Generator, square_m: float = 3000.0) -> np.ndarray:
    """`(n, 3)` NED waypoints."""
    start = rng.uniform(-square_m / 2, square_m / 2, 2)
    heading = rng.uniform(0, 2 * np.pi, n - 1)
    length = rng.uniform(20.0, 80.0, n - 1)
    ne = start + np.c_[np.r_[0.0, np.cumsum(length * np.cos(heading))],
                       np.r_[0.0, np.cumsum(length * np.sin(heading))]]
    alt = np.clip(rng.uniform(10.0, 60.0) + np.cumsum(rng.normal(0.0, 2.0, n)), 10.0, 60.0)
    return np.c_[ne, -alt]


def timed(fn):
    c0, w0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c0, time.perf_counter() - w0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=250)
    parser.add_argument("--waypoints", type=int, default=100)
    parser.add_argument("--square-m", type=float, default=3000.0,
                        help="side of the square the walks start in (smaller: denser traffic)")
    args = parser.parse_args()
    rng = np.random.default_rng(2024)
    taus, breaks = [], []
    (_, build_cpu, build_wall) = timed(lambda: [
        (taus.append(local_to_tau(t.coefficients, t.durations_s)), breaks.append(t.breakpoints_s))
        for t, _ in (build_trajectory(random_walk(args.waypoints, rng, args.square_m))
                     for _ in range(args.vehicles))])
    starts = rng.uniform(0.0, 60.0, args.vehicles)
    residual = np.zeros(args.vehicles)  # one home frame: no frame residual
    pairs = np.c_[np.triu_indices(args.vehicles, 1)]
    segments = sum(b.size - 1 for b in breaks)
    print(f"{args.vehicles} vehicles × {args.waypoints} waypoints: {segments} segments, "
          f"{pairs.shape[0]} pairs, flights {min(b[-1] for b in breaks):.0f}–"
          f"{max(b[-1] for b in breaks):.0f} s; built in {build_wall:.1f} s; "
          f"load average {os.getloadavg()[0]:.2f}, {os.cpu_count()} cores")
    tracks = stack_tracks(taus, breaks, starts)
    dense, s_cpu, s_wall = timed(lambda: sampled_separations(tracks, pairs, SAMPLE_HZ,
                                                             SEPARATION_M))
    for vertical in (None, VERTICAL_M):
        rule = SeparationRule(SEPARATION_M, vertical)
        name = (f"{SEPARATION_M:g} m horizontal" + (f" + {vertical:g} m vertical" if vertical
                                                    else " only"))
        exact, cpu, wall = timed(lambda: certify_pairs(taus, breaks, starts, residual, rule))
        sampled = (dense.horizontal_m < SEPARATION_M if vertical is None
                   else dense.vertical_within_m < vertical)
        assert not np.any(sampled & ~exact.conflict), "sampling found a conflict not certified"
        assert np.all(exact.horizontal_m <= dense.horizontal_m)
        missed = np.flatnonzero(exact.conflict & ~sampled)
        near = exact.horizontal_m < 4 * SEPARATION_M
        over = dense.horizontal_m[near] - exact.horizontal_m[near]
        print(f"\nrule {name}:")
        print(f"  exact certification, all pairs: {wall:.2f} s wall ({cpu:.2f} s CPU); "
              f"closest approach {exact.horizontal_m.min():.3f} m; "
              f"{int((exact.horizontal_m < SEPARATION_M).sum())} pairs within "
              f"{SEPARATION_M:g} m horizontally")
        print(f"  {SAMPLE_HZ:g} Hz sampling, same pairs:    {s_wall:.2f} s wall ({s_cpu:.2f} s "
              f"CPU), {s_wall / wall:.1f}× the certification")
        print(f"  conflicts: certified {int(exact.conflict.sum())}, sampled {int(sampled.sum())} "
              f"(every one certified), missed by sampling {missed.size}")
        for p in missed[np.argsort(exact.conflict_horizontal_m[missed])][:5]:
            print(f"    pair {pairs[p].tolist()}: {exact.conflict_horizontal_m[p]:.6f} m apart "
                  f"({exact.conflict_vertical_m[p]:.3f} m vertically) at "
                  f"{exact.conflict_time_s[p]:.2f} s; sampled closest approach "
                  f"{dense.horizontal_m[p]:.6f} m")
        print(f"  pairs within {4 * SEPARATION_M:g} m: {over.size}; sampling overestimates "
              f"their closest approach by median {np.median(over):.4f} m, max {over.max():.3f} m")
        if vertical is not None and exact.conflict.any():
            c0, w0 = time.process_time(), time.perf_counter()
            try:
                scheduled = schedule_starts(taus, breaks, starts, residual, rule, delay=True,
                                            max_delay_s=600.0)
            except FleetConflict as conflict:
                print(f"  schedule refused after {time.perf_counter() - w0:.2f} s wall "
                      f"({time.process_time() - c0:.2f} s CPU): {conflict}, no delay up to "
                      "600 s resolves it")
                continue
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            again = certify_pairs(taus, breaks, scheduled, residual, rule)
            added = scheduled - starts
            print(f"  schedule: {int((added > 0).sum())} vehicles delayed (largest "
                  f"{added.max():.2f} s) in {wall:.2f} s wall ({cpu:.2f} s CPU); "
                  f"conflicts left {int(again.conflict.sum())}")

if __name__ == "__main__":
    main()

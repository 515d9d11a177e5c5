"""Benchmark: certified fence clearances and corridor deviations beside the trajectory build.

A seeded 10 000-waypoint random walk (`build_trajectory`, exact limits), 100 fences (48
exclusion circles and 50 exclusion polygons of 4–12 vertices, convex and concave, placed where
the route keeps ≥ 2 m clear, plus an inclusion circle and an inclusion rectangle around the
whole flight), a 120 m ceiling and a corridor on every leg. Case "crossing" drops the 2 m rule,
so many fences are entered (the forbidden-side bounds run too).

Prints medians of repeated runs (process CPU ms, wall in brackets) of each certification
function and of build_trajectory in the same process, their ratio and the load average;
asserts nothing. Run: python bench/bench_clearance.py
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np

from mavplan.trajectory.build import build_trajectory
from mavplan.trajectory.clearance import (ceiling_clearance, circle_clearances,
                                          corridor_deviations, polygon_clearances)
from mavplan.trajectory.quintic import local_to_tau

from bench_compile import random_waypoints  # noqa: E402  (the same seeded missions)

WAYPOINTS = 10_000
REPEATS = 7


def fences(route_ne: np.ndarray, keep_clear: bool, seed: int = 1):
    """Circles (centres, radii, inclusion) and polygons (vertex arrays, inclusion)."""
    rng = np.random.default_rng(seed)
    lo, hi = route_ne.min(axis=0), route_ne.max(axis=0)

    def clear(centre: np.ndarray, reach: float) -> bool:
        return not keep_clear or np.hypot(*(route_ne - centre).T).min() > reach + 2.0

    circles: list[tuple[np.ndarray, float]] = []
    while len(circles) < 48:
        centre, radius = rng.uniform(lo, hi), rng.uniform(5.0, 40.0)
        if clear(centre, radius):
            circles.append((centre, radius))
    polygons: list[np.ndarray] = []
    while len(polygons) < 50:
        centre, count = rng.uniform(lo, hi), int(rng.integers(4, 13))
        angle = np.sort(rng.uniform(0, 2 * np.pi, count))
        radius = rng.uniform(5.0, 40.0, count)
        if clear(centre, radius.max()):
            polygons.append(centre + np.c_[radius * np.cos(angle), radius * np.sin(angle)])
    circles.append(((lo + hi) / 2, float(np.hypot(*(hi - lo)) / 2 + 50.0)))
    polygons.append(np.array([[lo[0] - 60, lo[1] - 60], [hi[0] + 60, lo[1] - 60],
                              [hi[0] + 60, hi[1] + 60], [lo[0] - 60, hi[1] + 60]]))
    centres = np.array([c for c, _ in circles])
    radii = np.array([r for _, r in circles])
    return (centres, radii, np.arange(49) == 48), (polygons, np.arange(51) == 50)


def median_ms(fn, repeats: int = REPEATS) -> tuple[float, float]:
    """(median CPU ms, median wall ms) of `repeats` calls after one warm-up."""
    fn()
    cpu, wall = [], []
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return 1e3 * statistics.median(cpu), 1e3 * statistics.median(wall)


def main() -> None:
    waypoints = random_waypoints(WAYPOINTS)
    trajectory, report = build_trajectory(waypoints)
    build_cpu, build_wall = median_ms(lambda: build_trajectory(waypoints), 3)
    tau_c = local_to_tau(trajectory.coefficients, trajectory.durations_s)
    b = trajectory.breakpoints_s
    route = trajectory.evaluate(np.linspace(0.0, b[-1], 400_000))[:, :2]
    leg = np.full(trajectory.segment_count, -1)
    leg[report.motion_segment_index] = np.arange(WAYPOINTS - 1)
    print(f"{trajectory.segment_count} segments; build_trajectory {build_cpu:.1f} ms CPU "
          f"({build_wall:.1f} wall); load average {os.getloadavg()[0]:.2f}")
    for case in ("clear", "crossing"):
        (centres, radii, c_in), (polygons, p_in) = fences(route, keep_clear=case == "clear")
        parts = {
            "circles (49)": lambda: circle_clearances(tau_c, b, centres, radii, c_in),
            "polygons (51)": lambda: polygon_clearances(tau_c, b, polygons, p_in),
            "ceiling": lambda: ceiling_clearance(tau_c, b, 120.0),
            "corridors (9 999 legs)": lambda: corridor_deviations(tau_c, b, leg, waypoints[:-1],
                                                                  waypoints[1:]),
        }
        times = {name: median_ms(fn) for name, fn in parts.items()}
        total_cpu = sum(cpu for cpu, _ in times.values())
        total_wall = sum(wall for _, wall in times.values())
        smallest = min(circle_clearances(tau_c, b, centres, radii, c_in).clearance_m.min(),
                       polygon_clearances(tau_c, b, polygons, p_in).clearance_m.min())
        print(f"\ncase {case}: smallest fence clearance {smallest:.3f} m")
        for name, (cpu, wall) in times.items():
            print(f"  {name:24s} {cpu:6.1f} ms CPU ({wall:.1f} wall)")
        print(f"  {'total':24s} {total_cpu:6.1f} ms CPU ({total_wall:.1f} wall), "
              f"{total_cpu / build_cpu:.2f}× build_trajectory")


if __name__ == "__main__":
    main()

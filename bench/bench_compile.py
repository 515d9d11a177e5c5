"""Benchmark: mission compilation with exact limit checks, beside baselines run in the same process.

Part 1, scaling, on 10 … 100 000 seeded random waypoints:
  * headline: `compile_mission` — Mission → Plan with every limit verified exactly (junction
    solve, time stretching, exact polynomial extrema, yaw schedule, metrics), the work behind
    `mavplan compile`;
  * `build_trajectory` alone (the trajectory and its exact limit check);
  * scipy `make_interp_spline(k=5)` through the same points at mavplan's waypoint times
    (clamped end derivatives: the min-jerk curve, no limit checks);
  * ruckig segment by segment (current → target position/velocity/acceleration per segment,
    targets = mavplan's junction states; never `intermediate_positions`).
Part 2, example missions (missions/): duration and energy ∫‖a‖²dt of mavplan's plan against the
ruckig chain run at the same segment durations (`minimum_duration`) through the same junction
states, and against make_interp_spline(k=5) at the same waypoint times.

Prints medians of repeated runs (wall clock and process CPU), ratios from CPU time, then the
scaling table again as Markdown for the README with the load average; asserts nothing.
Run: python bench/bench_compile.py
"""

from __future__ import annotations

import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.interpolate import make_interp_spline

from mavplan.mission.model import Limits
from mavplan.trajectory import DEFAULT_JERK_WEIGHT_S2, bisector_velocities, build_trajectory
from mavplan.trajectory.junctions import solve_quintics
from mavplan.trajectory.extrema import limit_vector, segment_maxima
from mavplan.trajectory.quintic import acceleration_energy, energies

try:
    from ruckig import InputParameter, Result, Ruckig, Trajectory
except ImportError:  # the bench extra is not installed
    Ruckig = None

LIMITS = Limits()
RUCKIG_JERK_M_S3 = 20.0  # ruckig needs a jerk limit; the Limits model has none
REPO = Path(__file__).resolve().parents[1]


def random_waypoints(n: int, seed: int = 0) -> np.ndarray:
    """`(n, 3)` NED random walk: legs of 10–80 m in random headings, altitude 5–60 m."""
    rng = np.random.default_rng(seed)
    heading = rng.uniform(0, 2 * np.pi, n - 1)
    length = rng.uniform(10.0, 80.0, n - 1)
    north = np.r_[0.0, np.cumsum(length * np.cos(heading))]
    east = np.r_[0.0, np.cumsum(length * np.sin(heading))]
    down = -np.clip(20.0 + np.cumsum(rng.normal(0, 3.0, n)), 5.0, 60.0)
    return np.c_[north, east, down]


def median_ms(fn, repeats: int) -> tuple[float, float]:
    """(wall-clock, process CPU) medians in ms. The CPU time is the steadier figure on a
    machine shared with other jobs; both baselines are measured the same way."""
    wall, cpu = [], []
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        cpu.append(time.process_time() - c0)
        wall.append(time.perf_counter() - w0)
    return 1e3 * statistics.median(wall), 1e3 * statistics.median(cpu)


def ruckig_chain(states: tuple[np.ndarray, np.ndarray, np.ndarray], limits: Limits,
                 durations_s: np.ndarray | None = None) -> list:
    """One ruckig trajectory per segment from state k to state k+1 (optionally at least T_k)."""
    p, v, a = states
    otg, inp = Ruckig(3), InputParameter(3)
    ah = limits.effective_horizontal_acceleration_m_s2
    inp.max_velocity = [limits.horizontal_speed_m_s] * 2 + [limits.vertical_speed_m_s]
    inp.max_acceleration = [ah, ah, limits.vertical_acceleration_m_s2]
    inp.max_jerk = [RUCKIG_JERK_M_S3] * 3
    out = []
    for k in range(p.shape[0] - 1):
        inp.current_position, inp.current_velocity = p[k].tolist(), v[k].tolist()
        inp.current_acceleration = a[k].tolist()
        inp.target_position, inp.target_velocity = p[k + 1].tolist(), v[k + 1].tolist()
        inp.target_acceleration = a[k + 1].tolist()
        if durations_s is not None:
            inp.minimum_duration = float(durations_s[k])
        traj = Trajectory(3)
        result = otg.calculate(inp, traj)
        if result not in (Result.Working, Result.Finished):
            raise RuntimeError(f"ruckig segment {k}: {result}")
        out.append(traj)
    return out


def ruckig_energy(trajectories: list, samples: int = 2001) -> float:
    """∫‖a‖²dt of a ruckig chain by Simpson's rule on each segment (a is piecewise linear)."""
    total = 0.0
    for traj in trajectories:
        t = np.linspace(0.0, traj.duration, samples)
        acc = np.array([traj.at_time(float(s))[2] for s in t])
        sq = np.sum(acc**2, axis=1)
        h = t[1] - t[0]
        total += h / 3 * (sq[0] + sq[-1] + 4 * sq[1:-1:2].sum() + 2 * sq[2:-1:2].sum())
    return total


def spline_through(points: np.ndarray, times_s: np.ndarray):
    rest = [(1, np.zeros(3)), (2, np.zeros(3))]
    return make_interp_spline(times_s, points, k=5, bc_type=(rest, rest))


def junction_states(points: np.ndarray, report) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return points, report.junction_velocity_ned_m_s, report.junction_acceleration_ned_m_s2


def random_mission(points: np.ndarray):
    """A Mission flying `points` (local NED) with the bench limits and default weights."""
    from mavplan.mission.model import GeodeticPoint, Mission, PositionNed, Waypoint

    return Mission(home=GeodeticPoint(47.397742, 8.545594, 488.0), limits=LIMITS,
                   waypoints=tuple(Waypoint(PositionNed(*row)) for row in points.tolist()),
                   name=f"random {len(points)}")


def part_scaling() -> list[dict]:
    """Print the scaling table; return its rows for the Markdown summary."""
    from mavplan.compiler import compile_mission

    print("Part 1: compile with exact limit checks, ms per run (median; wall clock / process CPU)")
    print(f"{'N':>7} {'compile_mission':>15} {'build_traj':>15} {'rounds':>6} {'spline k=5':>13}"
          f" {'ruckig chain':>15} {'cmp/ruckig':>10} {'cmp/spline':>10} {'growth/decade':>13}")
    rows, previous = [], None
    for n in (10, 100, 1_000, 10_000, 100_000):
        points = random_waypoints(n, seed=n)
        mission = random_mission(points)
        repeats = 9 if n <= 1_000 else (7 if n <= 10_000 else 3)
        # Synthetic missions of 100 000 waypoints fly longer than a plan file holds (a day).
        plan = compile_mission(mission, max_duration_s=math.inf)  # warm-up
        traj, report = build_trajectory(points, limits=LIMITS)
        full = median_ms(lambda: compile_mission(mission, max_duration_s=math.inf), repeats)
        build = median_ms(lambda: build_trajectory(points, limits=LIMITS), repeats)
        times = report.waypoint_times_s
        spl = median_ms(lambda: spline_through(points, times), repeats)
        ruck = None
        if Ruckig is not None:
            states = junction_states(points, report)
            ruck = median_ms(lambda: ruckig_chain(states, LIMITS), 1 if n >= 100_000 else 3)
        ruck_text = f"{'n/a':>15}" if ruck is None else f"{ruck[0]:7.1f}/{ruck[1]:7.1f}"
        ratio_r = f"{'n/a':>10}" if ruck is None else f"{full[1] / ruck[1]:10.2f}"
        growth = None if previous is None else full[1] / previous
        print(f"{n:7d} {full[0]:7.1f}/{full[1]:7.1f} {build[0]:7.1f}/{build[1]:7.1f} "
              f"{report.rounds:6d} {spl[0]:6.1f}/{spl[1]:6.1f} {ruck_text} {ratio_r} "
              f"{full[1] / spl[1]:10.2f} {'' if growth is None else f'{growth:13.1f}'}")
        previous = full[1]
        margins = plan.metrics.margins(plan.limits)
        worst = max(peak / limit for peak, limit, _ in margins.values())
        if worst > 1.0 + 1e-9:
            print(f"        LIMIT VIOLATED: peak/limit {worst:.6f}")
        rows.append(dict(n=n, compile=full, build=build, rounds=report.rounds, spline=spl,
                         ruckig=ruck, growth=growth, worst=worst))
    print("  ratios and growth from CPU time; spline: no limit checks; ruckig: per-axis box "
          "limits, one call per segment")
    print()
    return rows


def markdown_table(rows: list[dict]) -> str:
    """The scaling table as Markdown (CPU ms, wall clock in brackets) with the load average."""
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    lines = [f"CPU ms per run, median (wall clock ms in brackets); {os.cpu_count()} cores, "
             f"load average {load} at the end of the run; `python bench/bench_compile.py`",
             "",
             "| waypoints | compile (Mission → Plan, limits verified) | build_trajectory | "
             "make_interp_spline k=5 | ruckig chain | compile / ruckig | growth per decade | "
             "peak / limit |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        cell = lambda m: "n/a" if m is None else f"{m[1]:.1f} ({m[0]:.1f})"
        ratio = "n/a" if r["ruckig"] is None else f"{r['compile'][1] / r['ruckig'][1]:.2f}"
        growth = "" if r["growth"] is None else f"{r['growth']:.1f}×"
        lines.append(f"| {r['n']:,} | {cell(r['compile'])} | {cell(r['build'])} | "
                     f"{cell(r['spline'])} | {cell(r['ruckig'])} | {ratio} | {growth} | "
                     f"{r['worst']:.6f} |")
    return "\n".join(lines)


def _missions() -> list[tuple[str, object, object]]:
    """(name, mission, plan-or-None) for each example mission that loads."""
    found = []
    try:
        from mavplan.mission import load_mission
    except ImportError:
        return found
    try:
        from mavplan.compiler import compile_mission
    except ImportError:
        compile_mission = None
    for path in sorted((REPO / "missions").glob("*")):
        if path.suffix not in (".yaml", ".yml", ".plan", ".waypoints", ".txt"):
            continue
        try:
            mission = load_mission(path)
        except Exception as error:  # a bench reports, it does not stop
            print(f"  {path.name}: skipped ({error})")
            continue
        plan = None
        if compile_mission is not None:
            try:
                plan = compile_mission(mission)
            except Exception as error:
                print(f"  {path.name}: compile_mission failed ({type(error).__name__}: {error}); "
                      "building the trajectory from its waypoints instead")
        found.append((path.name, mission, plan))
    return found


def _mission_trajectory(mission):
    """The trajectory build_trajectory makes from a mission's waypoints, speeds and holds."""
    points = np.array([w.position.as_tuple() for w in mission.waypoints])
    speeds = np.array([np.nan if w.speed_m_s is None else w.speed_m_s for w in mission.waypoints])
    holds = np.array([w.hold_s for w in mission.waypoints])
    fixed = bisector_velocities(points, speeds)
    return build_trajectory(points, fixed, holds, mission.limits, c3=mission.weights.c3)


def part_missions() -> None:
    print("Part 2: example missions, equal segment durations (energy ∫‖a‖²dt in m²/s³)")
    print(f"{'mission':<28} {'duration s':>10} {'mavplan':>10} {'ruckig':>10} {'mav free':>10}"
          f" {'spline k=5':>10} {'spline ok':>9}")
    missions = _missions()
    if not missions:
        print("  no example missions found")
    for name, mission, plan in missions:
        limits = mission.limits
        traj = plan.trajectory if plan is not None else _mission_trajectory(mission)[0]
        coefficients, durations = traj.coefficients, traj.durations_s
        energy = float(acceleration_energy(coefficients, durations).sum())
        moving = np.any(coefficients[:5] != 0, axis=(0, 2))  # holds are stationary segments
        starts = traj.breakpoints_s[:-1][moving]
        ends = traj.breakpoints_s[1:][moving]
        p0, v0, a0 = (traj.evaluate(starts, d) for d in range(3))
        p = np.r_[p0, traj.evaluate(ends[-1:])]
        v = np.r_[v0, np.zeros((1, 3))]
        a = np.r_[a0, np.zeros((1, 3))]
        ruck_text = "n/a"
        if Ruckig is not None:
            chain = ruckig_chain((p, v, a), limits, durations[moving])
            longer = sum(c.duration for c in chain) - durations[moving].sum()
            ruck_text = f"{ruckig_energy(chain):10.3f}" + (f" (+{longer:.2f} s)" if longer > 1e-6 else "")
        # Min-jerk spline at the same waypoint times, one clamped spline per run between
        # rests (the plan rests at holds too).
        spline_energy, spline_peaks, free_energy = 0.0, np.zeros(5), 0.0
        for run in _runs(moving):
            knots = np.r_[traj.breakpoints_s[run], traj.breakpoints_s[run[-1] + 1]]
            points = np.r_[traj.evaluate(knots[:-1]), traj.evaluate(knots[-1:])]
            c, t = _spline_pieces(spline_through(points, knots - knots[0]))
            spline_energy += float(energies(c, t)[0].sum())
            free = solve_quintics(points, np.diff(knots), None, None, mission.weights.c3,
                                  DEFAULT_JERK_WEIGHT_S2)
            free_energy += float(energies(free, np.diff(knots))[0].sum())
            spline_peaks = np.maximum(spline_peaks,
                                      segment_maxima(c, t, prefilter=False).value.max(axis=1))
        spline_text = f"{spline_energy:10.3f}"
        free_text = f"{free_energy:10.3f}"
        ok_text = "yes" if np.all(spline_peaks <= limit_vector(limits)) else "no"
        print(f"{name:<28} {traj.duration_s:10.2f} {energy:10.3f} {ruck_text:>10} "
              f"{free_text:>10} {spline_text:>10} {ok_text:>9}")
    print("  ruckig: same junction states, minimum_duration = mavplan's segment durations, "
          f"jerk limit {RUCKIG_JERK_M_S3:g} m/s³;")
    print("  spline: make_interp_spline(k=5) at the same waypoint times, clamped at rest at the "
          "ends and holds, no fixed speeds; 'spline ok' = within every limit;")
    print("  mav free: mavplan's junction solve with the spline's constraints (rest at ends and "
          "holds only), same times.")


def _runs(moving: np.ndarray) -> list[np.ndarray]:
    """Index arrays of consecutive moving segments (runs between stationary holds)."""
    idx = np.flatnonzero(moving)
    return [r for r in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if r.size]


def _spline_pieces(spline) -> tuple[np.ndarray, np.ndarray]:
    """(coefficients (6, K, 3), durations (K,)) of a vector make_interp_spline(k=5) curve."""
    from scipy.interpolate import BSpline, PPoly

    axes = [PPoly.from_spline(BSpline(spline.t, spline.c[:, ax], spline.k)) for ax in range(3)]
    x = axes[0].x
    keep = np.diff(x) > 0
    return np.stack([pp.c[:, keep] for pp in axes], axis=-1), np.diff(x)[keep]


def main() -> int:
    print(f"python {sys.version.split()[0]}, numpy {np.__version__}; limits {LIMITS}")
    print()
    rows = part_scaling()
    part_missions()
    print()
    print(markdown_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())

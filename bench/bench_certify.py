"""Benchmark and campaign: the airspace certificate (fences, corridors), exact and repaired.

Part 1, cost. A 10 000-waypoint seeded random mission with 100 fences (exclusion circles and
polygons off the straight legs, one inclusion polygon around everything, a ceiling) and a
corridor on every leg, compiled by `compile_mission` (build, exact limits, exact certificate,
repair rounds if any), beside the same compile without certification (the same build, plan
assembly and plan check, no airspace work), same inputs, one process, 2 untimed warm-ups
each, then --repeats rounds interleaved (order reversed every other round, a garbage
collection before each call). Prints median wall and CPU, best CPU, the ratios (of medians,
of bests, per round) and the certification steps timed alone (see `part_cost`).

Part 2, campaign. Every shared real mission with fences, plus N seeded random missions with
random exclusion fences and corridors, plus M with an inclusion circle or polygon around home
and the waypoints as well (some tight enough to force repairs or a refusal): each is compiled, and every written plan is checked by dense
sampling (4 000 samples per segment) with an independent numpy distance computation. Counts:
certified as compiled, certified after repair, refused (with the reason), uncertified plans
written (must be 0), intrusions found by sampling (must be 0).

Run: python bench/bench_certify.py [--missions N] (1000) [--inclusion-missions M] (1000)
     [--repeats R] (15) [--skip-cost] [--skip-campaign]
"""

from __future__ import annotations

import argparse
import gc
import os
import re
import statistics
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.spatial import ConvexHull

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "plan"))

from mavplan.certify import check_straight_legs, measure_trajectory  # noqa: E402
from mavplan.compiler import _build, _plan, compile_mission  # noqa: E402
from mavplan.errors import InfeasibleError, InputError  # noqa: E402
from mavplan.mission.airspace import Airspace, FenceCircle, FencePolygon  # noqa: E402
from mavplan.mission.loader import load_mission  # noqa: E402
from mavplan.mission.model import GeodeticPoint, Limits, Mission, PositionNed, Waypoint  # noqa: E402
from mavplan.plan import MAX_PLAN_DURATION_S  # noqa: E402
from mavplan.plan_check import check_trajectory  # noqa: E402
from mavplan.repair import _Legs, _segment_leg, fit_to_airspace  # noqa: E402
from mavplan.trajectory.quintic import local_to_tau  # noqa: E402
from test_compile_airspace import sampled_clearances, sampled_corridor  # noqa: E402

HOME = GeodeticPoint(47.397742, 8.545594, 488.0)
SHARED = REPO.parent / "shared" / "testdata" / "missions"


def random_walk(n: int, rng: np.random.Generator) -> np.ndarray:
    """`(n, 3)` NED: legs of 10–80 m in random headings, altitude 10–60 m."""
    heading = rng.uniform(0, 2 * np.pi, n - 1)
    length = rng.uniform(10.0, 80.0, n - 1)
    north = np.r_[0.0, np.cumsum(length * np.cos(heading))]
    east = np.r_[0.0, np.cumsum(length * np.sin(heading))]
    alt = np.clip(20.0 + np.cumsum(rng.normal(0, 3.0, n)), 10.0, 60.0)
    alt[0] = 10.0
    return np.c_[north, east, -alt]


def mission_from(points: np.ndarray, airspace: Airspace, corridor_m: float,
                 corridor_vertical_m: float) -> Mission:
    wps = tuple(Waypoint(PositionNed(*map(float, p)), source_seq=i) for i, p in enumerate(points))
    return Mission(home=HOME, waypoints=wps, limits=Limits(), airspace=airspace,
                   corridor_m=corridor_m, corridor_vertical_m=corridor_vertical_m)


def _legs_distance(points_ne: np.ndarray, centre: np.ndarray) -> float:
    """Smallest horizontal distance from `centre` to the straight legs through points_ne."""
    a, b = points_ne[:-1], points_ne[1:]
    ab = b - a
    lam = np.clip(np.einsum("ij,ij->i", centre - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab),
                                                                      1e-12), 0, 1)
    return float(np.linalg.norm(a + lam[:, None] * ab - centre, axis=1).min())


def random_fences(points: np.ndarray, count: int, rng: np.random.Generator,
                  clear_m: float = 3.0) -> tuple[tuple[FenceCircle, ...], tuple[FencePolygon, ...]]:
    """About half circles, half squares, all exclusion, each at least `clear_m` + its size
    from every straight leg and from home (so the mission is certifiable by stopping)."""
    ne = points[:, :2]
    lo, hi = ne.min(axis=0) - 50, ne.max(axis=0) + 50
    circles, polygons = [], []
    tries = 0
    while len(circles) + len(polygons) < count and tries < 200 * count:
        tries += 1
        centre = rng.uniform(lo, hi)
        size = float(rng.uniform(3.0, 20.0))
        room = _legs_distance(ne, centre)
        if room < size * 1.5 + clear_m or np.hypot(*centre) < size * 1.5 + clear_m:
            continue
        index = len(circles) + len(polygons)
        if rng.random() < 0.5:
            circles.append(FenceCircle((float(centre[0]), float(centre[1])), size, False,
                                       f"c{index}"))
        else:
            angle = rng.uniform(0, np.pi / 2)
            corners = [centre + size * np.array([np.cos(angle + k * np.pi / 2),
                                                 np.sin(angle + k * np.pi / 2)]) for k in range(4)]
            polygons.append(FencePolygon(tuple((float(c[0]), float(c[1])) for c in corners),
                                         False, f"p{index}"))
    return tuple(circles), tuple(polygons)


def random_inclusion(points: np.ndarray, rng: np.random.Generator,
                     slack_m: float) -> FenceCircle | FencePolygon:
    """An inclusion fence around home and every waypoint of `points` `(N, 3)` (home is the
    first), its boundary about `slack_m` beyond the outermost of them (negative: some lie
    outside, so the mission must be refused). Half circles (centred on the points' bounding
    box, radius the farthest point plus the slack), half convex polygons (the points' convex
    hull grown by the slack along each edge's outward normal, which keeps it convex)."""
    ne = points[:, :2]
    if rng.random() < 0.5:
        centre = (ne.min(axis=0) + ne.max(axis=0)) / 2
        radius = float(np.linalg.norm(ne - centre, axis=1).max()) + slack_m
        return FenceCircle((float(centre[0]), float(centre[1])), max(radius, 0.5), True,
                           "inclusion-circle")
    hull = ConvexHull(ne)
    corners = ne[hull.vertices]                        # counter-clockwise (north, east)
    edge = np.roll(corners, -1, axis=0) - corners
    normal = np.c_[edge[:, 1], -edge[:, 0]] / np.linalg.norm(edge, axis=1)[:, None]
    if np.mean(np.einsum("ij,ij->i", normal, corners - corners.mean(axis=0))) < 0:
        normal = -normal                                # outward
    # Vertex k is where the offset lines of edges k-1 and k meet.
    prev = np.roll(normal, 1, axis=0)
    bisector = normal + prev
    grown = corners + slack_m * bisector / np.maximum(np.einsum("ij,ij->i", bisector, normal),
                                                      1e-9)[:, None]
    return FencePolygon(tuple((float(a), float(b)) for a, b in grown), True, "inclusion-polygon")


def _timed(fn) -> tuple[float, float]:
    """(wall-clock, process CPU) of one call of `fn`, ms, after a full garbage collection, so
    garbage one variant left is not collected (and charged) during the other's run."""
    gc.collect()
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return 1e3 * (time.perf_counter() - w0), 1e3 * (time.process_time() - c0)


def interleaved_ms(variants: dict[str, Callable[[], object]], repeats: int,
                   warmup: int = 2) -> dict[str, np.ndarray]:
    """{name: `(repeats, 2)` wall-clock and CPU ms}: every variant run `warmup` times untimed,
    then the variants timed in turn, `repeats` rounds, the order reversed every other round, so
    that load from other processes and the machine's state fall on all of them alike."""
    names = list(variants)
    for _ in range(warmup):
        for name in names:
            variants[name]()
    out: dict[str, list[tuple[float, float]]] = {name: [] for name in names}
    for round_index in range(repeats):
        for name in names if round_index % 2 == 0 else names[::-1]:
            out[name].append(_timed(variants[name]))
    return {name: np.array(times) for name, times in out.items()}


def part_cost(n: int = 10_000, fences: int = 100, repeats: int = 15, clear_m: float = 30.0,
              corridor_m: float = 40.0) -> None:
    """One cost case: fences `clear_m` off the legs and corridors of `corridor_m`.

    Timed, on the same mission and waypoints, in one process, interleaved:
    - without certification: what `compile_mission` does minus `fit_to_airspace`'s airspace
      work, i.e. `_build` (trajectory and exact limits), `_plan` (plan assembly, metrics, yaw)
      and `check_trajectory` (the plan's own check, as `compile_mission` makes it);
    - with certification: `compile_mission` itself (the same, plus the straight-leg check,
      the exact fence and corridor measurement, the certificate and any repair rounds, each
      round a whole rebuild).
    And, alone, the certification steps on the compiled plan's final waypoints.
    """
    rng = np.random.default_rng(7)
    points = random_walk(n, rng)
    circles, polygons = random_fences(points, fences - 1, rng, clear_m=clear_m)
    ne = points[:, :2]
    lo, hi = ne.min(axis=0) - 100, ne.max(axis=0) + 100
    box = FencePolygon(((lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])), True, "box")
    airspace = Airspace(circles, polygons + (box,), max_alt_m=80.0, margin_m=1.0)
    certified = mission_from(points, airspace, corridor_m=corridor_m, corridor_vertical_m=10.0)
    bare = mission_from(points, Airspace(), corridor_m=corridor_m, corridor_vertical_m=10.0)
    legs = np.arange(n - 1)

    def uncertified() -> None:
        trajectory, report, peaks, table = _build(bare, bare.waypoints, legs)
        plan = _plan(bare, trajectory, report.waypoint_times_s, table, peaks, report.energy_m2_s3)
        if plan.duration_s <= MAX_PLAN_DURATION_S:
            check_trajectory(plan)

    def certify() -> None:
        compile_mission(certified, max_duration_s=float("inf"))

    plan = compile_mission(certified, max_duration_s=float("inf"))
    cert = plan.certificate
    # The certification steps alone, on the final (repaired) waypoints' trajectory.
    work = _Legs(certified)
    final: dict[str, object] = {"builds": 0}

    def build(waypoints, leg_of_motion):  # type: ignore[no-untyped-def]
        trajectory, report, _, _ = _build(certified, waypoints, leg_of_motion)
        final.update(trajectory=trajectory, report=report, leg_of_motion=leg_of_motion,
                     builds=final["builds"] + 1)
        return trajectory, report

    fit_to_airspace(certified, build)
    trajectory = final["trajectory"]
    tau = local_to_tau(trajectory.coefficients, trajectory.durations_s)
    seg_leg = _segment_leg(final["report"], final["leg_of_motion"], trajectory.segment_count)

    def straight() -> None:
        check_straight_legs(work.positions, work.names, airspace, None)

    def measure() -> None:
        measure_trajectory(tau, trajectory.breakpoints_s, seg_leg, work.positions[:-1],
                           work.positions[1:], work.allowed_h, work.allowed_v, airspace)

    times = interleaved_ms({"base": uncertified, "cert": certify, "legs": lambda: _Legs(certified),
                            "straight": straight, "measure": measure}, repeats)
    base, full = times["base"], times["cert"]
    med = {name: np.median(t, axis=0) for name, t in times.items()}
    best = {name: t.min(axis=0) for name, t in times.items()}
    pair = full[:, 1] / base[:, 1]
    builds = final["builds"]
    print(f"Part 1: {n} waypoints, {len(airspace.circles)} circles + {len(airspace.polygons)} "
          f"polygons + ceiling ({clear_m:g} m off the legs), {corridor_m:g} m corridors on "
          f"{cert.legs_checked} legs: {len(cert.repairs)} repairs; {repeats} interleaved "
          f"rounds after 2 warm-ups, load average {os.getloadavg()[0]:.2f}")
    print(f"  {'':34}{'median wall':>12}{'median CPU':>12}{'best CPU':>10}   (ms)")
    for label, name in (("compile without certification", "base"),
                        ("compile with certification", "cert")):
        print(f"  {label:<34}{med[name][0]:12.1f}{med[name][1]:12.1f}{best[name][1]:10.1f}")
    print(f"  ratio (CPU): medians {med['cert'][1] / med['base'][1]:.2f}x, best "
          f"{best['cert'][1] / best['base'][1]:.2f}x, per round {np.median(pair):.2f}x "
          f"(range {pair.min():.2f}-{pair.max():.2f}x)   (goal <= 2x)")
    print(f"  certification steps alone (median CPU ms): legs and names "
          f"{med['legs'][1]:.1f}, straight-leg check {med['straight'][1]:.1f}, exact "
          f"measurement {med['measure'][1]:.1f} per build ({builds} build"
          f"{'s' if builds > 1 else ''} in this compile)")
    worst = min(cert.fences, key=lambda f: f.clearance_m)
    print(f"  closest fence {worst.label}: {worst.clearance_m:.3f} m; worst corridor "
          f"{cert.worst_horizontal.horizontal_m:.3f} m of {cert.worst_horizontal.allowed_horizontal_m:g} m")


def _check_written(plan, mission) -> tuple[int, int]:
    """(fence intrusions, corridor intrusions) found by dense sampling of a written plan."""
    fence_bad = sum(1 for f, s in zip(plan.certificate.fences, sampled_clearances(plan))
                    if s < f.required_m - 1e-9 or s < f.clearance_m - 1e-9)
    h, v = sampled_corridor(plan, mission)
    allowed_h = np.array([w.corridor_m or mission.corridor_m for w in mission.waypoints[1:]])
    allowed_v = np.array([w.corridor_vertical_m or mission.corridor_vertical_m
                          for w in mission.waypoints[1:]])
    corridor_bad = int(np.count_nonzero((h > allowed_h + 1e-9) | (v > allowed_v + 1e-9)))
    return fence_bad, corridor_bad


def _reason(message: str) -> str:
    """A refusal's message with its numbers and item names generalised, to count alike ones."""
    message = re.sub(r"item \d+", "item k", message)
    return re.sub(r"-?\d+(\.\d+)?", "x", message)


def part_campaign(count: int, inclusion: int) -> None:
    outcomes: Counter[tuple[str, str]] = Counter()
    reasons: Counter[str] = Counter()
    uncertified = intrusions = 0
    rounds: list[int] = []
    cases = []
    for path in sorted(SHARED.glob("*/*")) if SHARED.is_dir() else []:
        try:
            mission = load_mission(path)
        except InputError:
            continue
        if not mission.airspace.empty:
            cases.append((path.name, "shared", mission))
    shared_names = {name for name, _, _ in cases}
    for seed in range(count):
        rng = np.random.default_rng(1000 + seed)
        points = random_walk(int(rng.integers(4, 12)), rng)
        circles, polygons = random_fences(points, int(rng.integers(1, 8)), rng,
                                          clear_m=float(rng.uniform(0.5, 3.0)))
        airspace = Airspace(circles, polygons, max_alt_m=float(rng.uniform(62, 90)),
                            margin_m=float(rng.uniform(0.0, 2.0)))
        # Some fences placed anywhere: a straight leg through one must be refused.
        if rng.random() < 0.1:
            centre = points[int(rng.integers(1, len(points))), :2] + rng.normal(0, 2, 2)
            airspace = Airspace(airspace.circles + (FenceCircle(tuple(map(float, centre)), 5.0,
                                                                False, "on-the-leg"),),
                                airspace.polygons, airspace.max_alt_m, airspace.margin_m)
        mission = mission_from(points, airspace, corridor_m=float(rng.uniform(0.5, 15.0)),
                               corridor_vertical_m=float(rng.uniform(0.5, 5.0)))
        cases.append((f"random-{seed}", "exclusion only", mission))
    # The same count again with an inclusion fence around home and the waypoints as well, its
    # boundary -1 to 12 m beyond the outermost of them: below the margin the mission must be
    # refused, a little above it the smooth curve bulges out and must be repaired.
    for seed in range(inclusion):
        rng = np.random.default_rng(500_000 + seed)
        points = random_walk(int(rng.integers(4, 12)), rng)
        circles, polygons = random_fences(points, int(rng.integers(0, 5)), rng,
                                          clear_m=float(rng.uniform(0.5, 3.0)))
        fence = random_inclusion(points, rng, slack_m=float(rng.uniform(-1.0, 12.0)))
        if isinstance(fence, FenceCircle):
            circles, group = circles + (fence,), "incl. circle"
        else:
            polygons, group = polygons + (fence,), "incl. polygon"
        airspace = Airspace(circles, polygons, max_alt_m=float(rng.uniform(62, 90)),
                            margin_m=float(rng.uniform(0.0, 2.0)))
        mission = mission_from(points, airspace, corridor_m=float(rng.uniform(0.5, 15.0)),
                               corridor_vertical_m=float(rng.uniform(0.5, 5.0)))
        cases.append((f"inclusion-{seed}", f"with {group}", mission))
    t0 = time.perf_counter()
    for name, group, mission in cases:
        try:
            plan = compile_mission(mission)
        except InputError as error:
            outcomes[group, "refused (waypoint or straight leg violates a fence)"] += 1
            reasons[_reason(f"{(error.item or '').split(' ')[0]}: {error.problem.split(':')[0]}")] += 1
            continue
        except InfeasibleError as error:
            outcomes[group, "refused (no repair)"] += 1
            reasons[_reason(str(error))] += 1
            print(f"  {name}: refused: {error}")
            continue
        if plan.certificate is None or not plan.certificate.ok:
            uncertified += 1
        fence_bad, corridor_bad = _check_written(plan, mission)
        intrusions += fence_bad + corridor_bad
        repaired = bool(plan.certificate.repairs)
        rounds.append(len(plan.certificate.repairs))
        outcomes[group, "certified after repair" if repaired else "certified as compiled"] += 1
        if name in shared_names:
            print(f"  {name}: {len(plan.certificate.repairs)} repairs, closest fence "
                  f"{min(f.clearance_m for f in plan.certificate.fences):.2f} m")
    elapsed = time.perf_counter() - t0
    print(f"Part 2: {len(cases)} missions ({len(shared_names)} shared with fences, "
          f"{count} random with exclusion fences, {inclusion} random with an inclusion fence "
          f"too) in {elapsed:.1f} s")
    groups = list(dict.fromkeys(group for _, group, _ in cases))
    kinds = ["certified as compiled", "certified after repair",
             "refused (waypoint or straight leg violates a fence)", "refused (no repair)"]
    print(f"  {'':55}" + "".join(f"{g[:18]:>20}" for g in groups))
    for kind in kinds:
        print(f"  {kind:<55}" + "".join(f"{outcomes[g, kind]:>20}" for g in groups))
    print(f"  uncertified plans written                              {uncertified:>6}")
    print(f"  intrusions found by dense sampling                     {intrusions:>6}")
    if rounds:
        print(f"  repairs per repaired plan: median "
              f"{statistics.median([r for r in rounds if r] or [0]):.0f}, max {max(rounds)}")
    for reason, value in reasons.most_common(8):
        print(f"    {value:>5}  {reason}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", type=int, default=1000,
                        help="random missions with exclusion fences")
    parser.add_argument("--inclusion-missions", type=int, default=1000,
                        help="random missions with an inclusion fence as well")
    parser.add_argument("--repeats", type=int, default=15, help="timed rounds per cost case")
    parser.add_argument("--skip-cost", action="store_true")
    parser.add_argument("--skip-campaign", action="store_true")
    args = parser.parse_args()
    if not args.skip_cost:
        # Certified as compiled: the check's cost.
        part_cost(repeats=args.repeats)
        # A few legs repaired: whole rebuilds.
        part_cost(clear_m=3.0, corridor_m=25.0, repeats=args.repeats)
    if not args.skip_campaign:
        part_campaign(args.missions, args.inclusion_missions)


if __name__ == "__main__":
    main()

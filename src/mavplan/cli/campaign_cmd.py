"""`mavplan campaign PLAN --runs N -o DIR`: fly a plan N times in seeded conditions."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from mavplan.cli.numbers import Number, NumberList

RUNS = Number(1, 1_000_000, integer=True)
WIND_M_S = Number(-30, 30, unit="m/s")
GUSTS_W20_M_S = Number(0, 25, unit="m/s")
LOSS = Number(0, 1, high_open=True)
SEED = Number(0, 2**32 - 1, integer=True)
RUN_SEED = Number(0, 2**31 - 1, integer=True)
WORKERS = Number(1, 256, integer=True)
SCHEDULER_TIMEOUT_S = Number(0, 600, low_open=True, unit="s")
WIND = NumberList(("VN", "VE"), (WIND_M_S, WIND_M_S))


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "campaign", help="fly a plan many times in seeded wind, gusts, latency and loss "
                         "(simulated, local workers or a Dask cluster)",
        description="Fly the plan N times against the built-in simulated PX4 (its cascade "
                    "and failsafes; or ArduPilot), each run in its own seeded conditions, "
                    "with `fly`'s own flight sequence (setpoint source, lead, guidance law, "
                    "lost-link guard), in lockstep simulated time: a seed gives the same "
                    "figures on any machine. "
                    "Writes DIR/runs.csv (one row per run), DIR/summary.json (p50/p95/p99 and "
                    "the worst run's seed of each figure) and DIR/distributions.png.")
    parser.add_argument("plan", help="compiled plan (.json) or a mission file (.yaml, .plan, "
                                     ".waypoints), compiled first")
    parser.add_argument("--runs", type=RUNS, required=True, metavar="N",
                        help=f"number of runs, {RUNS.text}")
    parser.add_argument("--wind", type=WIND, default=(0.0, 0.0), metavar="VN,VE",
                        help=f"steady wind, the air's velocity north and east; {WIND.text} (0,0)")
    parser.add_argument("--gusts", type=GUSTS_W20_M_S, default=0.0, metavar="W20",
                        help=f"Dryden turbulence intensity W20, {GUSTS_W20_M_S.text} (0: none)")
    parser.add_argument("--wind-random", default=None, metavar="SPEC",
                        help="draw per run, uniformly: KEY=LOW:HIGH,... with keys speed (m/s, "
                             "0..30), direction (deg the wind comes from, 0..360), gusts (W20 "
                             "m/s, 0..25); e.g. speed=0:8,direction=0:360")
    parser.add_argument("--latency", default="0", metavar="MS[±JITTER]",
                        help="one-way link delay in ms, 0..2000, with an optional uniform "
                             "jitter (also written MS+-JITTER), e.g. 40±10 (0)")
    parser.add_argument("--loss", type=LOSS, default=0.0, metavar="P",
                        help=f"probability each packet is lost, each way, {LOSS.text} (0)")
    parser.add_argument("--outage", default=None, metavar="RATE_PER_MIN,MEAN_S",
                        help="bursts: the link goes down RATE_PER_MIN times per simulated "
                             "minute on average (0..60), for MEAN_S seconds on average (0..600, "
                             "both exponential), every packet both ways lost meanwhile; e.g. "
                             "2,3 (none)")
    parser.add_argument("--mode", choices=("reference", "guidance"), default="reference",
                        help="as `fly --mode` (reference)")
    parser.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4",
                        help="the simulated autopilot flown against: PX4 (OFFBOARD, its "
                             "cascade and failsafes) or ArduPilot (GUIDED) (px4)")
    parser.add_argument("--seed", type=SEED, default=0, metavar="S",
                        help=f"campaign seed, {SEED.text} (0): the runs' seeds derive from it")
    parser.add_argument("--only-seed", type=RUN_SEED, default=None, metavar="S",
                        help="fly only the run with this run seed (as printed in runs.csv and "
                             "summary.json), e.g. the worst case again")
    parser.add_argument("--workers", type=WORKERS, default=1, metavar="K",
                        help=f"local worker processes, {WORKERS.text} (1: this process)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="send the runs to this running dask.distributed scheduler "
                             "(tcp://HOST:PORT) instead of local workers")
    parser.add_argument("--scheduler-timeout", type=SCHEDULER_TIMEOUT_S, default=10.0,
                        metavar="S", help="seconds to wait for the scheduler and a worker, "
                                          f"{SCHEDULER_TIMEOUT_S.text} (10)")
    parser.add_argument("-o", "--output", type=Path, required=True, metavar="DIR",
                        help="folder for runs.csv, summary.json and distributions.png "
                             "(made if absent)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from mavplan.campaign import ConditionSpec, parse_latency, parse_wind_random, run_campaign
    from mavplan.campaign.conditions import parse_outage
    from mavplan.campaign.dask_backend import check_address
    from mavplan.campaign.results import asked_conditions, outputs, result_files
    from mavplan.cli.fly_cmd import load_flyable
    from mavplan.cli.progress import Progress
    from mavplan.fileio import check_outputs, write_outputs
    from mavplan.link.flyable import check_flyable

    random = parse_wind_random(args.wind_random) if args.wind_random is not None else {}
    latency_ms, jitter_ms = parse_latency(args.latency)
    outage_rate, outage_mean_s = (parse_outage(args.outage) if args.outage is not None
                                  else (0.0, 0.0))
    if args.scheduler is not None:
        check_address(args.scheduler)
    check_outputs(outputs(args.output), [args.plan], create_folders=True)
    plan = load_flyable(args.plan)
    check_flyable(plan, args.plan)
    spec = ConditionSpec(wind_ne_m_s=tuple(args.wind), gusts_w20_m_s=args.gusts,
                         wind_random=random, latency_ms=latency_ms, jitter_ms=jitter_ms,
                         loss=args.loss, outage_rate_per_min=outage_rate,
                         outage_mean_s=outage_mean_s)
    runs = 1 if args.only_seed is not None else args.runs
    wall_start = time.perf_counter()
    with Progress("runs", runs, unit="runs", stream=sys.stderr,
                  enabled=not args.quiet) as progress:
        done = [0, 0]   # runs finished, of them completed

        def on_result(index: int, result: object) -> None:
            done[0] += 1
            done[1] += result.outcome == "completed"   # type: ignore[attr-defined]
            progress.update(done[0], status=f"{done[1]} completed")
        results = run_campaign(plan, spec, runs=args.runs, seed=args.seed, mode=args.mode,
                               workers=args.workers, scheduler=args.scheduler,
                               only_seed=args.only_seed,
                               connect_timeout_s=args.scheduler_timeout, on_result=on_result,
                               autopilot=args.autopilot)
    wall_s = time.perf_counter() - wall_start
    asked = asked_conditions(spec, runs=runs, seed=args.seed, only_seed=args.only_seed,
                             mode=args.mode, autopilot=args.autopilot, plan=str(args.plan))
    write_outputs(result_files(args.output, results, asked), [args.plan], create_folders=True)
    print(summary_line(results, wall_s, args.output))
    return 0


def summary_line(results: list, wall_s: float, folder: Path) -> str:
    """One line: outcomes, the tracking error's tail and the worst seed, the speed."""
    from mavplan.campaign.results import figure_stats
    completed = sum(r.outcome == "completed" for r in results)
    simulated_s = sum(r.flight_s for r in results)
    rms = figure_stats(results, "rms_tracking_error_m", True)
    tail = (f"RMS tracking error p50 {rms['p50']:.3f} m, p95 {rms['p95']:.3f} m, worst "
            f"{rms['worst']:.3f} m (seed {rms['worst_seed']}); " if rms["runs"] else "")
    return (f"campaign: {len(results)} runs, {completed} completed; {tail}{simulated_s:.0f} s "
            f"simulated in {wall_s:.1f} s ({simulated_s / max(wall_s, 1e-9):.0f}x real time); "
            f"results in {folder}")

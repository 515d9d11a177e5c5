"""Fidelity of a campaign's cheaper simulated loops: the same seeds of the paper mission in
5 m/s wind with W20 3 m/s gusts flown at the campaign's loop rates and at `mavplan sitl`'s
(1 kHz physics, 500 Hz rate loop, 250 Hz attitude), in the same run.

Prints, per seed, the tracking figures under both and the largest differences, and the CPU
time per simulated second of each (the baseline is `sitl`'s rates, in the same run).

    python bench/bench_campaign_fidelity.py [--seeds 20] [--autopilot px4|ardupilot]
"""

from __future__ import annotations

import argparse
import os
import time

from mavplan.campaign import ConditionSpec
from mavplan.campaign.run import CAMPAIGN_LOOP_RATES, LoopRates, fly_run
from mavplan.compiler import compile_mission
from mavplan.demo import default_mission_path
from mavplan.mission import load_mission


def sitl_loop_rates() -> LoopRates:
    """`mavplan sitl`'s physics rate and the controller's default loop rates."""
    from sitl.core.params import ControllerParams
    from sitl.vehicle.server import PHYSICS_RATE_HZ

    defaults = ControllerParams()
    return LoopRates(PHYSICS_RATE_HZ, defaults.rate_rate_hz, defaults.attitude_rate_hz,
                     defaults.position_rate_hz)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--autopilot", default="px4")
    args = parser.parse_args()
    plan = compile_mission(load_mission(default_mission_path()))
    spec = ConditionSpec(wind_ne_m_s=(5.0, 0.0), gusts_w20_m_s=3.0)
    rates = {"campaign": CAMPAIGN_LOOP_RATES, "sitl": sitl_loop_rates()}
    for name, r in rates.items():
        print(f"{name}: physics {r.physics_hz:g} Hz, rate loop {r.rate_loop_hz:g} Hz, attitude "
              f"{r.attitude_loop_hz:g} Hz, position {r.position_loop_hz:g} Hz")
    print(f"{args.autopilot}, {args.seeds} seeds, load average {os.getloadavg()[0]:.2f}")
    cpu_s = dict.fromkeys(rates, 0.0)
    flown_s = dict.fromkeys(rates, 0.0)
    worst = {"rms": 0.0, "max": 0.0, "waypoint": 0.0}
    outcomes_differ = 0
    print(f"{'seed':>4}  {'rms campaign / sitl (mm)':>26}  {'max (mm)':>17}  {'waypoint miss (mm)':>19}")
    for seed in range(1, args.seeds + 1):
        results = {}
        for name, r in rates.items():   # alternated: both see the same machine load
            started = time.process_time()
            results[name] = fly_run(plan, spec.draw(seed), autopilot=args.autopilot, loop_rates=r)
            cpu_s[name] += time.process_time() - started
            flown_s[name] += results[name].flight_s
        a, b = results["campaign"], results["sitl"]
        outcomes_differ += a.outcome != b.outcome
        d_rms = abs(a.rms_tracking_error_m - b.rms_tracking_error_m) * 1e3
        d_max = abs(a.max_tracking_error_m - b.max_tracking_error_m) * 1e3
        d_wp = abs(a.worst_waypoint_miss_m - b.worst_waypoint_miss_m) * 1e3
        worst = {"rms": max(worst["rms"], d_rms), "max": max(worst["max"], d_max),
                 "waypoint": max(worst["waypoint"], d_wp)}
        print(f"{seed:>4}  {a.rms_tracking_error_m * 1e3:12.2f} / {b.rms_tracking_error_m * 1e3:8.2f}  "
              f"{a.max_tracking_error_m * 1e3:7.1f} / {b.max_tracking_error_m * 1e3:7.1f}  "
              f"{a.worst_waypoint_miss_m * 1e3:8.1f} / {b.worst_waypoint_miss_m * 1e3:8.1f}")
    print(f"largest differences: rms {worst['rms']:.2f} mm, max {worst['max']:.2f} mm, worst "
          f"waypoint miss {worst['waypoint']:.2f} mm; outcomes that differ: {outcomes_differ}")
    for name in rates:
        print(f"{name}: {flown_s[name] / cpu_s[name]:.1f}x real time per CPU second")


if __name__ == "__main__":
    main()

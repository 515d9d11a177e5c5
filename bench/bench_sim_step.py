"""Cost of the simulator core's step: this tree's `sitl.core` beside a baseline revision's, in
the same run.

The workload is one campaign control period after another (10 ms: one setpoint, then 10
physics steps at 1 kHz or 5 at 500 Hz with the 500 Hz rate loop, 250 Hz attitude, 100 Hz
position loop, 100 Hz wind), in 5 m/s wind with W20 = 3 m/s Dryden gusts, following a
circle with position, velocity and acceleration feedforward as the campaign's setpoint
stream does. Each implementation runs in its own child process (the baseline's `sitl`
extracted with `git archive` into a temporary folder), alternated so that both see the
same machine load; the figure is the best CPU time (process time) of the repeats, which
another process on the machine disturbs less than wall time (the minimum, as timeit
reports: disturbances only ever add time). Prints µs per control period, the real-time factor
(simulated s / CPU s) and the speed-up against the baseline, and checks that both
implementations end the flight in the same state (to 1e-9).

    python bench/bench_sim_step.py [--baseline REV] [--seconds 30] [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# the last revision before the step was rewritten for speed (its golden test is pinned there)
DEFAULT_BASELINE = "5bb68e9"

CHILD = r"""
import json, math, sys, time
from sitl.core.sim import Setpoint, Simulator
from sitl.core.wind import WindParams

seconds, rate_hz = float(sys.argv[1]), float(sys.argv[2])
periods = int(round(seconds * 100))
w, r = 0.5, 15.0  # 7.5 m/s on a 15 m circle at 10 m altitude

def setpoint(t):
    c, s = math.cos(w * t), math.sin(w * t)
    return Setpoint(position_ned_m=(r * s, r * (1.0 - c), -10.0),
                    velocity_ned_m_s=(r * w * c, r * w * s, 0.0),
                    acceleration_ned_m_s2=(-r * w * w * s, r * w * w * c, 0.0),
                    yaw_rad=w * t, yaw_rate_rad_s=w)

# the campaign streams at 50 Hz and the autopilot gives the simulator a setpoint every period
setpoints = [setpoint(0.02 * (k // 2)) for k in range(periods)]
sim = Simulator(wind=WindParams(steady_ned_m_s=(5.0, 0.0, 0.0), turbulence_w20_m_s=3.0),
                seed=1, rate_hz=rate_hz, initial_position_ned_m=(0.0, 0.0, -10.0), hovering=True)
steps = int(round(0.01 * rate_hz))
started = time.process_time()
for sp in setpoints:
    sim.set_setpoint(sp)
    sim.step(steps)
cpu_s = time.process_time() - started
s = sim.state
print(json.dumps({"cpu_s": cpu_s, "periods": periods, "status": sim.status.value,
                  "final": [*s.position_ned_m, *s.velocity_ned_m_s, *s.attitude_wxyz]}))
"""


def measure(tree: Path, seconds: float, rate_hz: float) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, "-c", CHILD, str(seconds), str(rate_hz)], env=env,
                         check=True, capture_output=True, text=True, cwd=tree, timeout=600)
    return json.loads(out.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default=DEFAULT_BASELINE, help="git revision to compare with")
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per measurement")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--rates", default="1000,500", help="physics rates (Hz) to measure")
    args = parser.parse_args()
    rates = [float(r) for r in args.rates.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        archive = subprocess.run(["git", "archive", args.baseline, "sitl"], cwd=ROOT, check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(base)], input=archive, check=True)
        trees = {f"baseline {args.baseline}": base, "this tree": ROOT}
        runs: dict[tuple[str, float], list[dict]] = {}
        for _ in range(args.repeats):
            for rate_hz in rates:
                for name, tree in trees.items():
                    runs.setdefault((name, rate_hz), []).append(measure(tree, args.seconds, rate_hz))
    print(f"simulator core, one vehicle, {args.seconds:g} s of a 7.5 m/s circle in 5 m/s wind with "
          f"W20 3 m/s gusts; best CPU time of {args.repeats}")
    print(f"{'implementation':<22}{'physics':>9}{'us/period':>11}{'x real time':>13}{'speed-up':>10}")
    reference_us = None
    for rate_hz in rates:
        finals = []
        for name in trees:
            results = runs[(name, rate_hz)]
            us = min(r["cpu_s"] for r in results) / results[0]["periods"] * 1e6
            if reference_us is None:
                reference_us = us
            finals.append(results[0]["final"])
            print(f"{name:<22}{rate_hz:>7.0f}Hz{us:>11.1f}{1e4 / us:>13.1f}{reference_us / us:>9.2f}x")
        gap = max(abs(a - b) for a, b in zip(*finals))
        print(f"  same final state at {rate_hz:.0f} Hz as the baseline (to 1e-9): {gap <= 1e-9} "
              f"(largest difference {gap:.1e})")
    print(f"speed-up is against the baseline at {rates[0]:.0f} Hz")


if __name__ == "__main__":
    main()

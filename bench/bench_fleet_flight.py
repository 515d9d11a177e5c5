"""Fly 5 vehicles at once through one connection: `mavplan fly FLEET.mavplan.json` against
`mavplan sitl --vehicles 5 --speed 2` (homes 5 m apart eastwards).

Each vehicle flies 24 m north and drifts 1.2 m west per vehicle index, so neighbours close
from 5 m to 3.8 m apart at the end: the certified closest approach (fleet compile, exact
from the polynomials) is what the tlog's positions are compared with. Figures per vehicle:
RMS and max tracking error (the flight summary), the setpoint rate held (setpoints in the
tlog per vehicle second of the plan, against the plan's stream rate; the streamer's missed
ticks), and for every pair the closest horizontal approach in the tlog
(GLOBAL_POSITION_INT of both, on common times) against the certified one less the two
vehicles' max tracking errors.

    python bench/bench_fleet_flight.py [--vehicles 5] [--speed 2]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from itertools import combinations
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT))

from mavplan.cli.main import main  # noqa: E402
from mavplan.demo import start_sitl  # noqa: E402
from mavplan.fleet.fleet_file import load_fleet_plan  # noqa: E402
from mavplan.mission.geodesy import geodetic_to_ned, ned_to_geodetic  # noqa: E402
from mavplan.mission.model import GeodeticPoint  # noqa: E402
from mavplan.tlog import Tlog  # noqa: E402

HOME = GeodeticPoint(47.397742, 8.545594, 488.0)
SPACING_M = 5.0
NORTH_M = 24.0
DRIFT_M = 1.2      # westwards per vehicle index over the leg
ALT_M = 6.0


def write_fleet(folder: Path, count: int) -> Path:
    lines = ["fleet:", "  separation_m: 3", "  vehicles:"]
    for index in range(count):
        lat, lon, _ = ned_to_geodetic(0.0, index * SPACING_M, 0.0, HOME)
        (folder / f"v{index + 1}.yaml").write_text(f"""name: v{index + 1}
home: {{lat_deg: {lat!r}, lon_deg: {lon!r}, alt_m: {HOME.alt_m!r}}}
frame: local
waypoints:
  - {{north_m: 0, east_m: 0, alt_m: {ALT_M}}}
  - {{north_m: {NORTH_M / 2}, east_m: {-DRIFT_M * index / 2}, alt_m: {ALT_M}}}
  - {{north_m: {NORTH_M}, east_m: {-DRIFT_M * index}, alt_m: {ALT_M}}}
limits: {{horizontal_speed_m_s: 4.0, vertical_speed_m_s: 2.0,
         horizontal_acceleration_m_s2: 2.5, vertical_acceleration_m_s2: 2.0}}
end: hold
""")
        lines.append(f"    - {{system_id: {index + 1}, mission: v{index + 1}.yaml}}")
    (folder / "fleet.yaml").write_text("\n".join(lines) + "\n")
    out = folder / "fleet.mavplan.json"
    if main(["compile", str(folder / "fleet.yaml"), "-o", str(out), "-q"]) != 0:
        raise SystemExit("fleet compile failed")
    return out


def tracks(tlog: Path, ids: list[int]) -> dict[int, tuple[np.ndarray, np.ndarray]]:
    """Per system id: (wall s, (k, 2) north/east m from HOME) of its GLOBAL_POSITION_INT."""
    log = Tlog.open(tlog)
    out = {}
    for system_id in ids:
        gpi = log.select("GLOBAL_POSITION_INT", sysid=system_id)
        north, east, _ = geodetic_to_ned(gpi["lat"] / 1e7, gpi["lon"] / 1e7,
                                         gpi["alt"] / 1e3, HOME)
        out[system_id] = (gpi.time_s, np.column_stack([north, east]))
    return out


def setpoint_rates(tlog: Path, ids: list[int], start_s: float, end_s: float,
                   speed: float) -> dict[int, float]:
    """Setpoints per vehicle second sent to each vehicle between two wall times."""
    log = Tlog.open(tlog)
    sent = log.select("SET_POSITION_TARGET_LOCAL_NED")
    t, target = sent.time_s, sent["target_system"]
    window = (t >= start_s) & (t <= end_s)
    return {i: float(np.count_nonzero(window & (target == i))) / ((end_s - start_s) * speed)
            for i in ids}


def main_bench() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=5)
    parser.add_argument("--speed", type=float, default=2.0)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="mavplan-fleet-"))
    fleet_path = write_fleet(folder, args.vehicles)
    fleet = load_fleet_plan(fleet_path)
    ids = [v.system_id for v in fleet.vehicles]
    tlog = folder / "fleet.tlog"
    out = folder / "summary.json"
    with start_sitl(speed=args.speed, home=HOME, vehicles=args.vehicles,
                    spacing_m=SPACING_M) as sitl:
        import contextlib
        with open(out, "w") as handle, contextlib.redirect_stdout(handle):
            code = main(["fly", str(fleet_path), "--connect", sitl.url, "--tlog", str(tlog),
                         "--json", "-q"])
    report = json.loads(out.read_text())
    print(f"{args.vehicles} vehicles at --speed {args.speed:g}, one connection: "
          f"{report['outcome']} (exit {code}); tlog {tlog}")
    flights = {int(k): v for k, v in report["vehicles"].items()}
    rate_hz = {v.system_id: float(v.plan.stream_rate_hz) for v in fleet.vehicles}
    # The plan window in wall time: from the tlog, when the setpoints stop being the start.
    positions = tracks(tlog, ids)
    log = Tlog.open(tlog)
    sent = log.select("SET_POSITION_TARGET_LOCAL_NED")
    moving = np.abs(sent["vx"]) + np.abs(sent["vy"]) > 1e-3
    start_s, end_s = float(sent.time_s[moving].min()), float(sent.time_s[moving].max())
    rates = setpoint_rates(tlog, ids, start_s, end_s, args.speed)
    worst_rms = 0.0
    for system_id in ids:
        f = flights[system_id]
        worst_rms = max(worst_rms, f["rms_tracking_error_m"])
        print(f"  vehicle {system_id}: {f['outcome']}, RMS {f['rms_tracking_error_m']:.3f} m, "
              f"max {f['max_tracking_error_m']:.3f} m, setpoints {rates[system_id]:.1f}/s of "
              f"{rate_hz[system_id]:g} Hz (vehicle time), missed ticks {f['missed_ticks']}")
    ok = report["outcome"] == "completed" and worst_rms <= 0.10
    ok &= all(rates[i] >= 0.95 * rate_hz[i] for i in ids)
    index = {v.system_id: k for k, v in enumerate(fleet.vehicles)}
    worst_margin = np.inf
    for a, b in combinations(ids, 2):
        pair = [k for k, p in enumerate(fleet.separations.pairs.tolist())
                if p == sorted([index[a], index[b]])][0]
        certified = float(fleet.separations.horizontal_m[pair])
        ta, pa = positions[a]
        tb, pb = positions[b]
        times = ta[(ta >= start_s) & (ta <= end_s)]
        pb_at = np.column_stack([np.interp(times, tb, pb[:, 0]), np.interp(times, tb, pb[:, 1])])
        pa_at = pa[(ta >= start_s) & (ta <= end_s)]
        flown = float(np.min(np.linalg.norm(pa_at - pb_at, axis=1)))
        bound = certified - flights[a]["max_tracking_error_m"] - flights[b]["max_tracking_error_m"]
        worst_margin = min(worst_margin, flown - bound)
        if b == a + 1:
            print(f"  pair {a}-{b}: closest in tlog {flown:.3f} m, certified {certified:.3f} m, "
                  f"bound (certified − both max errors) {bound:.3f} m")
        ok &= flown >= bound
    print(f"every pair: closest in the tlog − bound ≥ {worst_margin:.3f} m")
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main_bench())

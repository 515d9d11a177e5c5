"""tlog scanning: mavplan's selective reader against pymavlink's recv_match loop, same run.

Usage: python bench/bench_tlog.py [--repeat N]

For a 30-minute synthetic log (~205 k messages, packed by pymavlink) and each real log in
../shared/testdata/tlogs (when present):
- selective: read + record walk + header index + CRC check and numpy decode of one message type
  (GLOBAL_POSITION_INT), i.e. what `Tlog.open(path).select(name)` costs from a cold file;
- index + all CRCs: the same plus checking every packet's CRC and the scan statistics;
- pymavlink recv_match(): `mavutil.mavlink_connection(path)` then `recv_match()` until the end,
  decoding every message (the usual loop; the 26 k msg/s anchor);
- pymavlink recv_match(type=): the same connection asked for one type only. For a .tlog file
  pymavlink 2.4.50 returns an `mavmmaplog`, which first walks the file into a per-type offset
  index and decodes only the asked type, so this is pymavlink's own selective path.
Rates are records scanned per second: ours best of --repeat runs, pymavlink one run each (the
machine is shared, so contention only ever slows a run down; compare ratios within one run).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pymavlink import mavutil

from mavplan.tlog import Tlog

SHARED_TLOGS = Path(__file__).resolve().parents[2] / "shared" / "testdata" / "tlogs"
TYPE = "GLOBAL_POSITION_INT"


def _pymavlink(path: Path, kind: str | None) -> tuple[float, int]:
    """Seconds for a recv_match loop to the end, and how many `kind` messages it returned."""
    start = time.perf_counter()
    conn = mavutil.mavlink_connection(str(path), dialect="ardupilotmega", robust_parsing=True)
    n = 0
    while (msg := conn.recv_match(type=kind)) is not None:
        n += msg.get_type() == TYPE
    conn.close()
    return time.perf_counter() - start, n


def _best_s(fn, repeat: int) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    Tlog(b"")  # load the dialect tables once, outside the timings
    with tempfile.TemporaryDirectory() as tmp:
        synthetic = Path(tmp) / "synthetic_30min.tlog"
        # Generated in a child process so its 200 k pymavlink message objects do not linger in
        # this process's heap during the timings.
        subprocess.run([sys.executable, "-c", "import sys; from mavplan.tlog.synthetic import "
                        "write_flight_tlog; write_flight_tlog(sys.argv[1], 1800.0)",
                        str(synthetic)], check=True)
        logs = [synthetic] + (sorted(SHARED_TLOGS.glob("*.tlog")) if SHARED_TLOGS.is_dir()
                              else [])
        print(f"Selective scan for {TYPE}; rates in records scanned per second.\n")
        print("| log | records | MB | mavplan selective (M/s) | mavplan index + all CRCs (M/s) "
              "| pymavlink recv_match() (k/s) | pymavlink recv_match(type=) (k/s) "
              "| speed-up vs recv_match() | speed-up vs recv_match(type=) |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
        totals = [0.0] * 5
        for path in logs:
            tlog = Tlog.open(path)
            n = len(tlog)
            selected = len(tlog.select(TYPE))
            ours = _best_s(lambda: Tlog.open(path).select(TYPE), args.repeat)
            full = _best_s(lambda: Tlog.open(path).stats(), args.repeat)
            all_s, all_n = _pymavlink(path, None)
            sel_s, sel_n = _pymavlink(path, TYPE)
            assert all_n == sel_n == selected, (path.name, all_n, sel_n, selected)
            mb = path.stat().st_size / 1e6
            print(f"| {path.name} | {n} | {mb:.2f} | {n / ours / 1e6:.2f} | {n / full / 1e6:.2f} "
                  f"| {n / all_s / 1e3:.1f} | {n / sel_s / 1e3:.1f} | {all_s / ours:.0f}× "
                  f"| {sel_s / ours:.1f}× |")
            for k, v in enumerate((n, ours, full, all_s, sel_s)):
                totals[k] += v
        n, ours, full, all_s, sel_s = totals
        print(f"| **all** | {int(n)} | | {n / ours / 1e6:.2f} | {n / full / 1e6:.2f} "
              f"| {n / all_s / 1e3:.1f} | {n / sel_s / 1e3:.1f} | {all_s / ours:.0f}× "
              f"| {sel_s / ours:.1f}× |")


if __name__ == "__main__":
    main()

"""`mavplan report` at scale: time and peak memory against pymavlink's loop on the same file.

Usage: python bench/bench_report.py [--sizes-mb 10,100,1000] [--folder /tmp] [--no-plots]
       [--pymavlink-up-to-mb N]

For each size, a synthetic flight log (tlog/synthetic.py, ~135 messages/s packed by pymavlink,
~46 bytes a record) of about that many MB is written to a temporary folder (and deleted after
its row), then, each in its own child process so its peak resident memory is its own
(`os.wait4`):
- `mavplan report LOG` (summary, Markdown, JSON and the three PNG plots; `--no-plots` skips
  them), the streaming scan keeping only the report's message types;
- pymavlink's usual loop: `mavutil.mavlink_connection(LOG)` then `recv_match()` until the end,
  decoding every message (for a .tlog pymavlink 2.4.50 maps the file and indexes it);
- for the smallest size only, the whole-file reader (`Tlog.open(LOG)` + stats + the
  report's selects), which holds the file and its per-record index in memory.
The machine is shared: one run each, compare ratios within one run.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BYTES_PER_SECOND = 39_000_000 / 7400.0   # of the synthetic flight (measured)

PYMAVLINK_LOOP = """
import sys
from pymavlink import mavutil
conn = mavutil.mavlink_connection(sys.argv[1], dialect="ardupilotmega", robust_parsing=True)
n = 0
while conn.recv_match() is not None:
    n += 1
print(n)
"""

WHOLE_FILE = """
import sys
from mavplan.report.flight import REPORT_MESSAGES
from mavplan.tlog import Tlog
log = Tlog.open(sys.argv[1])
log.stats()
for name, keep in REPORT_MESSAGES.items():
    log.select(name, keep.fields)
print(len(log))
"""


def child(argv: list[str]) -> tuple[float, float, str]:
    """Run a child process; (wall s, peak RSS MB, its stdout)."""
    start = time.perf_counter()
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    out = proc.stdout.read()
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{argv[:3]} failed ({proc.returncode}): {err[-2000:]}")
    return wall, usage.ru_maxrss / 1024.0, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes-mb", default="10,100,1000")
    parser.add_argument("--folder", default=None, help="where the logs are written (temp)")
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--pymavlink-up-to-mb", type=float, default=float("inf"),
                        help="skip pymavlink's loop above this size (it runs ~35 k msg/s)")
    args = parser.parse_args()
    sizes = [float(x) for x in args.sizes_mb.split(",")]
    python = sys.executable
    idle = child([python, "-c", "import mavplan.report.build, mavplan.report.plots, "
                  "mavplan.plan, scipy.optimize, pymavlink.mavutil"])[1]
    print(f"Resident memory of the interpreter with the report's imports alone: {idle:.0f} MB\n")
    print("| log | records | report wall (s) | report peak RSS (MB) | MB/s "
          "| pymavlink recv_match() (s) | pymavlink peak RSS (MB) | speed-up "
          "| whole-file reader (s / MB) |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory(dir=args.folder) as tmp:
        for k, size_mb in enumerate(sizes):
            log = Path(tmp) / f"synthetic_{size_mb:g}MB.tlog"
            duration = size_mb * 1e6 / BYTES_PER_SECOND
            gen_s, _, out = child([python, "-c", "import sys; from mavplan.tlog.synthetic import "
                                   "write_flight_tlog; print(write_flight_tlog(sys.argv[1], "
                                   "float(sys.argv[2])))", str(log), str(duration)])
            records = int(out)
            mb = log.stat().st_size / 1e6
            command = [python, "-m", "mavplan", "report", str(log), "-o", str(Path(tmp) / "r")]
            if args.no_plots:
                command.append("--no-plots")
            rep_s, rep_mb, _ = child(command)
            if mb <= args.pymavlink_up_to_mb:
                pym_s, pym_mb, out = child([python, "-c", PYMAVLINK_LOOP, str(log)])
                assert int(out) == records, (out, records)
                pym = f"{pym_s:.1f} | {pym_mb:.0f} | {pym_s / rep_s:.0f}×"
            else:
                pym = "(skipped) | | "
            whole = ""
            if k == 0:
                whole_s, whole_mb, _ = child([python, "-c", WHOLE_FILE, str(log)])
                whole = f"{whole_s:.1f} / {whole_mb:.0f}"
            print(f"| {mb:.0f} MB | {records} | {rep_s:.1f} | {rep_mb:.0f} | {mb / rep_s:.0f} "
                  f"| {pym} | {whole} |", flush=True)
            print(f"  (generated in {gen_s:.0f} s)", file=sys.stderr, flush=True)
            log.unlink()


if __name__ == "__main__":
    main()

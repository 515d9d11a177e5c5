"""The same runs on a real dask.distributed cluster give the same figures as locally."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mavplan.campaign import ConditionSpec, run_campaign
from mavplan.cli.main import main

distributed = pytest.importorskip("distributed")

REPO = Path(__file__).resolve().parents[2]
SPEC = ConditionSpec(wind_random={"speed": (1.0, 6.0), "direction": (0.0, 360.0)},
                     gusts_w20_m_s=2.0, latency_ms=25.0, jitter_ms=10.0, loss=0.03)


def test_local_cluster_flies_the_same_figures_as_local_workers(short_plan) -> None:
    local = run_campaign(short_plan, SPEC, runs=2, seed=21)   # in this process
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster, set_as_default=False) as client:
        seen: list[int] = []
        on_cluster = run_campaign(short_plan, SPEC, runs=2, seed=21, scheduler=client,
                                  on_result=lambda index, result: seen.append(index))
    assert sorted(seen) == [0, 1]
    assert [r.figures() for r in on_cluster] == [r.figures() for r in local]
    assert all(r.outcome == "completed" for r in local)


def _start(arguments: list[str], env: dict[str, str], log: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "dask", *arguments], env=env,
                            stdout=log.open("wb"), stderr=subprocess.STDOUT,
                            cwd=log.parent)


def test_scheduler_and_worker_processes_give_the_files_of_a_local_run(
        short_mission: Path, tmp_path: Path) -> None:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "src"), str(REPO),
                                         env.get("PYTHONPATH", "")])
    scheduler_file = tmp_path / "scheduler.json"
    processes = [_start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                         "--scheduler-file", str(scheduler_file)], env,
                        tmp_path / "scheduler.log")]
    try:
        deadline = time.monotonic() + 30
        while not scheduler_file.exists() or not scheduler_file.read_text().strip():
            assert time.monotonic() < deadline, (tmp_path / "scheduler.log").read_text()
            assert processes[0].poll() is None, (tmp_path / "scheduler.log").read_text()
            time.sleep(0.1)
        address = json.loads(scheduler_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        processes.append(_start(["worker", address, "--nworkers", "1", "--nthreads", "1",
                                 "--no-dashboard", "--host", "127.0.0.1"], env,
                                tmp_path / "worker.log"))
        common = [str(short_mission), "--runs", "2", "--seed", "8", "--wind", "4,1",
                  "--gusts", "1", "--latency", "20±5", "--loss", "0.02", "-q"]
        assert main(["campaign", *common, "--scheduler", address, "--scheduler-timeout", "30",
                     "-o", str(tmp_path / "cluster")]) == 0
        assert main(["campaign", *common, "-o", str(tmp_path / "local")]) == 0
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in reversed(processes):
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=5)
    for name in ("runs.csv", "summary.json"):
        assert (tmp_path / "cluster" / name).read_bytes() == (tmp_path / "local" / name
                                                               ).read_bytes()

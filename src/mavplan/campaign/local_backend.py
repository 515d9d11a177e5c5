"""Runs on this machine: in this process (one worker) or in K worker processes
(concurrent.futures, spawned so nothing of this process's state is inherited)."""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any

from mavplan.campaign.conditions import ConditionSpec
from mavplan.campaign.run import RunResult, fly_seed

OnResult = Callable[[int, RunResult], None]
"""Called in the calling thread with (run index, its result) as each run finishes."""


def run_local(plan: Any, spec: ConditionSpec, seeds: Sequence[int], mode: str, workers: int,
              on_result: OnResult, autopilot: str = "px4") -> list[RunResult]:
    """Fly every seed; results in seed order. `workers` ≥ 1 processes (1: this one)."""
    results: list[RunResult | None] = [None] * len(seeds)
    workers = min(workers, len(seeds))
    if workers <= 1:
        for index, seed in enumerate(seeds):
            results[index] = fly_seed(plan, spec, seed, mode, autopilot)
            on_result(index, results[index])
        return results  # type: ignore[return-value]
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures: dict[Future[RunResult], int] = {
            pool.submit(fly_seed, plan, spec, seed, mode, autopilot): index
            for index, seed in enumerate(seeds)}
        try:
            for future in as_completed(futures):
                index = futures[future]
                results[index] = future.result()
                on_result(index, results[index])
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise
    return results  # type: ignore[return-value]

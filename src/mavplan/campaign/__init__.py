"""Campaigns: fly one plan many times in seeded conditions, on local worker processes or
on a dask.distributed cluster, and summarise the figures.

    from mavplan.campaign import ConditionSpec, run_campaign
    results = run_campaign(plan, ConditionSpec(wind_ne_m_s=(5, 0), gusts_w20_m_s=2),
                           runs=200, seed=1, workers=2)

Each run is `campaign.run.fly_run` (lockstep simulated flight, see run.py); its
conditions come from its own seed (conditions.py), so a seed gives the same figures on any
machine, locally or on the cluster.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from mavplan.campaign.conditions import (ConditionSpec, Conditions, parse_latency,
                                         parse_wind_random, run_seeds)
from mavplan.campaign.run import RunResult, fly_run, fly_seed

__all__ = ["ConditionSpec", "Conditions", "RunResult", "fly_run", "fly_seed", "parse_latency",
           "parse_wind_random", "run_campaign", "run_seeds"]


def run_campaign(plan: Any, spec: ConditionSpec, *, runs: int, seed: int = 0,
                 mode: str = "reference", workers: int = 1, scheduler: str | Any = None,
                 only_seed: int | None = None, connect_timeout_s: float = 10.0,
                 on_result: Callable[[int, RunResult], None] | None = None,
                 autopilot: str = "px4") -> list[RunResult]:
    """Fly `runs` runs of `plan` (run seeds from `seed`, `run_seeds`), or with `only_seed`
    that one run alone, against the simulated `autopilot` ("px4" or "ardupilot"); on
    `workers` local processes, or on the dask cluster at `scheduler` (an address, or a
    distributed.Client). Results in run order. LinkError when the scheduler does not
    answer within `connect_timeout_s`."""
    seeds = [only_seed] if only_seed is not None else run_seeds(seed, runs)
    report = on_result or (lambda index, result: None)
    if scheduler is None:
        from mavplan.campaign.local_backend import run_local
        return run_local(plan, spec, seeds, mode, workers, report, autopilot)
    from mavplan.campaign.dask_backend import connect, run_dask
    if isinstance(scheduler, str):
        client = connect(scheduler, connect_timeout_s)
        try:
            return run_dask(client, plan, spec, seeds, mode, report, autopilot)
        finally:
            client.close()
    return run_dask(scheduler, plan, spec, seeds, mode, report, autopilot)

"""Runs on a dask.distributed cluster: the same runs as locally, sent to a running
scheduler (`--scheduler tcp://HOST:PORT`) or to a cluster object's client.

dask is an optional dependency (the `campaign` extra): it is imported only here, when a
scheduler is used. The plan is sent to every worker once (`scatter`, broadcast); each run
is one task, `fly_seed(plan, spec, seed, mode)`, whose result depends on its seed alone.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

from mavplan.campaign.conditions import ConditionSpec
from mavplan.campaign.local_backend import OnResult
from mavplan.campaign.run import RunResult, fly_seed
from mavplan.errors import InputError, LinkError

SCHEDULER_ADDRESS = re.compile(r"^(tcp|tls)://[A-Za-z0-9_.\-\[\]:]{1,200}:\d{1,5}$")


def check_address(address: str) -> str:
    """The scheduler address, if it is tcp://HOST:PORT or tls://HOST:PORT; else InputError."""
    if not SCHEDULER_ADDRESS.match(address) or not 0 < int(address.rsplit(":", 1)[1]) < 65536:
        raise InputError(None, f"{address[:60]!r} is not tcp://HOST:PORT (or tls://HOST:PORT)",
                         item="--scheduler")
    return address


def connect(address: str, timeout_s: float = 10.0) -> Any:
    """A distributed.Client of the scheduler at `address` with at least one worker;
    LinkError (one line) when it does not answer, or has no worker, within `timeout_s`."""
    check_address(address)
    try:
        from distributed import Client
    except ImportError:
        raise LinkError("--scheduler needs dask.distributed: install mavplan[campaign]") from None
    try:
        client = Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError) as error:
        raise LinkError(f"dask scheduler {address} did not answer within {timeout_s:g} s "
                        f"({type(error).__name__})") from None
    try:
        client.wait_for_workers(1, timeout=timeout_s)
    except (OSError, TimeoutError):
        client.close()
        raise LinkError(f"dask scheduler {address} has no worker after {timeout_s:g} s") from None
    return client


def run_dask(client: Any, plan: Any, spec: ConditionSpec, seeds: Sequence[int], mode: str,
             on_result: OnResult, autopilot: str = "px4") -> list[RunResult]:
    """Fly every seed on the cluster of `client`; results in seed order."""
    from distributed import as_completed

    plan_on_workers = client.scatter(plan, broadcast=True, hash=False)
    futures = client.map(fly_seed, [plan_on_workers] * len(seeds), [spec] * len(seeds),
                         list(seeds), [mode] * len(seeds), [autopilot] * len(seeds),
                         pure=False)
    index_of = {future.key: index for index, future in enumerate(futures)}
    results: list[RunResult | None] = [None] * len(seeds)
    try:
        for future in as_completed(futures, loop=client.loop):   # not a default client
            index = index_of[future.key]
            results[index] = future.result()
            on_result(index, results[index])
    except BaseException:
        client.cancel(futures)
        raise
    return results  # type: ignore[return-value]

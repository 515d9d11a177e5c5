"""Bounded memory for one fuzz example: how far the process's resident memory rises above
where it stood while a reader (or a whole in-process `mavplan` command) runs must stay
below a cap.

The cap, `MEMORY_CAP_BYTES` = 256 MiB, is the largest input any reader accepts (a plan
file, `ranges.MAX_PLAN_FILE_BYTES`; mission files are capped at 64 MiB). The fuzz inputs are
at most a few hundred kB and the readers' rise on them was measured at 5-25 MiB (the most
for a first `report`, which imports matplotlib), so an example that reaches the cap has
amplified its input a thousand times over: the YAML alias bomb of issue 16 (3 GB from a few
kB) is the kind of defect this catches.

How it is measured: on Linux, the kernel's resident high-water mark (VmHWM in
/proc/self/status) is reset before the example (writing 5 to /proc/self/clear_refs) and
read after it, against the resident size (VmRSS) before it. That costs two small file
reads per example and sees every allocation, numpy's and C libraries' included. Where
/proc/self/clear_refs cannot be written, tracemalloc measures the peak instead (Python and
numpy allocations only, and it makes the fuzz suite about twice as slow).

A fuzz case that runs `python -m mavplan` as its own process bounds it with
`limit_address_space` instead: RLIMIT_AS of `PROCESS_ADDRESS_SPACE_BYTES` (1 GiB: the
interpreter, numpy and OpenBLAS's reservations plus the cap, with room), so a bomb ends in a
MemoryError, which is a traceback the test sees.
"""

from __future__ import annotations

import re
import resource
import tracemalloc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from mavplan.mission import ranges as R

MEMORY_CAP_BYTES = R.MAX_PLAN_FILE_BYTES   # 256 MiB
PROCESS_ADDRESS_SPACE_BYTES = 2**30

_STATUS = Path("/proc/self/status")
_CLEAR_REFS = Path("/proc/self/clear_refs")
_RESET_HIGH_WATER_MARK = "5"   # proc(5): "reset the peak resident set size"


def _status_bytes(field: str) -> int:
    found = re.search(rf"^{field}:\s+(\d+) kB$", _STATUS.read_text(), re.MULTILINE)
    assert found, f"{_STATUS} has no {field}"
    return int(found.group(1)) * 1024


def _resident_rise() -> Callable[[], int] | None:
    """Reset the high-water mark; the function reading the rise since, or None where the
    kernel does not offer it."""
    try:
        _CLEAR_REFS.write_text(_RESET_HIGH_WATER_MARK)
        before = _status_bytes("VmRSS")
    except (OSError, AssertionError):
        return None
    return lambda: _status_bytes("VmHWM") - before


@contextmanager
def _traced_rise() -> Iterator[Callable[[], int]]:
    started_here = not tracemalloc.is_tracing()
    if started_here:
        tracemalloc.start(1)
    tracemalloc.reset_peak()
    before, _ = tracemalloc.get_traced_memory()
    peak: list[int] = []
    try:
        yield lambda: peak[0] - before
    finally:
        peak.append(tracemalloc.get_traced_memory()[1])
        if started_here:   # tracing that was on already (python -X tracemalloc) stays on
            tracemalloc.stop()


@contextmanager
def bounded_memory(what: str, cap_bytes: int = MEMORY_CAP_BYTES) -> Iterator[None]:
    """Run the body; AssertionError naming `what` when memory rose by `cap_bytes` or more
    while it ran. A body that raises is not measured: its exception is the failure."""
    rise = _resident_rise()
    if rise is None:
        with _traced_rise() as rise:
            yield
    else:
        yield
    used = rise()
    assert used < cap_bytes, (f"{what}: memory rose by {used / 2**20:.1f} MiB, the cap is "
                              f"{cap_bytes / 2**20:.0f} MiB")


def limit_address_space() -> None:
    """`preexec_fn` for a `mavplan` child process: at most PROCESS_ADDRESS_SPACE_BYTES of
    address space (set in the child only, after fork)."""
    resource.setrlimit(resource.RLIMIT_AS, (PROCESS_ADDRESS_SPACE_BYTES,
                                            PROCESS_ADDRESS_SPACE_BYTES))

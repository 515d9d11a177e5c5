"""The fuzz suite's memory bound fails when the body really allocates past the cap, and
passes a body that stays under it (both ways of measuring: the kernel's resident
high-water mark, and tracemalloc where that is not offered)."""

from __future__ import annotations

import numpy as np
import pytest
from fuzz_bounds import MEMORY_CAP_BYTES, _traced_rise, bounded_memory

from mavplan.mission import ranges as R

CAP_BYTES = 16 * 2**20


def test_the_cap_is_the_largest_input_a_reader_accepts() -> None:
    assert MEMORY_CAP_BYTES == R.MAX_PLAN_FILE_BYTES == 256 * 2**20


def test_an_allocation_past_the_cap_fails_the_bound() -> None:
    with pytest.raises(AssertionError, match=r"a 48 MiB buffer: memory rose by [45]\d\.\d MiB, "
                                             r"the cap is 16 MiB"):
        with bounded_memory("a 48 MiB buffer", CAP_BYTES):
            buffer = np.ones(48 * 2**20 // 8)   # written, so resident
            del buffer


def test_an_allocation_under_the_cap_passes() -> None:
    with bounded_memory("a 1 MiB buffer", CAP_BYTES):
        buffer = np.ones(2**20 // 8)
        del buffer


def test_tracemalloc_sees_the_same_buffer() -> None:
    with _traced_rise() as rise:
        buffer = np.ones(48 * 2**20 // 8)
        del buffer
    assert 48 * 2**20 <= rise() < 49 * 2**20

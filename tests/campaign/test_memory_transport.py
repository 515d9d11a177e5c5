"""The in-memory link: seeded loss, latency with jitter, order kept, simulated time only."""

from __future__ import annotations

import numpy as np
import pytest

from mavplan.link.memory_transport import DelayLine


def test_loss_fraction_follows_the_probability_and_the_seed() -> None:
    def dropped(seed: int) -> int:
        line = DelayLine(np.random.default_rng(seed), 0.0, 0.0, 0.2)
        for k in range(5000):
            line.put(bytes([k % 256]), k * 0.001)
        return line.dropped
    assert dropped(1) == dropped(1)
    assert 900 < dropped(1) < 1100 and dropped(1) != dropped(2)


def test_delivery_waits_for_the_latency_and_keeps_order() -> None:
    line = DelayLine(np.random.default_rng(3), 0.05, 0.02, 0.0)
    for k in range(100):
        line.put(bytes([k]), k * 0.001)
    assert line.take(0.029) == []            # nothing before latency - jitter
    delivered = line.take(0.05) + line.take(0.2)
    assert [d[0] for d in delivered] == list(range(100))   # in order, none lost
    assert line.take(10.0) == []


def test_refuses_a_loss_of_one() -> None:
    with pytest.raises(ValueError):
        DelayLine(np.random.default_rng(0), 0.0, 0.0, 1.0)

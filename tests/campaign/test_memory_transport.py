"""The in-memory link: seeded loss, latency with jitter, order kept, simulated time only."""

from __future__ import annotations

import numpy as np
import pytest

from mavplan.link.memory_transport import DelayLine, OutageSchedule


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


def test_outages_lose_every_packet_while_down_and_depend_on_the_seed_alone() -> None:
    def line(seed: int) -> tuple[DelayLine, OutageSchedule]:
        outages = OutageSchedule(np.random.default_rng(seed), rate_per_s=0.1, mean_s=2.0)
        return DelayLine(np.random.default_rng(99), 0.0, 0.0, 0.0, outages=outages), outages
    up, outages = line(5)
    for k in range(20_000):                      # 2000 s at 10 Hz
        up.put(bytes([k % 256]), k * 0.1)
    spells = outages.spells_until(2000.0)
    down_s = sum(min(end, 2000.0) - start for start, end in spells)
    # two-state channel: down a fraction rate·mean / (1 + rate·mean) = 1/6 of the time
    assert 0.10 < down_s / 2000.0 < 0.23 and 150 < len(spells) < 260
    assert abs(up.dropped - down_s * 10) <= 2 * len(spells)   # every packet while down, no other
    # asked about at other moments, the same seed draws the same spells
    sparse = OutageSchedule(np.random.default_rng(5), rate_per_s=0.1, mean_s=2.0)
    for t in range(0, 2000, 37):
        sparse.down(float(t))
    assert sparse.spells_until(2000.0) == spells
    assert line(6)[1].spells_until(2000.0) != spells


def test_no_outage_rate_means_never_down() -> None:
    never = OutageSchedule(np.random.default_rng(1), rate_per_s=0.0, mean_s=5.0)
    assert not any(never.down(t) for t in np.linspace(0, 1e6, 50))
    with pytest.raises(ValueError):
        OutageSchedule(np.random.default_rng(1), rate_per_s=1.0, mean_s=0.0)

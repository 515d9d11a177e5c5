"""The telemetry scheduler: each stream at its rate on simulated time, rate changes at once."""

from __future__ import annotations

from sitl.px4.telemetry import PX4_RATES_HZ
from sitl.vehicle import telemetry as t
from sitl.vehicle.telemetry import Scheduler


def test_each_stream_is_sent_at_its_rate_and_a_new_rate_applies_from_now() -> None:
    scheduler = Scheduler(PX4_RATES_HZ)
    sent: dict[int, list[float]] = {}
    quiet_periods = 0
    for k in range(1000):                      # 10 s of 10 ms control periods
        now_s = k * 0.01
        if k == 500:
            scheduler.set_interval_us(t.LOCAL_POSITION_NED, 20_000, now_s)   # 50 Hz
            scheduler.set_interval_us(t.RC_CHANNELS, -1, now_s)              # off
        due = scheduler.due(now_s)
        quiet_periods += not due
        for msg_id in due:
            sent.setdefault(msg_id, []).append(now_s)
    assert len(sent[t.ATTITUDE]) in (150, 151)                 # 15 Hz
    assert len(sent[t.HEARTBEAT]) == 10 and len(sent[t.BATTERY_STATUS]) == 5
    local = sent[t.LOCAL_POSITION_NED]
    assert sum(s < 5.0 for s in local) == 50                   # 10 Hz, then 50 Hz from 5 s
    assert sum(s >= 5.0 for s in local) == 250 and local[50] == 5.0
    assert max(sent[t.RC_CHANNELS]) < 5.0 and len(sent[t.RC_CHANNELS]) == 25
    assert quiet_periods > 300                                 # most periods send nothing
    # the phase is kept: ATTITUDE's sends never drift from k/15 s by a period
    assert all(abs(s - i / 15) < 0.01 + 1e-9 for i, s in enumerate(sent[t.ATTITUDE]))

"""The ground station's cheap per-message and per-period paths give exactly what the plain
formulations give: the vehicle clock's fit (to the bit, against the numpy formulation it
replaced), the setpoint's type mask and fields, delivery by message type, and the lockstep
clock's hooks when one removes or adds another."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavplan.link._mavlink import mavlink
from mavplan.link.clock import LockstepClock
from mavplan.link.connection import Connection
from mavplan.link.memory_transport import MEMORY_ENDPOINT, DelayLine, MemoryTransport
from mavplan.link.pacing import ClockFit, VehicleClock, _median
from mavplan.link.streamer import SetpointNed, encode_setpoint, type_mask_for


def _same_bits(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1, a) ==
                                                  math.copysign(1, b))


def test_the_sort_median_is_numpys_to_the_bit() -> None:
    rng = np.random.default_rng(14)
    specials = [0.0, -0.0, 1.0, -1.0, 1e308, -1e308, 5e-324, math.inf, -math.inf]
    for k in range(3000):
        size = int(rng.integers(1, 40))
        values = (rng.choice(specials, size) if k % 3 == 0 else
                  np.round(rng.normal(size=size), 1) if k % 3 == 1 else rng.normal(size=size))
        with np.errstate(all="ignore"):
            assert _same_bits(_median(values), float(np.median(values))), values
    assert math.isnan(_median(np.array([1.0, math.nan, 2.0])))


class _NumpyFitClock(VehicleClock):
    """The fit as first written (np.asarray of the stamps, np.r_, np.median): the reference."""

    def _refit(self) -> None:
        data = np.asarray(list(zip(self._walls, self._vehicles)), dtype=float)
        wall, vehicle = data[:, 0], data[:, 1]
        wall_ref = float(wall[-1])
        dw = wall - wall_ref
        rate = self._rate
        if self.ready:
            bucket = np.floor((wall - wall[0]) / self.bucket_s).astype(np.int64)
            starts = np.flatnonzero(np.r_[True, bucket[1:] != bucket[:-1]])
            bucket = np.cumsum(np.r_[0, bucket[1:] != bucket[:-1]])
            for _ in range(2):
                residual = vehicle - rate * dw
                top = np.maximum.reduceat(residual, starts)
                hits = np.flatnonzero(residual == top[bucket])
                picks = hits[np.r_[True, bucket[hits][1:] != bucket[hits][:-1]]]
                if len(picks) < 2:
                    break
                gap = max(1, len(picks) // 3)
                slopes = ((vehicle[picks[gap:]] - vehicle[picks[:-gap]])
                          / (wall[picks[gap:]] - wall[picks[:-gap]]))
                slope = float(np.median(slopes))
                if slope > 0:
                    rate = slope
            self._rate = rate
        residual = vehicle - rate * dw
        recent = (dw >= -self.recent_s) & (wall >= self._anchor_wall_s)
        if not recent.any():
            recent = dw >= -self.recent_s
        intercept = float(np.max(residual[recent]))
        self._scatter_s = float(np.median(intercept - residual[recent]))
        self._fit = ClockFit(wall_ref_s=wall_ref, intercept_s=intercept, rate=rate)


@pytest.mark.parametrize("rate, refit_s", [(1.0, 0.2), (5.0, 0.05), (1.0003, 0.05)])
def test_the_clock_fit_is_the_numpy_formulations_at_every_stamp(rate: float,
                                                                 refit_s: float) -> None:
    """A vehicle at `rate` heard over a jittery link with delay spikes, slips of its clock
    and a silence: both clocks hold the same fit, scatter and slips after every stamp."""
    rng = np.random.default_rng(int(rate * 1000))
    fast, plain = (VehicleClock(refit_interval_s=refit_s), _NumpyFitClock(refit_interval_s=refit_s))
    vehicle_ms, wall_s, refits, fit = 5_000.0, 100.0, 0, None
    for k in range(1500):
        step_s = float(rng.choice([0.004, 0.01, 0.02]))
        wall_s += step_s + (1.0 if k == 700 else 0.0)        # a second of silence
        vehicle_ms += step_s * 1000.0 * rate + (1000.0 * rate if k == 700 else 0.0)
        if k in (300, 1100):
            wall_s += 0.3                                   # the simulator stalled
        delay_s = float(rng.exponential(0.003)) + (0.05 if rng.random() < 0.03 else 0.0)
        stamp = int(vehicle_ms - delay_s * 1000 * rate)
        fast.observe(wall_s, stamp)
        plain.observe(wall_s, stamp)
        assert fast.fit == plain.fit and fast.steps == plain.steps
        assert _same_bits(fast._scatter_s, plain._scatter_s)
        refits += fast.fit is not fit
        fit = fast.fit
    assert fast.ready and refits > 50 and fast.steps >= 1
    assert fast.rate == pytest.approx(rate, rel=0.05)


def test_the_setpoint_mask_and_fields_follow_the_per_group_rule() -> None:
    rng = np.random.default_rng(3)
    mav = mavlink.MAVLink(None, srcSystem=255)
    bits = [(1 | 2 | 4, slice(0, 3)), (8 | 16 | 32, slice(3, 6)), (64 | 128 | 256, slice(6, 9)),
            (1024, slice(9, 10)), (2048, slice(10, 11))]
    for _ in range(500):
        drawn = rng.normal(size=11) * 10.0
        drawn[rng.random(11) < 0.1] = math.nan
        drawn[rng.random(11) < 0.03] = math.inf
        if rng.random() < 0.05:
            drawn[:9] = 1e308            # finite, but their sum is not
        values = drawn.tolist()          # plain floats, as PlanSource gives
        setpoint = SetpointNed(tuple(values[0:3]), tuple(values[3:6]), tuple(values[6:9]),
                               values[9], values[10])
        mask = sum(bit for bit, where in bits if not np.isfinite(drawn[where]).all())
        assert type_mask_for(setpoint) == mask
        message = encode_setpoint(mav, setpoint, 2**32 + 1234, 1, 1)
        sent = [message.x, message.y, message.z, message.vx, message.vy, message.vz,
                message.afx, message.afy, message.afz, message.yaw, message.yaw_rate]
        assert sent == [float(v) if math.isfinite(v) else 0.0 for v in values]
        assert (message.type_mask, message.time_boot_ms, message.coordinate_frame) == \
            (mask, 1234, mavlink.MAV_FRAME_LOCAL_NED)


def _polled_connection(kind: type[Connection] = Connection
                       ) -> tuple[Connection, DelayLine, LockstepClock]:
    """A polled `kind` (Connection or Session) on a lockstep clock, and its downlink."""
    clock = LockstepClock(lambda: None, period_s=0.01)
    rng = np.random.default_rng(0)
    downlink = DelayLine(rng)
    transport = MemoryTransport(clock.now_s, uplink=DelayLine(rng), downlink=downlink)
    connection = kind(MEMORY_ENDPOINT, transport=transport, flight_clock=clock,
                      heartbeat_rate_hz=0.0).open_polled()
    return connection, downlink, clock


class _Wire:
    """Packets from system 1: its autopilot (component 1) and a camera (100)."""

    def __init__(self, downlink: DelayLine, clock: LockstepClock) -> None:
        self.downlink, self.clock = downlink, clock
        self.autopilot = mavlink.MAVLink(self, srcSystem=1, srcComponent=1)
        self.camera = mavlink.MAVLink(self, srcSystem=1, srcComponent=100)

    def write(self, data: bytes) -> None:
        self.downlink.put(data, self.clock.now_s())

    def heartbeat(self) -> None:
        self.autopilot.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
                                      0, 0, mavlink.MAV_STATE_STANDBY)


def test_delivery_by_type_reaches_the_same_subscribers_and_callbacks_in_order() -> None:
    connection, downlink, clock = _polled_connection()
    wire = _Wire(downlink, clock)
    wire.heartbeat()
    vehicle = connection.wait_vehicle(timeout_s=1.0)
    seen: list[tuple[str, str, int]] = []

    def note(name: str):
        return lambda message: seen.append((name, message.get_type(),
                                            message.get_srcComponent()))
    own = vehicle.subscribe("ATTITUDE", "SYS_STATUS")
    anyone = vehicle.subscribe("ATTITUDE", any_component=True)
    high = vehicle.subscribe("ATTITUDE", condition=lambda m: m.roll > 0.5)
    later_calls: list[str] = []
    unregister_b: list = []

    def first(message) -> None:
        seen.append(("a", message.get_type(), message.get_srcComponent()))
        if message.roll > 0.5 and unregister_b:
            unregister_b.pop()()              # removes b: it still sees this message
            vehicle.on_message(["ATTITUDE"], lambda m: later_calls.append(m.roll))
    vehicle.on_message(["ATTITUDE"], first)
    unregister_b.append(vehicle.on_message(["ATTITUDE", "SYS_STATUS"], note("b")))
    vehicle.on_message(["HEARTBEAT"], note("h"))
    wire.autopilot.attitude_send(10, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0)
    wire.camera.attitude_send(11, 0.2, 0.0, 0.0, 0.0, 0.0, 0.0)
    wire.autopilot.attitude_send(12, 0.9, 0.0, 0.0, 0.0, 0.0, 0.0)
    wire.autopilot.attitude_send(13, 0.7, 0.0, 0.0, 0.0, 0.0, 0.0)
    wire.camera.sys_status_send(*[0] * 13)
    wire.heartbeat()
    clock.sleep_s(0.01)
    assert [m.time_boot_ms for m in iter(own.poll, None)] == [10, 12, 13]
    assert [m.time_boot_ms for m in iter(anyone.poll, None)] == [10, 11, 12, 13]
    assert [m.time_boot_ms for m in iter(high.poll, None)] == [12, 13]
    assert seen == [("a", "ATTITUDE", 1), ("b", "ATTITUDE", 1), ("a", "ATTITUDE", 1),
                    ("b", "ATTITUDE", 1), ("a", "ATTITUDE", 1), ("h", "HEARTBEAT", 1)]
    assert later_calls == [pytest.approx(0.7)]      # added during a delivery: from the next
    assert vehicle.latest("ATTITUDE").time_boot_ms == 13
    for sub in (own, anyone, high):
        sub.close()
    wire.autopilot.attitude_send(14, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0)
    clock.sleep_s(0.01)
    assert own.poll() is None and anyone.poll() is None
    assert vehicle.latest("ATTITUDE").time_boot_ms == 14 and later_calls[-1] == pytest.approx(0.1)
    connection.close()


def test_a_hook_removed_or_added_by_another_waits_as_before() -> None:
    clock = LockstepClock(lambda: None, period_s=0.01)
    calls: list[str] = []
    removers: dict[str, object] = {}

    def a(now: float) -> None:
        calls.append("a")
        if clock.periods == 2:
            removers["b"]()                           # b does not run on this step
            removers["c"] = clock.on_advance(lambda now: calls.append("c"))   # c from the next
    removers["a"] = clock.on_advance(a)
    removers["b"] = clock.on_advance(lambda now: calls.append("b"))
    twice = clock.on_advance(lambda now: None)
    d = lambda now: calls.append("d")              # noqa: E731 (one hook registered twice)
    remove_d = clock.on_advance(d)
    clock.on_advance(d)
    clock.sleep_s(0.03)
    assert calls == ["a", "b", "d", "d", "a", "d", "d", "a", "d", "d", "c"]
    remove_d()                                      # one of the two registrations
    twice()
    calls.clear()
    clock.step()
    assert calls == ["a", "d", "c"]


def test_a_sessions_early_subscription_and_callback_pass_to_its_vehicle() -> None:
    from mavplan.link.session import Session
    session, downlink, clock = _polled_connection(Session)
    wire = _Wire(downlink, clock)
    early = session.subscribe("ATTITUDE")           # before any vehicle is heard
    called: list[int] = []
    unregister = session.on_message(["ATTITUDE"], lambda m: called.append(m.time_boot_ms))
    wire.heartbeat()
    wire.autopilot.attitude_send(21, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    vehicle = session.wait_vehicle(timeout_s=1.0)
    clock.sleep_s(0.01)
    assert early.poll().time_boot_ms == 21 and called == [21]
    early.close()                                   # now the vehicle's: it leaves the vehicle
    unregister()
    wire.autopilot.attitude_send(22, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    clock.sleep_s(0.01)
    assert early.poll() is None and called == [21]
    assert vehicle.latest("ATTITUDE").time_boot_ms == 22
    session.close()

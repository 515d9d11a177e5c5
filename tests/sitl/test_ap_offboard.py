"""Offboard: SET_POSITION_TARGET_LOCAL_NED decoding for every type_mask, entry rules, and the
offboard-loss failsafe (COM_OF_LOSS_T → COM_OBL_ACT) on the vehicle's clock."""

from __future__ import annotations

import math
import threading

import pytest
from sitl_ap_helpers import gcs_for, running_sitl, wait_until

from sitl.px4.modes import Mode
from sitl.px4.offboard import FORCE_SET, IGNORE_YAW, IGNORE_YAW_RATE, decode_local_ned
from sitl.core.rotation import quat_rotate as rotate

LEVEL = (1.0, 0.0, 0.0, 0.0)
YAW90 = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))


@pytest.mark.parametrize("frame", [1, 8])
def test_every_type_mask_decodes_as_px4(frame: int) -> None:
    pos, vel, acc = (1.0, 2.0, -3.0), (0.5, -0.5, 0.25), (0.1, 0.2, -0.3)
    for mask in range(4096):
        target, reason = decode_local_ned(frame, mask, pos, vel, acc, 0.7, 0.1, LEVEL)
        used = [not mask & (1 << i) for i in range(9)]
        usable = used[3:] if frame == 8 else used  # BODY_NED never uses position
        if mask & FORCE_SET and any(used[6:9]):
            assert target is None and "force" in reason, mask
        elif not any(usable):
            assert target is None and "invalid" in reason, mask
        else:
            assert target is not None, mask
            got = target.position_ned_m + target.velocity_ned_m_s + target.acceleration_ned_m_s2
            want = (pos if frame == 1 else (math.nan,) * 3) + vel + acc
            for i, (g, w) in enumerate(zip(got, want)):
                if i < 3 or frame == 1:
                    assert math.isnan(g) == (not used[i] or math.isnan(w)), (mask, i)
                    if not math.isnan(g):
                        assert g == w
            assert math.isnan(target.yaw_rad) == bool(mask & IGNORE_YAW)
            assert math.isnan(target.yaw_rate_rad_s) == bool(mask & IGNORE_YAW_RATE)


def test_body_frame_rotates_and_bad_input_is_ignored() -> None:
    target, _ = decode_local_ned(8, 0b110111000111, (9.0, 9.0, 9.0), (1.0, 0.0, 0.0),
                                 (0.0, 0.0, 0.0), 0.0, 0.0, YAW90)
    assert target.velocity_ned_m_s == pytest.approx((0.0, 1.0, 0.0), abs=1e-12)  # forward = east
    assert rotate(YAW90, (0.0, 1.0, 0.0)) == pytest.approx((-1.0, 0.0, 0.0), abs=1e-12)
    for frame in (0, 7, 9, 12):
        assert decode_local_ned(frame, 2552, (1, 2, 3), (0, 0, 0), (0, 0, 0), 0, 0, LEVEL)[0] is None
    nan3 = (math.nan,) * 3
    assert decode_local_ned(1, 2552, nan3, (0, 0, 0), (0, 0, 0), 0, 0, LEVEL)[0] is None
    assert decode_local_ned(1, 2552, (1e30, 0, 0), (0, 0, 0), (0, 0, 0), 0, 0, LEVEL)[0] is None
    assert decode_local_ned(1, 2503, (0, 0, 0), (math.inf, 0, 0), (0, 0, 0), 0, 0, LEVEL)[0] is None


def test_attitude_target_becomes_the_equivalent_acceleration() -> None:
    from sitl.px4.offboard import decode_attitude_target

    level, _ = decode_attitude_target(7, LEVEL, 0.5, 0.5)
    assert level.acceleration_ned_m_s2 == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    pitch = math.radians(-10.0)  # nose down: accelerate north
    q = (math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0)
    fwd, _ = decode_attitude_target(7, q, 0.5, 0.5)
    assert fwd.acceleration_ned_m_s2[0] == pytest.approx(9.80665 * math.sin(math.radians(10)), rel=1e-9)
    assert decode_attitude_target(128, LEVEL, 0.5, 0.5)[0] is None      # body rates: unsupported
    assert decode_attitude_target(7, (0, 0, 0, 0), 0.5, 0.5)[0] is None  # not a rotation
    assert decode_attitude_target(7, LEVEL, 1.5, 0.5)[0] is None          # thrust beyond 0..1


class _Streamer:
    """Sends one setpoint at 20 Hz (wall clock), like MAVSDK's offboard plugin."""

    def __init__(self, gcs, mask: int = 2552, frame: int = 1, pos=(0.0, 0.0, -5.0), vel=(0.0, 0.0, 0.0),
                 acc=(0.0, 0.0, 0.0)) -> None:
        self.gcs, self.lock = gcs, threading.Lock()
        self.set(mask, frame, pos, vel, acc)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def set(self, mask, frame, pos, vel, acc) -> None:
        with self.lock:
            self.args = (mask, frame, pos, vel, acc)

    def _run(self) -> None:
        while not self._stop.wait(0.05):
            with self.lock:
                mask, frame, pos, vel, acc = self.args
            self.gcs.mav.set_position_target_local_ned_send(0, 1, 1, frame, mask, *pos, *vel, *acc, 0.0, 0.0)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


def _take_off(gcs, sitl) -> None:
    wait_until(lambda: sitl.autopilot.prearm_ok, 5)  # GPS fix
    assert gcs.command(400, 1).result == 0
    assert gcs.command(22, *([math.nan] * 7)).result == 0
    wait_until(lambda: sitl.autopilot.mode is Mode.LOITER and sitl.autopilot.armed, 10)


def test_offboard_entry_masks_and_loss_failsafe() -> None:
    with running_sitl(speed=4.0) as sitl, gcs_for(sitl) as gcs:
        ap = sitl.autopilot
        _take_off(gcs, sitl)
        assert gcs.command(176, 1, 6, 0).result == 1  # no setpoints yet: TEMPORARILY_REJECTED
        streamer = _Streamer(gcs)
        try:
            wait_until(lambda: ap.offboard_signal, 2)
            assert gcs.command(176, 129, 6, 0).result == 0
            assert gcs.recv("HEARTBEAT", 2, lambda m: m.custom_mode == Mode.OFFBOARD.custom_mode)
            cases = [  # (mask, frame, pos, vel, acc, check)
                (2552, 1, (3.0, 0.0, -5.0), (0, 0, 0), (0, 0, 0), lambda s: abs(s.position_ned_m[0] - 3) < 0.3),
                (2503, 1, (0, 0, 0), (0.0, 1.5, 0.0), (0, 0, 0), lambda s: abs(s.velocity_ned_m_s[1] - 1.5) < 0.2),
                (2496, 1, (3.0, 3.0, -6.0), (0.0, 0.0, 0.0), (0, 0, 0), lambda s: abs(s.position_ned_m[2] + 6) < 0.3),
                (2048, 1, (0.0, 3.0, -6.0), (0.0, 0.0, 0.0), (0, 0, 0), lambda s: abs(s.position_ned_m[0]) < 0.3),
                (1479, 8, (0, 0, 0), (1.0, 0.0, 0.0), (0, 0, 0), lambda s: math.hypot(*s.velocity_ned_m_s[:2]) > 0.8),
                (3576, 1, (0.0, 0.0, -5.0), (0, 0, 0), (0, 0, 0), lambda s: abs(s.position_ned_m[1]) < 0.5),
                (3527, 1, (0, 0, 0), (-1.0, 0.0, 0.0), (0, 0, 0), lambda s: abs(s.velocity_ned_m_s[0] + 1) < 0.2),
                (3520, 1, (0.0, 0.0, -5.0), (0.0, 0.0, 0.0), (0, 0, 0), lambda s: abs(s.position_ned_m[0]) < 0.5),
                (3135, 1, (0, 0, 0), (0, 0, 0), (0.0, 0.0, 0.0), lambda s: True),
            ]
            for mask, frame, pos, vel, acc, check in cases:
                streamer.set(mask, frame, pos, vel, acc)
                expect = mask & ~FORCE_SET if frame == 1 else None
                tgt = gcs.recv("POSITION_TARGET_LOCAL_NED", 3,
                               lambda m, e=expect: e is None or m.type_mask == e)
                assert tgt is not None, mask
                wait_until(lambda c=check: c(ap.state), 15)
            # FORCE with acceleration: ignored (no proof of life): the failsafe fires
            streamer.set(2048 | FORCE_SET, 1, (0, 0, -5), (0, 0, 0), (0, 0, 0))
            wait_until(lambda: ap.mode is Mode.LAND, 5)
            assert ap.rejected_setpoints > 0 and "force" in ap.last_setpoint_rejection
        finally:
            streamer.stop()
        t_fail, kind = ap.failsafe_events[0]
        assert kind == "offboard"
        assert t_fail - ap.follow_time_s == pytest.approx(ap.params["COM_OF_LOSS_T"], abs=0.02)
        assert gcs.recv("HEARTBEAT", 2, lambda m: m.custom_mode == Mode.LAND.custom_mode)


def test_loss_action_follows_parameters() -> None:
    with running_sitl(speed=4.0, params={"COM_OF_LOSS_T": 2.0, "COM_OBL_ACT": 1}) as sitl, gcs_for(sitl) as gcs:
        ap = sitl.autopilot
        _take_off(gcs, sitl)
        streamer = _Streamer(gcs)
        try:
            wait_until(lambda: ap.offboard_signal, 2)
            assert gcs.command(176, 129, 6, 0).result == 0
        finally:
            streamer.stop()
        wait_until(lambda: ap.failsafe_events, 5)
        assert ap.mode is Mode.LOITER  # COM_OBL_ACT 1 = Hold
        assert ap.failsafe_events[0][0] - ap.follow_time_s == pytest.approx(2.0, abs=0.02)
        assert len(ap.failsafe_events) == 1  # fired once, not every tick

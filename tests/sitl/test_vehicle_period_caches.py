"""What the simulated vehicle's control period keeps from one period to the next (the flight
tuning until a parameter changes, the setpoint of unchanged guidance, the geodetic position
of one snapshot) gives exactly what computing everything afresh gives; the unrolled setpoint
decoders decide as the rules written out component by component do."""

from __future__ import annotations

import itertools
import math
import struct
from typing import Any

import pytest
from pymavlink.dialects.v20 import common

from sitl.ardupilot import guided
from sitl.ardupilot.copter import Copter
from sitl.ardupilot.modes import GUIDED, LAND
from sitl.ardupilot.params import CopterParams
from sitl.ardupilot.tuning import COPTER_TUNING
from sitl.core.rotation import quat_rotate, quat_yaw
from sitl.core.sim import Setpoint, Simulator
from sitl.px4.autopilot import Autopilot
from sitl.px4.modes import Mode
from sitl.px4.offboard import decode_local_ned
from sitl.px4.params import Px4Params
from sitl.px4.tuning import PX4_TUNING
from sitl.vehicle.flight.behaviour import Behaviour
from sitl.vehicle.flight.guidance import Guidance
from sitl.vehicle.flight.target import NAN3, rotate_by_heading
from sitl.vehicle.flight.tuning import KEYS, Tuning
from sitl.vehicle.geo import Home

HOME = Home(47.397742, 8.545594, 488.0)
GCS = (255, 190)
DT_S, STEPS = 0.01, 5
NAN = math.nan


class _Sink:
    """The vehicle's outgoing file (nothing reads it here)."""

    def write(self, data: bytes) -> None:
        pass


class CountingSimulator(Simulator):
    """The simulator, counting the setpoints it is given."""

    given = 0

    def set_setpoint(self, setpoint: Setpoint) -> bool:
        self.given += 1
        return super().set_setpoint(setpoint)


def _bits(values: Any) -> bytes:
    """Floats (nested in tuples) to their exact bits: -0.0 differs from 0.0, NaN equals NaN."""
    flat: list[float] = []

    def walk(v: Any) -> None:
        if isinstance(v, (tuple, list)):
            for x in v:
                walk(x)
        else:
            flat.append(float(v))
    walk(values)
    return struct.pack(f"<{len(flat)}d", *flat)


def _trace(ap: Any) -> bytes:
    """The physics and controller state after a period, to the bit."""
    s, c = ap.sim.state, ap.sim.controller
    return _bits((s.position_ned_m, s.velocity_ned_m_s, s.attitude_wxyz, s.body_rates_frd_rad_s,
                  s.motor_thrust_n, c.pos_sp, c.vel_sp, c.acc_sp, c.yaw_sp_rad, c.yawspeed_sp_rad_s,
                  c.rate_ff, c.rate_sp, c.position.speed_xy_m_s, c.position.speed_up_m_s,
                  c.position.speed_down_m_s, c.position.tilt_max_rad, float(s.landed),
                  float(ap.armed)))


def _target(i: int, frame: int = 1) -> Any:
    """The i-th setpoint of a slow straight line at 5 m height, with its velocity."""
    return common.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, 0b0000_1100_0000, 0.02 * i, 0.01 * i, -5.0, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0,
        0.1, 0.0)


def _param_set(name: str, value: float) -> Any:
    return common.MAVLink_param_set_message(1, 1, name.encode(), value, 9)


def _runner(ap: Any, trace: list[bytes], fresh_every_period: bool) -> Any:
    """run(periods, each=None): that many control periods of `ap`, `each(k)` before the
    k-th, each period's trace appended to `trace`; `fresh_every_period`: the last period's
    setpoint forgotten before each, so that every period computes and gives it anew."""
    def run(periods: int, each: Any = None) -> None:
        for k in range(periods):
            if each is not None:
                each(k)
            if fresh_every_period:
                ap._applied = None
            ap.tick(DT_S, STEPS)
            trace.append(_trace(ap))
    return run


def _fly_px4(fresh_every_period: bool) -> tuple[list[bytes], Autopilot]:
    """Take-off, hold, offboard targets (a new one every other period, a PARAM_SET on the
    way), offboard loss → Land, auto-disarm. `fresh_every_period`: forget the last
    period's setpoint before each, so that every period computes and gives it anew."""
    ap = Autopilot(CountingSimulator(rate_hz=500.0, seed=3), _Sink(), home=HOME, params=Px4Params())
    trace: list[bytes] = []
    run = _runner(ap, trace, fresh_every_period)

    run(100)
    ap.arm()
    ap.set_mode(Mode.TAKEOFF, takeoff_alt_m=5.0)
    run(800)
    ap.handle(_target(0), GCS)
    ap.set_mode(Mode.OFFBOARD)
    run(600, lambda k: ap.handle(_target(k // 2), GCS) if k % 2 == 0 else None)
    ap.handle(_param_set("MPC_XY_VEL_MAX", 0.6), GCS)   # the followed target's speed limit
    run(400, lambda k: ap.handle(_target(150 + k // 2), GCS) if k % 2 == 0 else None)
    run(1400)                                            # offboard lost → Land → disarmed
    return trace, ap


def test_px4_flies_the_same_to_the_bit_with_or_without_the_last_periods_setpoint() -> None:
    reused, ap = _fly_px4(fresh_every_period=False)
    fresh, ap_fresh = _fly_px4(fresh_every_period=True)
    assert ap_fresh.failsafe_events == ap.failsafe_events
    assert [kind for _t, kind in ap.failsafe_events] == ["offboard"]
    assert not ap.armed and ap.sim.state.landed
    assert len(reused) == len(fresh) == 3300
    first_difference = next((i for i, (a, b) in enumerate(zip(reused, fresh)) if a != b), None)
    assert first_difference is None
    # the periods that flew an unchanged target did not give it again
    assert ap_fresh.sim.given == 3300
    assert ap.sim.given < 0.75 * ap_fresh.sim.given


def _fly_copter(fresh_every_period: bool) -> tuple[list[bytes], Copter]:
    """GUIDED: take-off, targets every other period (a PARAM_SET on the way), a velocity
    target left to time out (GUID_TIMEOUT → hold), then LAND and its disarm."""
    ap = Copter(CountingSimulator(rate_hz=500.0, seed=5), _Sink(), home=HOME, params=CopterParams())
    trace: list[bytes] = []
    run = _runner(ap, trace, fresh_every_period)

    run(100)
    assert ap.switch(GUIDED) == 0
    assert ap.execute_command(400, [1.0] + [0.0] * 6, GCS) == 0
    assert ap.execute_command(22, [0.0] * 6 + [5.0], GCS) == 0
    run(800)
    run(400, lambda k: ap.handle(_target(k // 2), GCS) if k % 2 == 0 else None)
    ap.handle(_param_set("WPNAV_SPEED", 60.0), GCS)      # 0.6 m/s
    run(400, lambda k: ap.handle(_target(100 + k // 2), GCS) if k % 2 == 0 else None)
    velocity_only = common.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, 1, 0b0000_1100_0111, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    ap.handle(velocity_only, GCS)
    run(500)                                             # timed out: holds
    assert ap.follow_target is None and ap.behaviour is Behaviour.FOLLOW
    assert ap.switch(LAND) == 0
    run(1600)
    return trace, ap


def test_copter_flies_the_same_to_the_bit_with_or_without_the_last_periods_setpoint() -> None:
    reused, ap = _fly_copter(fresh_every_period=False)
    fresh, ap_fresh = _fly_copter(fresh_every_period=True)
    assert not ap.armed and ap.sim.state.landed
    assert abs(ap.tuning.cruise_speed_m_s - 0.6) < 1e-6
    assert len(reused) == len(fresh) == 3800
    first_difference = next((i for i, (a, b) in enumerate(zip(reused, fresh)) if a != b), None)
    assert first_difference is None
    assert ap.sim.given < 0.75 * ap_fresh.sim.given


def test_an_unchanged_hold_follows_a_parameter_set_at_the_next_period() -> None:
    ap = Autopilot(Simulator(rate_hz=500.0), _Sink(), home=HOME, params=Px4Params())
    ap.arm()
    ap.set_mode(Mode.TAKEOFF, takeoff_alt_m=3.0)
    for _ in range(600):
        ap.tick(DT_S, STEPS)
    assert ap.mode is Mode.LOITER
    assert ap.sim.controller.position.speed_xy_m_s == 5.0          # MPC_XY_CRUISE
    ap.handle(_param_set("MPC_XY_CRUISE", 2.5), GCS)
    assert ap.tuning.cruise_speed_m_s == 2.5
    ap.tick(DT_S, STEPS)
    assert ap.sim.controller.position.speed_xy_m_s == 2.5


def _live(sources: Any, params: Any) -> dict[str, float]:
    return {key: float(sources[key](params)) for key in KEYS}


def test_the_tuning_follows_every_parameter_change() -> None:
    for params, sources, changes in (
            (Px4Params(), PX4_TUNING, [("MPC_XY_CRUISE", 7.5), ("GF_ACTION", 3), ("BAT1_CAPACITY", 4000.0),
                                       ("NAV_ACC_RAD", 2.0), ("MPC_XY_CRUISE", 3.0)]),
            (CopterParams(), COPTER_TUNING, [("WPNAV_SPEED", 800.0), ("FENCE_ENABLE", 1), ("FENCE_TYPE", 2),
                                             ("WPNAV_RADIUS", 50.0), ("FENCE_ENABLE", 0)])):
        tuning = Tuning(params, sources)
        assert {key: tuning.value(key) for key in KEYS} == _live(sources, params)
        for name, value in changes:
            before = tuning.version
            params.set(name, value)
            assert tuning.version != before
            assert {key: tuning.value(key) for key in KEYS} == _live(sources, params), name
    assert Tuning(Px4Params({"MPC_XY_CRUISE": 7.5}), PX4_TUNING).cruise_speed_m_s == 7.5
    copter = Tuning(CopterParams({"WPNAV_SPEED": 800.0}), COPTER_TUNING)
    assert copter.cruise_speed_m_s == 8.0


def test_the_geodetic_position_follows_a_new_home() -> None:
    ap = Autopilot(Simulator(rate_hz=500.0), _Sink(), home=HOME, params=Px4Params())
    ap.tick(DT_S, STEPS)
    assert ap.geodetic == HOME.to_geodetic(*ap.state.position_ned_m)
    moved = Home(47.4, 8.55, 500.0)
    ap.set_home(moved)
    assert ap.geodetic == moved.to_geodetic(*ap.state.position_ned_m)
    assert abs(ap.geodetic[2] - 500.0) < 0.01


def test_the_euler_angles_follow_the_attitude() -> None:
    # computed once per state snapshot: a new attitude gives new angles
    ap = Autopilot(Simulator(rate_hz=500.0, initial_yaw_rad=0.7), _Sink(), home=HOME,
                   params=Px4Params())
    ap.tick(DT_S, STEPS)
    assert ap.euler_rad == pytest.approx((0.0, 0.0, 0.7), abs=1e-12)
    ap.sim.reset(initial_yaw_rad=-1.2)
    ap.tick(DT_S, STEPS)
    assert ap.euler_rad == pytest.approx((0.0, 0.0, -1.2), abs=1e-12)
    assert ap.yaw_rad == ap.euler_rad[2]


# -- the setpoint decoders, against their rules written out component by component ----------
ATTITUDE = (0.9659258, 0.0, 0.1305262, 0.2241439)   # pitched and yawed (a unit quaternion)
_VALUES = (0.0, -0.0, 2.5, -7.0, NAN, math.inf, -math.inf, 999_999.0, 1.0e6)
_MASKS = (0, 0b0000_1100_0000, 0b0000_1100_0111, 0b0000_1111_1000, 0b0001_1111_1000,
          0b0000_0011_1111, 0b1100_0011_1111, 0b0010_0011_1111, 0b0000_1111_1111, 0b0000_0000_0001)


def _px4_reference(frame: int, mask: int, pos: tuple, vel: tuple, acc: tuple, yaw: float,
                   rate: float, attitude: tuple) -> tuple[Any, str]:
    """mavlink_receiver.cpp's checks as first written here (sitl.px4.offboard docstring)."""
    if frame not in (1, 8):
        return None, "frame"
    pick = lambda vs, bits: tuple(NAN if mask & b else float(v) for v, b in zip(vs, bits))  # noqa: E731
    p, v, a = pick(pos, (1, 2, 4)), pick(vel, (8, 16, 32)), pick(acc, (64, 128, 256))
    y = NAN if mask & 1024 else float(yaw)
    r = NAN if mask & 2048 else float(rate)
    has_acc = any(not math.isnan(x) for x in a)
    if mask & 512 and has_acc:
        return None, "force"
    sane = lambda vs: all(math.isnan(x) or (math.isfinite(x) and abs(x) < 1.0e6) for x in vs)  # noqa: E731
    if not (sane(p) and sane(v) and sane(a) and sane((y, r, 0.0))):
        return None, "range"
    if frame == 8:
        p = NAN3
        if any(not math.isnan(x) for x in v):
            v = rotate_by_heading(tuple(0.0 if math.isnan(x) else x for x in v), quat_yaw(attitude))
        if has_acc:
            a = quat_rotate(attitude, tuple(0.0 if math.isnan(x) else x for x in a))
    if all(math.isnan(x) for x in p + v + a):
        return None, "invalid"
    return (p, v, a, y, r), ""


def test_px4_offboard_decoding_decides_as_its_rules_written_out() -> None:
    checked = 0
    for frame, mask in itertools.product((1, 8, 7), _MASKS):
        for x, y in itertools.product(_VALUES, repeat=2):
            pos, vel, acc = (x, y, -1.0), (y, x, 0.5), (x, 0.25, y)
            got, why = decode_local_ned(frame, mask, pos, vel, acc, x, y, ATTITUDE)
            want, want_why = _px4_reference(frame, mask, pos, vel, acc, x, y, ATTITUDE)
            assert (got is None) == (want is None), (frame, mask, x, y, why, want_why)
            if got is not None:
                assert _bits((got.position_ned_m, got.velocity_ned_m_s, got.acceleration_ned_m_s2,
                              got.yaw_rad, got.yaw_rate_rad_s)) == _bits(want)
            checked += 1
    assert checked == 3 * len(_MASKS) * len(_VALUES) ** 2


def _copter_reference_accepts(frame: int, mask: int, pos: tuple, vel: tuple, acc: tuple) -> bool:
    """GCS_MAVLink_Copter.cpp's checks as first written here (sitl.ardupilot.guided)."""
    if frame not in (1, 7, 8, 9):
        return False
    use = (not mask & 0b111, not mask & 0b111000, not mask & 0b111000000)
    if use not in guided._ACCEPTED or (mask & 512 and use[2]):
        return False
    values = [*pos, *vel, *acc]
    if not all(math.isfinite(v) for v, used in zip(values, [use[0]] * 3 + [use[1]] * 3 + [use[2]] * 3)
               if used):
        return False
    return not (use[1] and any(abs(v) > 1000.0 for v in vel))


def test_copter_guided_decoding_decides_as_its_rules_written_out() -> None:
    here, yaw_now = (3.0, -4.0, -10.0), 0.7
    for frame, mask in itertools.product((1, 7, 8, 9, 3), _MASKS + (0b0000_0011_1000, 0b0001_1100_0000)):
        for x, y in itertools.product(_VALUES + (1000.5,), repeat=2):
            pos, vel, acc = (x, y, -1.0), (y, x, 0.5), (x, 0.25, y)
            got, _why = guided.decode(frame, mask, pos, vel, acc, 0.3, 0.1, here, yaw_now)
            assert (got is not None) == _copter_reference_accepts(frame, mask, pos, vel, acc), \
                (frame, mask, x, y)
            if got is not None and frame == guided.LOCAL_NED:
                # nothing of where the vehicle is enters a LOCAL_NED target
                again, _ = guided.decode(frame, mask, pos, vel, acc, 0.3, 0.1, guided.UNUSED_HERE, 0.0)
                assert again is not None and _bits((again.position_ned_m, again.velocity_ned_m_s,
                                                    again.acceleration_ned_m_s2, again.yaw_rad,
                                                    again.yaw_rate_rad_s)) == \
                    _bits((got.position_ned_m, got.velocity_ned_m_s, got.acceleration_ned_m_s2,
                           got.yaw_rad, got.yaw_rate_rad_s))


def test_equal_guidance_is_not_given_again_but_a_signed_zero_is() -> None:
    ap = Autopilot(CountingSimulator(rate_hz=500.0), _Sink(), home=HOME, params=Px4Params())
    ap.arm()

    def hold_at(east_m: float) -> Guidance:
        return Guidance((float("1.5"), east_m, float("-5.0")), float("0.25"), 5.0, 3.0, 1.5)
    ap._apply(hold_at(float("0.0")))
    given = ap.sim.given
    ap._apply(hold_at(float("0.0")))                 # equal values, other objects
    assert ap.sim.given == given
    ap._apply(hold_at(float("-0.0")))                # equal to 0.0, yet another setpoint
    assert ap.sim.given == given + 1
    assert math.copysign(1.0, ap.sim.controller.pos_sp[1]) == -1.0
    ap._apply(hold_at(float("nan")))                 # NaN: taken as new each time
    ap._apply(hold_at(float("nan")))
    assert ap.sim.given == given + 3

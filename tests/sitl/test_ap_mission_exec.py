"""AUTO.MISSION execution in-process (no sockets): hold times, acceptance radius, DO_JUMP,
DO_CHANGE_SPEED, loiter time, skipped items, frames, completion; auto-disarm; pacing; geodesy."""

from __future__ import annotations

import math
import random
import time

import pymap3d
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from sitl.px4.autopilot import Autopilot
from sitl.vehicle.geo import Home
from sitl.vehicle.mission import MissionItem
from sitl.vehicle.flight.mission_runner import COMPLETE
from sitl.px4.modes import Mode
from sitl.server import CONTROL_DT_S
from sitl.core.sim import Simulator
from sitl_ap_helpers import PacketRecorder, running_sitl, wait_until

HOME = Home(47.397742, 8.545594, 488.0)
NAN = math.nan


def _wp(seq: int, n: float, e: float, alt: float, *, cmd: int = 16, p1: float = 0.0, p2: float = 0.0,
        frame: int = 6) -> MissionItem:
    lat, lon, _ = HOME.to_geodetic(n, e, 0.0)
    z = alt if frame in (3, 6) else alt + HOME.alt_m
    return MissionItem(seq, frame, cmd, int(seq == 0), 1, p1, p2, 0.0, NAN,
                       int(round(lat * 1e7)), int(round(lon * 1e7)), z)


def _do(seq: int, cmd: int, p1: float = 0.0, p2: float = 0.0) -> MissionItem:
    return MissionItem(seq, 2, cmd, 0, 1, p1, p2, -1.0, 0.0, 0, 0, NAN)


def _fly(items: list[MissionItem], limit_s: float = 300.0, record=None):
    rec = PacketRecorder()
    ap = Autopilot(Simulator(rate_hz=500.0), rec, home=HOME, params=None)
    ap.protocol.plans[0] = items
    ap.runner.load(items)
    while not ap.prearm_ok:
        ap.tick(CONTROL_DT_S, 5)
    ap.arm()
    ap.set_mode(Mode.MISSION)
    trace = []
    while ap.runner.state != COMPLETE and ap.now_s < limit_s:
        ap.tick(CONTROL_DT_S, 5)
        s = ap.state
        trace.append((ap.now_s, s.position_ned_m, s.velocity_ned_m_s, ap.runner.current))
    return ap, rec, trace


def _first_within(trace, point, radius: float, after_s: float = 0.0) -> float:
    return next(t for t, p, _, _ in trace if t > after_s and math.dist(p, point) <= radius)


def test_hold_radius_jump_speed_loiter_and_skip() -> None:
    items = [
        _wp(0, 0, 0, 10, cmd=22),
        _wp(1, 30, 0, 10, p1=3.0, p2=1.0),          # hold 3 s
        _wp(2, 30, 30, 10, p2=6.0),                 # fly-through, 6 m acceptance
        _do(3, 178, 1.0, 2.0),                      # DO_CHANGE_SPEED 2 m/s
        _wp(4, 0, 30, 10, p2=1.0),
        _do(5, 203),                                # DO_DIGICAM_CONTROL: passed to no camera
        _wp(6, 0, 0, 10, cmd=19, p1=4.0),           # LOITER_TIME 4 s
        _do(7, 177, 4.0, 1.0),                      # DO_JUMP to 4, once
        _wp(8, 0, 0, 0, cmd=21),
    ]
    ap, rec, trace = _fly(items)
    assert ap.runner.state == COMPLETE
    reached = [seq for _, seq in ap.reached_events]
    assert reached == [0, 1, 2, 4, 6, 4, 6, 8]
    times = dict((seq, t) for t, seq in reversed(ap.reached_events))  # first time each was reached
    arrive1 = _first_within(trace, (30.0, 0.0, -10.0), 1.0)
    assert times[1] - arrive1 == pytest.approx(3.0, abs=0.05)
    p2 = next(p for t, p, _, _ in trace if t >= times[2])
    assert 4.0 < math.dist(p2[:2], (30.0, 30.0)) <= 6.05
    leg_start = next(t for t, _, _, cur in trace if cur == 4)
    leg = [math.hypot(*v[:2]) for t, _, v, cur in trace if cur == 4 and t < times[4] and t > leg_start + 4.0]
    assert max(leg) == pytest.approx(2.0, abs=0.25)  # after braking from the fly-through
    before = [math.hypot(*v[:2]) for _, _, v, cur in trace if cur == 1]
    assert max(before) > 4.0  # MPC_XY_CRUISE 5 m/s until the speed change
    arrive6 = _first_within(trace, (0.0, 0.0, -10.0), ap.params["NAV_ACC_RAD"], after_s=times[4])
    assert times[6] - arrive6 == pytest.approx(4.0, abs=0.1)
    texts = [t for _, _, t in ap.statustexts]
    assert not any("203" in t for t in texts)  # PX4 passes payload items silently
    # the navigator's words: nothing per item (no ArduPilot "Mission: N WP"), then the end
    assert texts.count("Mission finished") == 1 and not any(t.startswith("Mission: ") for t in texts)
    assert [m.seq for m in rec.of("MISSION_ITEM_REACHED")] == reached
    assert ap.state.landed
    ap.tick(CONTROL_DT_S, 5)
    cur = [m for m in rec.of("MISSION_CURRENT")]
    assert cur[-1].mission_state == COMPLETE and cur[-1].total == len(items)


def test_frames_amsl_and_relative_agree_and_ground_start_takes_off() -> None:
    rel, _, _ = _fly([_wp(0, 20, 0, 8, p2=1.0)])
    amsl, _, _ = _fly([_wp(0, 20, 0, 8, p2=1.0, frame=0)])
    for ap in (rel, amsl):
        assert ap.runner.state == COMPLETE and ap.reached_events[0][1] == 0
        assert math.dist(ap.state.position_ned_m, (20.0, 0.0, -8.0)) < 1.1
        assert ap.mode is Mode.MISSION and not ap.state.landed  # hovers at the end, as PX4
    # PX4 climbs vertically to the first item's altitude before it moves (do_need_vertical_takeoff)
    _, _, trace = _fly([_wp(0, 20, 0, 8, p2=1.0)])
    below = [p for _, p, _, _ in trace if -p[2] < 8.0 - rel.params["NAV_MC_ALT_RAD"]]
    assert len(below) > 100 and max(math.hypot(p[0], p[1]) for p in below) < 0.3
    bad, _, _ = _fly([_wp(0, 20, 0, -30, p2=1.0)], limit_s=5)
    assert not bad.runner.valid and "below home" in bad.runner.invalid_reason


def test_waypoint_yaw_is_flown() -> None:
    wp = _wp(0, 15, 0, 6, p2=1.0)
    wp = MissionItem(wp.seq, wp.frame, wp.command, 1, 1, 2.0, 1.0, 0.0, 90.0, wp.x, wp.y, wp.z)
    ap, _, _ = _fly([wp])
    assert ap.runner.state == COMPLETE
    assert math.degrees(ap.yaw_rad) == pytest.approx(90.0, abs=3.0)  # east, as p4 asked


def test_hold_brakes_to_a_stop_ahead() -> None:
    from sitl.vehicle.flight.target import TargetNed

    ap = Autopilot(Simulator(rate_hz=500.0), PacketRecorder(), home=HOME)
    while not ap.prearm_ok:
        ap.tick(CONTROL_DT_S, 5)
    ap.follow_target = TargetNed(velocity_ned_m_s=(8.0, 0.0, -1.0))
    ap.follow_time_s = ap.now_s
    ap.set_mode(Mode.OFFBOARD)
    ap.arm()
    while ap.state.velocity_ned_m_s[0] < 7.9:
        ap.follow_time_s = ap.now_s
        ap.tick(CONTROL_DT_S, 5)
    switch_north = ap.state.position_ned_m[0]
    ap.set_mode(Mode.LOITER)
    norths = []
    for _ in range(1000):
        ap.tick(CONTROL_DT_S, 5)
        norths.append(ap.state.position_ned_m[0])
    expected = 8.0**2 / (2 * ap.params["MPC_ACC_HOR"])
    assert norths[-1] - switch_north == pytest.approx(expected, abs=1.5)
    assert max(norths) - norths[-1] < 1.0  # no big overshoot and snap back
    assert abs(ap.state.velocity_ned_m_s[0]) < 0.1


def test_speed_and_tilt_parameters_limit_the_vehicle() -> None:
    from sitl.vehicle.flight.target import TargetNed
    from sitl.px4.params import Px4Params

    params = Px4Params({"MPC_XY_VEL_MAX": 3.0, "MPC_Z_VEL_MAX_UP": 1.0, "MPC_TILTMAX_AIR": 15.0})
    ap = Autopilot(Simulator(rate_hz=500.0), PacketRecorder(), home=HOME, params=params)
    while not ap.prearm_ok:
        ap.tick(CONTROL_DT_S, 5)
    ap.arm()
    ap.set_mode(Mode.TAKEOFF, takeoff_alt_m=6.0)
    climb = []
    while ap.mode is Mode.TAKEOFF and ap.now_s < 30:
        ap.tick(CONTROL_DT_S, 5)
        climb.append(-ap.state.velocity_ned_m_s[2])
    assert max(climb) == pytest.approx(1.0, abs=0.15)  # MPC_Z_VEL_MAX_UP below MPC_TKO_SPEED
    ap.follow_target = TargetNed(velocity_ned_m_s=(10.0, 0.0, 0.0))
    ap.follow_time_s = ap.now_s
    ap.set_mode(Mode.OFFBOARD)
    speeds, tilts = [], []
    for _ in range(800):
        ap.follow_time_s = ap.now_s
        ap.tick(CONTROL_DT_S, 5)
        speeds.append(math.hypot(*ap.state.velocity_ned_m_s[:2]))
        roll, pitch, _ = ap.euler_rad
        tilts.append(math.degrees(math.acos(math.cos(roll) * math.cos(pitch))))
    # MPC_XY_VEL_MAX caps a 10 m/s request
    assert sum(speeds[-100:]) / 100 == pytest.approx(3.0, abs=0.1) and max(speeds) < 3.0 * 1.05
    assert max(tilts) <= 15.0 + 2.0                    # MPC_TILTMAX_AIR


def test_auto_disarm_without_takeoff() -> None:
    ap = Autopilot(Simulator(rate_hz=500.0), PacketRecorder(), home=HOME)
    while not ap.prearm_ok:
        ap.tick(CONTROL_DT_S, 5)
    ap.arm()
    t0 = ap.now_s
    while ap.armed and ap.now_s - t0 < 20:
        ap.tick(CONTROL_DT_S, 5)
    assert not ap.armed
    assert ap.now_s - t0 == pytest.approx(ap.params["COM_DISARM_PRFLT"], abs=0.02)


@pytest.mark.parametrize("speed", [1.0, 5.0])
def test_loop_keeps_pace_without_drift(speed: float) -> None:
    with running_sitl(speed=speed) as sitl:
        wait_until(lambda: sitl.autopilot.now_s > 0.1, 2)
        sim0, wall0 = sitl.autopilot.now_s, time.monotonic()
        time.sleep(1.5)
        ratio = (sitl.autopilot.now_s - sim0) / (time.monotonic() - wall0)
    # absolute deadlines: the ratio is exact unless the machine stalls the loop (then it re-bases)
    assert ratio == pytest.approx(speed, rel=0.03 if sitl.lag_rebases == 0 else 0.2)


def test_geodesy_matches_pymap3d() -> None:
    rng = random.Random(7)
    for _ in range(300):
        home = Home(rng.uniform(-80, 80), rng.uniform(-180, 180), rng.uniform(-100, 3000))
        ned = (rng.uniform(-2e4, 2e4), rng.uniform(-2e4, 2e4), rng.uniform(-500, 500))
        lat, lon, alt = home.to_geodetic(*ned)
        ref = pymap3d.ned2geodetic(*ned, home.lat_deg, home.lon_deg, home.alt_m)
        assert abs(lat - ref[0]) < 1e-9 and abs(lon - ref[1]) < 1e-9 and abs(alt - ref[2]) < 1e-4
        assert math.dist(home.to_ned(lat, lon, alt), ned) < 1e-4


def test_global_setpoints_and_legacy_mission_items_in_process() -> None:
    rec = PacketRecorder()
    ap = Autopilot(Simulator(rate_hz=500.0), rec, home=HOME)
    gcs = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    lat, lon, _ = HOME.to_geodetic(12.0, -4.0, 0.0)
    msg = gcs.set_position_target_global_int_encode(0, 1, 1, 6, 2552, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                    7.0, 0, 0, 0, 0, 0, 0, 0.0, 0.0)
    ap.handle(mavlink2.MAVLink(None).parse_buffer(msg.pack(gcs))[0], (255, 190))
    target = ap.follow_target
    assert target is not None and target.position_ned_m == pytest.approx((12.0, -4.0, -7.0), abs=0.02)
    bad = gcs.set_position_target_global_int_encode(0, 1, 1, 1, 2552, 0, 0, 7.0, 0, 0, 0, 0, 0, 0, 0.0, 0.0)
    ap.handle(mavlink2.MAVLink(None).parse_buffer(bad.pack(gcs))[0], (255, 190))
    assert ap.follow_target is target and ap.rejected_setpoints == 1  # frame 1 is not a global frame

    # legacy float MISSION_ITEM upload is accepted and stored as MISSION_ITEM_INT
    parse = mavlink2.MAVLink(None)
    ap.handle(parse.parse_buffer(gcs.mission_count_encode(1, 1, 1, 0).pack(gcs))[0], (255, 190))
    item = gcs.mission_item_encode(1, 1, 0, 3, 16, 1, 1, 0.0, 1.0, 0.0, NAN, lat, lon, 9.0, 0)
    ap.handle(parse.parse_buffer(item.pack(gcs))[0], (255, 190))
    assert rec.of("MISSION_ACK")[-1].type == 0
    stored = ap.protocol.plans[0][0]
    # float32 lat/lon hold ~7 digits: the legacy message is good to ~0.5 m (why it is deprecated)
    assert abs(stored.x - lat * 1e7) <= 50 and abs(stored.y - lon * 1e7) <= 50 and stored.z == 9.0

"""Geofence enforcement as PX4 does it: fence plans uploaded with the mission protocol
(mission_type 1), flown into with offboard setpoints or a mission, breach seen on the wire
(HEARTBEAT custom_mode, STATUSTEXT wording and severity); GF_ACTION variants, the GF_MAX_*
cylinder, fences PX4 discards, and when the action triggers again."""

from __future__ import annotations

import contextlib
import math
import queue
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from sitl_ap_helpers import gcs_for, running_sitl, wait_until

from sitl.vehicle.geo import Home
from sitl.px4.geofence import (FAILSAFE_TEXT, FENCE_TEXT, MAX_ALTITUDE_TEXT, MAX_DISTANCE_TEXT,
                               NO_HOME_TEXT, NO_VEHICLE_TEXT, PX4_WORDING)
from sitl.px4.tuning import PX4_TUNING
from sitl.vehicle.flight.geofence import (CHECK_INTERVAL_S, CircleArea, Geofence, PolygonArea,
                                          Projection, horizontal_distance_m, parse_fence)
from sitl.vehicle.flight.tuning import Tuning
from sitl.vehicle.mission import MissionItem
from sitl.px4.modes import Mode
from sitl.px4.params import Px4Params
from sitl.server import DEFAULT_HOME

SPEED = 8.0
FENCE, MISSION = 1, 0
CIRCLE_IN, CIRCLE_OUT, POLY_IN, POLY_OUT = 5003, 5004, 5001, 5002
CRITICAL = 2


def _geo(north_m: float, east_m: float, home: Home = DEFAULT_HOME) -> tuple[float, float]:
    lat, lon, _ = home.to_geodetic(north_m, east_m, 0.0)
    return lat, lon


def _circle(north_m: float, east_m: float, radius_m: float, command: int) -> list[tuple]:
    return [(0, command, radius_m, *_geo(north_m, east_m), 0.0)]


def _polygon(corners_ne: list[tuple[float, float]], command: int) -> list[tuple]:
    return [(0, command, float(len(corners_ne)), *_geo(n, e), 0.0) for n, e in corners_ne]


def _waypoints(points_ne_alt: list[tuple[float, float, float]]) -> list[tuple]:
    """NAV_TAKEOFF here, then NAV_WAYPOINTs (frame 3: heights above home)."""
    items = [(3, 22, 0.0, 0.0, 0.0, points_ne_alt[0][2])]
    items += [(3, 16, 0.0, *_geo(n, e), alt) for n, e, alt in points_ne_alt]
    return items


class _Wire:
    """The one reader of the GCS socket (a fast simulator fills the socket buffer if nobody
    reads): records what these tests look at and hands command/mission replies over."""

    def __init__(self, gcs) -> None:
        self.gcs = gcs
        self.lock = threading.RLock()
        self.chunks: list[tuple[int, str, int, int]] = []  # STATUSTEXT: severity, text, id, chunk_seq
        self.texts: list[tuple[int, str]] = []              # reassembled: severity, text
        self._partial: dict[int, list[str]] = {}
        self.modes: list[int] = []                        # custom_mode at each change
        self.targets: list[tuple[int, Any]] = []          # (custom_mode then, POSITION_TARGET_LOCAL_NED)
        self.replies: queue.Queue[Any] = queue.Queue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        next_heartbeat = 0.0
        while not self._stop.is_set():
            if time.monotonic() > next_heartbeat:  # a ground station heartbeats at 1 Hz
                self.gcs.mav.heartbeat_send(6, 8, 0, 0, 0)
                next_heartbeat = time.monotonic() + 1.0
            m = self.gcs.conn.recv_match(blocking=True, timeout=0.05)
            if m is None or m.get_srcSystem() != 1:
                continue
            kind = m.get_type()
            with self.lock:
                if kind == "STATUSTEXT":
                    text = m.text if isinstance(m.text, str) else m.text.decode("ascii")
                    self.chunks.append((m.severity, text, m.id, m.chunk_seq))
                    parts = self._partial.setdefault(m.id, []) if m.id else []
                    parts.append(text)
                    if len(text) < 50:   # the last chunk (MAVLink: NUL-terminated)
                        self.texts.append((m.severity, "".join(parts)))
                        self._partial.pop(m.id, None)
                elif kind == "HEARTBEAT":
                    if not self.modes or self.modes[-1] != m.custom_mode:
                        self.modes.append(m.custom_mode)
                elif kind == "POSITION_TARGET_LOCAL_NED":
                    self.targets.append((self.modes[-1] if self.modes else -1, m))
                elif kind in ("COMMAND_ACK", "MISSION_REQUEST_INT", "MISSION_ACK"):
                    self.replies.put(m)

    def _reply(self, accept: Callable[[Any], bool], timeout_s: float = 3.0) -> Any:
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                m = self.replies.get(timeout=left)
            except queue.Empty:
                break
            if accept(m):
                return m
        raise AssertionError("no reply from the vehicle")

    def command(self, command: int, *params: float) -> int:
        """COMMAND_LONG; the COMMAND_ACK result."""
        p = list(params) + [0.0] * (7 - len(params))
        self.gcs.mav.command_long_send(1, 1, command, 0, *p)
        return self._reply(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command).result

    def upload(self, items: list[tuple], mission_type: int) -> int:
        """Mission protocol upload of (frame, command, param1, lat, lon, alt); MISSION_ACK type."""
        self.gcs.mav.mission_count_send(1, 1, len(items), mission_type)
        while True:
            msg = self._reply(lambda m: m.get_type() != "COMMAND_ACK" and m.mission_type == mission_type)
            if msg.get_type() == "MISSION_ACK":
                return msg.type
            frame, command, p1, lat, lon, alt = items[msg.seq]
            self.gcs.mav.mission_item_int_send(1, 1, msg.seq, frame, command, int(msg.seq == 0), 1, p1,
                                               0.0, 0.0, math.nan, int(round(lat * 1e7)),
                                               int(round(lon * 1e7)), alt, mission_type)

    def said(self, text: str) -> list[int]:
        """Severities of every STATUSTEXT that was exactly `text`."""
        with self.lock:
            return [sev for sev, t in self.texts if t == text]

    def geofence_texts(self) -> list[str]:
        with self.lock:
            return [t for _, t in self.texts if "Geofence" in t or "Failsafe" in t]

    def hold_target(self) -> Any:
        """The latest POSITION_TARGET_LOCAL_NED sent while the vehicle reported AUTO.LOITER."""
        with self.lock:
            return next(t for mode, t in self.targets[::-1] if mode == Mode.LOITER.custom_mode)

    def wait(self, predicate: Callable[[], Any], timeout_s: float) -> Any:
        return wait_until(lambda: self._locked(predicate), timeout_s)

    def _locked(self, predicate: Callable[[], Any]) -> Any:
        with self.lock:
            return predicate()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


@contextlib.contextmanager
def _vehicle(**config: Any) -> Iterator[tuple[Any, _Wire]]:
    """An in-process simulator at SPEED and the wire to it, always stopped."""
    config.setdefault("speed", SPEED)
    with running_sitl(**config) as sitl, gcs_for(sitl) as gcs:
        wire = _Wire(gcs)
        try:
            yield sitl.autopilot, wire
            assert sitl.autopilot.handler_errors == 0 and sitl.loop_errors == 0
        finally:
            wire.stop()


class _Setpoints:
    """SET_POSITION_TARGET_LOCAL_NED position setpoints at 20 Hz (wall), movable."""

    def __init__(self, gcs, position: tuple[float, float, float]) -> None:
        self.gcs, self.position = gcs, position
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(0.05):
            self.gcs.mav.set_position_target_local_ned_send(0, 1, 1, 1, 2552, *self.position,
                                                            0, 0, 0, 0, 0, 0, 0.0, 0.0)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


def _take_off(wire: _Wire, ap, altitude_m: float = 5.0) -> None:
    """Arm and NAV_TAKEOFF to `altitude_m`; returns in AUTO.LOITER there."""
    wait_until(lambda: ap.prearm_ok, 5)
    assert wire.command(400, 1) == 0
    assert wire.command(22, 0, 0, 0, math.nan, math.nan, math.nan, ap.home.alt_m + altitude_m) == 0
    wait_until(lambda: ap.mode is Mode.LOITER and -ap.state.position_ned_m[2] > altitude_m - 0.5, 10)


def _px4_distance_m(home: Home, a_ne: tuple[float, float], b_ne: tuple[float, float]) -> float:
    """Horizontal distance between two local points as PX4 measures it (its sphere)."""
    a, b = home.to_geodetic(*a_ne, 0.0), home.to_geodetic(*b_ne, 0.0)
    return horizontal_distance_m(a[0], a[1], b[0], b[1])


def _modes_since_mission(wire: _Wire) -> list[int]:
    """HEARTBEAT custom_mode changes from AUTO.MISSION on (the vehicle boots in AUTO.LOITER)."""
    with wire.lock:
        return wire.modes[wire.modes.index(Mode.MISSION.custom_mode):]


def _fly_mission(wire: _Wire, ap, items: list[tuple]) -> None:
    assert wire.upload(items, MISSION) == 0
    wait_until(lambda: ap.prearm_ok, 5)
    assert wire.command(400, 1) == 0
    assert wire.command(300, 0, 0) == 0


# -- geometry and parsing (no MAVLink) ----------------------------------------------------------

def _item(seq: int, command: int, p1: float, lat: float, lon: float) -> MissionItem:
    return MissionItem(seq, 0, command, 0, 1, p1, 0.0, 0.0, 0.0, int(round(lat * 1e7)),
                       int(round(lon * 1e7)), 0.0, FENCE)


def test_fence_items_become_areas_as_px4_reads_them() -> None:
    square = [(47.40, 8.54), (47.40, 8.55), (47.39, 8.55), (47.39, 8.54)]
    items = [_item(0, 5000, 0.0, 47.395, 8.545)]                                 # return point: skipped
    items += [_item(1 + i, POLY_IN, 4.0, *v) for i, v in enumerate(square)]
    items += [_item(5, CIRCLE_OUT, 25.5, 47.395, 8.545)]
    items += [_item(6, POLY_OUT, 0.0, 47.1, 8.1)]                                # 0 vertices: skipped
    items += [_item(7, POLY_OUT, 3.0, 47.1, 8.1), _item(8, POLY_OUT, 3.0, 47.2, 8.1)]  # cut short
    areas = parse_fence(items)
    wire_deg = tuple((it.lat_deg, it.lon_deg) for it in items[1:5])   # as sent: 1e-7 degrees
    assert max(abs(a - b) for w, v in zip(wire_deg, square) for a, b in zip(w, v)) < 1e-9
    assert areas == [PolygonArea(wire_deg, True), CircleArea(items[5].lat_deg, items[5].lon_deg, 25.5, False)]
    polygon = areas[0]
    assert polygon.contains(47.395, 8.545) and not polygon.contains(47.401, 8.545)
    assert not polygon.contains(47.395, 8.5501) and polygon.contains(47.3901, 8.5401)


def test_polygon_test_is_pnpoly_on_degrees_and_matches_a_local_frame() -> None:
    """A concave L-shaped polygon: PX4's PNPOLY on degrees agrees with the same test done
    on the vertices mapped to local metres (the projection is affine to first order)."""
    corners_ne = [(0, 0), (200, 0), (200, 80), (80, 80), (80, 200), (0, 200)]
    polygon = PolygonArea(tuple(_geo(n, e) for n, e in corners_ne), True)
    local = PolygonArea(tuple((float(n), float(e)) for n, e in corners_ne), True)
    disagreements = 0
    for n in range(-10, 211, 4):
        for e in range(-10, 211, 4):
            disagreements += polygon.contains(*_geo(n + 0.5, e + 0.5)) != local.contains(n + 0.5, e + 0.5)
    assert disagreements == 0
    assert polygon.contains(*_geo(40, 150)) and not polygon.contains(*_geo(150, 150))


def test_circle_distance_is_px4s_sphere() -> None:
    """Distances in PX4's projection are great-circle distances on its 6 371 km sphere. Near
    the Zurich home, east distances are 0.30 % shorter than in the WGS-84 local frame (sitl.geo,
    like mavplan's), north ones 0.007 % longer (the ratios of the sphere's radius to the
    ellipsoid's radii of curvature there): a point 111.05 m east of the centre of a 111.05 m
    circle in WGS-84 is 0.33 m inside it for PX4."""
    h = DEFAULT_HOME
    projection = Projection(h.lat_deg, h.lon_deg)
    for n, e in ((100.0, 0.0), (0.0, 100.0), (-300.0, 250.0)):
        lat, lon = _geo(n, e)
        x, y = projection.project(lat, lon)
        assert math.hypot(x, y) == pytest.approx(horizontal_distance_m(h.lat_deg, h.lon_deg, lat, lon), abs=1e-6)
    east = projection.project(*_geo(0.0, 111.05))[1]
    north = projection.project(*_geo(111.05, 0.0))[0]
    a, e2 = 6378137.0, 6.69437999014e-3                      # WGS-84
    s2 = math.sin(math.radians(h.lat_deg)) ** 2
    prime_vertical = a / math.sqrt(1 - e2 * s2) + h.alt_m     # east radius at home's altitude
    meridian = a * (1 - e2) / (1 - e2 * s2) ** 1.5 + h.alt_m
    assert east == pytest.approx(111.05 * 6_371_000.0 / prime_vertical, abs=1e-4)
    assert north == pytest.approx(111.05 * 6_371_000.0 / meridian, abs=1e-4)
    assert 111.05 - east == pytest.approx(0.334, abs=0.001)
    fence = Geofence(Tuning(Px4Params(), PX4_TUNING), PX4_WORDING)
    fence.load([_item(0, CIRCLE_OUT, 111.05, h.lat_deg, h.lon_deg + 0.01)], h, None, lambda *_: None)
    centre = fence.areas[0]
    just_out = h.to_geodetic(*_east_of(centre, 111.05 + 0.2), 0.0)
    assert fence.breach_at(just_out, h).fence         # 0.2 m outside in WGS-84, inside for PX4
    outside = h.to_geodetic(*_east_of(centre, 111.05 + 0.5), 0.0)
    assert not fence.breach_at(outside, h).fence


def _east_of(circle: CircleArea, metres: float) -> tuple[float, float]:
    n, e, _ = DEFAULT_HOME.to_ned(circle.center_lat_deg, circle.center_lon_deg, DEFAULT_HOME.alt_m)
    return n, e + metres


# -- over MAVLink ---------------------------------------------------------------------------

def test_exclusion_circle_holds_at_the_breach_and_offboard_no_longer_moves_it() -> None:
    """Default GF_ACTION (2, Hold): the breach is seen within one 200 ms check, the vehicle
    holds where it breached, ignores the setpoints still streaming, and the action runs once.
    A mode switch by the user takes over without a new failsafe while still inside; leaving
    the circle and entering it again triggers the action again."""
    centre_e, radius = 40.0, 15.0
    # a 20 Hz wall-clock stream is 2.5 setpoints per vehicle second at 8x: give the offboard
    # loss timeout room so a busy machine cannot trigger that failsafe instead
    with _vehicle(params={"COM_OF_LOSS_T": 5.0}) as (ap, wire):
        assert wire.upload(_circle(0.0, centre_e, radius, CIRCLE_OUT), FENCE) == 0
        assert len(ap.geofence.areas) == 1
        _take_off(wire, ap)
        setpoints = _Setpoints(wire.gcs, (0.0, 0.0, -5.0))
        try:
            wait_until(lambda: ap.offboard_signal, 2)
            assert wire.command(176, 129, 6, 0) == 0
            setpoints.position = (0.0, centre_e, -5.0)      # straight through the centre
            wire.wait(lambda: Mode.LOITER.custom_mode in wire.modes, 20)
            wire.wait(lambda: wire.said(FAILSAFE_TEXT) == [CRITICAL], 2)
            assert wire.said(FENCE_TEXT) == [CRITICAL]
            assert wire.geofence_texts() == [FENCE_TEXT, FAILSAFE_TEXT]
            assert wire.modes[-2:] == [Mode.OFFBOARD.custom_mode, Mode.LOITER.custom_mode]
            _, triggers = ap.geofence.breaches[0]
            assert triggers.fence and not triggers.max_altitude and not triggers.max_distance
            # setpoints keep arriving, but the vehicle stays at the hold point, which is where
            # the breach was found: at most one check (0.2 s at ≤ 12 m/s) inside the circle
            settle_until = ap.now_s + 10.0
            wait_until(lambda: ap.now_s > settle_until, 5)
            hold = wire.hold_target()
            depth = radius - _px4_distance_m(ap.home, (hold.x, hold.y), (0.0, centre_e))
            assert 0.0 < depth <= 12.0 * (CHECK_INTERVAL_S + 0.02)
            here = ap.state.position_ned_m
            assert math.hypot(here[0] - hold.x, here[1] - hold.y) < 0.5
            assert ap.mode is Mode.LOITER and ap.offboard_signal
            assert len(ap.geofence.breaches) == 1 and wire.said(FAILSAFE_TEXT) == [CRITICAL]
            # the user takes over (OFFBOARD again) while still inside: no new failsafe
            assert wire.command(176, 129, 6, 0) == 0
            wait_until(lambda: abs(ap.state.position_ned_m[1] - centre_e) < 2.0, 10)
            assert ap.mode is Mode.OFFBOARD and len(ap.geofence.breaches) == 1
            # out of the circle (west), a check there, then into it again: it acts again
            setpoints.position = (0.0, 0.0, -5.0)
            wait_until(lambda: ap.state.position_ned_m[1] < centre_e - radius - 3.0
                       and not ap.geofence.engaged, 10)
            setpoints.position = (0.0, centre_e, -5.0)
            wire.wait(lambda: len(wire.said(FAILSAFE_TEXT)) == 2, 10)
            assert ap.mode is Mode.LOITER and len(ap.geofence.breaches) == 2
        finally:
            setpoints.stop()


def test_inclusion_polygon_return_mode_holds_first_for_com_fail_act_t() -> None:
    """GF_ACTION 3 (Return) with COM_FAIL_ACT_T 2 s: a mission that leaves the inclusion
    polygon goes to Hold with "entering Hold for 2 seconds", then to RTL 2 s later, home."""
    params = {"GF_ACTION": 3, "COM_FAIL_ACT_T": 2.0, "RTL_RETURN_ALT": 10.0}
    with _vehicle(params=params) as (ap, wire):
        square = [(-30.0, -30.0), (-30.0, 30.0), (30.0, 30.0), (30.0, -30.0)]
        assert wire.upload(_polygon(square, POLY_IN), FENCE) == 0
        _fly_mission(wire, ap, _waypoints([(0.0, 0.0, 8.0), (0.0, 20.0, 8.0), (0.0, 60.0, 8.0)]))
        wire.wait(lambda: Mode.RTL.custom_mode in wire.modes, 30)
        hold_text = "Failsafe activated: entering Hold for 2 seconds\t"
        assert wire.geofence_texts() == [FENCE_TEXT, hold_text, FAILSAFE_TEXT]
        assert wire.said(hold_text) == [CRITICAL]
        assert _modes_since_mission(wire) == [Mode.MISSION.custom_mode, Mode.LOITER.custom_mode,
                                              Mode.RTL.custom_mode]
        times = {text: t for t, _, text in ap.statustexts}
        assert times[FAILSAFE_TEXT] - times[hold_text] == pytest.approx(2.0, abs=0.02)
        wait_until(lambda: math.hypot(*ap.state.position_ned_m[:2]) < 1.0, 20)  # back home


def test_warning_only_reports_and_the_mission_goes_on() -> None:
    """GF_ACTION 1: the exclusion circle on the route gives one STATUSTEXT, no mode change."""
    with _vehicle(params={"GF_ACTION": 1}) as (ap, wire):
        assert wire.upload(_circle(0.0, 30.0, 8.0, CIRCLE_OUT), FENCE) == 0
        _fly_mission(wire, ap, _waypoints([(0.0, 0.0, 6.0), (0.0, 60.0, 6.0)]))
        wait_until(lambda: {s for _, s in ap.reached_events} >= {1, 2}, 30)
        assert wire.geofence_texts() == [FENCE_TEXT] and wire.said(FENCE_TEXT) == [CRITICAL]
        assert ap.mode is Mode.MISSION and _modes_since_mission(wire) == [Mode.MISSION.custom_mode]
        assert len(ap.geofence.breaches) == 1


def test_a_flight_that_stays_clear_triggers_nothing() -> None:
    """Exclusion circle and inclusion polygon uploaded; the mission passes 5 m from the
    circle and stays inside the polygon: no message, no mode change, every item reached."""
    with _vehicle() as (ap, wire):
        fence = _circle(15.0, 30.0, 10.0, CIRCLE_OUT)
        fence += _polygon([(-40.0, -40.0), (-40.0, 80.0), (40.0, 80.0), (40.0, -40.0)], POLY_IN)
        assert wire.upload(fence, FENCE) == 0 and len(ap.geofence.areas) == 2
        _fly_mission(wire, ap, _waypoints([(0.0, 0.0, 6.0), (0.0, 60.0, 6.0), (0.0, 0.0, 6.0)]))
        wait_until(lambda: {s for _, s in ap.reached_events} >= {1, 2, 3}, 40)
        assert wire.geofence_texts() == [] and ap.geofence.breaches == []
        assert _modes_since_mission(wire) == [Mode.MISSION.custom_mode] and ap.mode is Mode.MISSION


def test_max_vertical_distance_triggers_above_the_ceiling() -> None:
    """GF_MAX_VER_DIST 12 m, no fence plan: a mission at 20 m holds just above 12 m."""
    with _vehicle(params={"GF_MAX_VER_DIST": 12.0}) as (ap, wire):
        _fly_mission(wire, ap, _waypoints([(0.0, 0.0, 20.0), (10.0, 0.0, 20.0)]))
        wire.wait(lambda: Mode.LOITER.custom_mode in wire.modes, 30)
        wire.wait(lambda: wire.said(FAILSAFE_TEXT), 2)
        assert wire.geofence_texts() == [MAX_ALTITUDE_TEXT, FAILSAFE_TEXT]
        assert wire.said(MAX_ALTITUDE_TEXT) == [CRITICAL]
        _, triggers = ap.geofence.breaches[0]
        assert triggers.max_altitude and not triggers.fence and not triggers.max_distance
        settle_until = ap.now_s + 5.0
        wait_until(lambda: ap.now_s > settle_until, 5)
        hold = wire.hold_target()
        assert 12.0 <= -hold.z <= 12.0 + 3.0 * (CHECK_INTERVAL_S + 0.02)   # climb ≤ 3 m/s
        assert abs(ap.state.position_ned_m[2] - hold.z) < 0.3 and ap.mode is Mode.LOITER


def test_max_horizontal_distance_lands_with_land_action() -> None:
    """GF_MAX_HOR_DIST 25 m, GF_ACTION 5 (Land), no hold delay: lands past 25 m from home."""
    params = {"GF_MAX_HOR_DIST": 25.0, "GF_ACTION": 5, "COM_FAIL_ACT_T": 0.0}
    with _vehicle(params=params) as (ap, wire):
        _fly_mission(wire, ap, _waypoints([(0.0, 0.0, 6.0), (0.0, 60.0, 6.0)]))
        wire.wait(lambda: Mode.LAND.custom_mode in wire.modes, 30)
        wire.wait(lambda: wire.said(FAILSAFE_TEXT), 2)
        assert wire.geofence_texts() == [MAX_DISTANCE_TEXT, FAILSAFE_TEXT]
        wait_until(lambda: not ap.armed, 30)
        assert 25.0 <= math.hypot(*ap.state.position_ned_m[:2]) < 25.0 + 8.0


def test_fences_px4_discards_and_the_arming_check() -> None:
    """An inclusion circle without home is discarded (the upload itself is accepted); while
    flying, an area the vehicle is outside of is discarded too (the 59-character message comes
    in two chunks sharing one id); on the ground inside an exclusion area, arming is refused."""
    with _vehicle() as (ap, wire):
        assert wire.upload(_circle(100.0, 0.0, 20.0, CIRCLE_IN), FENCE) == 0
        wire.wait(lambda: wire.said(NO_HOME_TEXT) == [CRITICAL], 2)
        assert ap.geofence.areas == ()
        _take_off(wire, ap)
        lat, lon = _geo(0.0, 20.0, ap.home)                                      # 20 m east
        assert wire.command(192, -1, 0, 0, math.nan, lat, lon, ap.home.alt_m + 5.0) == 0
        wait_until(lambda: abs(ap.state.position_ned_m[1] - 20.0) < 0.5, 15)
        assert wire.upload(_circle(0.0, 20.0, 5.0, CIRCLE_OUT), FENCE) == 0     # the vehicle is in it
        chunks = wire.wait(lambda: [c for c in wire.chunks if c[2] != 0], 2)
        assert [(sev, seq) for sev, _, _, seq in chunks] == [(CRITICAL, 0), (CRITICAL, 1)]
        assert len({c[2] for c in chunks}) == 1 and len(chunks[0][1]) == 50
        assert wire.said(NO_VEHICLE_TEXT) == [CRITICAL]
        assert ap.geofence.areas == () and ap.mode is Mode.LOITER and ap.geofence.breaches == []
        assert wire.upload(_circle(0.0, 0.0, 30.0, CIRCLE_IN), FENCE) == 0      # contains both: kept
        assert len(ap.geofence.areas) == 1
        assert wire.command(21) == 0
        wait_until(lambda: not ap.armed, 30)
        # landed 20 m east: an exclusion circle around the vehicle (not home) is kept, and
        # arming there is refused with PX4's geofence check text
        assert wire.upload(_circle(0.0, 20.0, 5.0, CIRCLE_OUT), FENCE) == 0
        assert len(ap.geofence.areas) == 1
        assert wire.command(400, 1) == 1                                         # TEMPORARILY_REJECTED
        assert wire.wait(lambda: wire.said(f"Arming denied: {FENCE_TEXT}"), 2) == [4]
        assert not ap.armed


def test_terminate_stops_the_motors_and_none_ignores_the_ceiling() -> None:
    with _vehicle(params={"GF_ACTION": 4, "GF_MAX_VER_DIST": 6.0}) as (ap, wire):
        _take_off(wire, ap, altitude_m=3.0)
        assert wire.command(22, 0, 0, 0, math.nan, math.nan, math.nan, ap.home.alt_m + 10.0) == 0
        wire.wait(lambda: wire.said(FAILSAFE_TEXT) == [CRITICAL], 10)
        assert wire.geofence_texts() == [MAX_ALTITUDE_TEXT, FAILSAFE_TEXT]
        wait_until(lambda: not ap.armed and ap.state.landed, 10)
    with _vehicle(params={"GF_ACTION": 0, "GF_MAX_VER_DIST": 6.0}) as (ap, wire):
        _take_off(wire, ap, altitude_m=10.0)
        assert wire.geofence_texts() == [] and ap.geofence.breaches == [] and ap.armed

"""Geofence: the uploaded fence plan, the maximum distance and height from home, the breach
action, as PX4 (v1.14+, main) does them; ArduCopter's AC_Fence (FENCE_ENABLE, FENCE_TYPE,
FENCE_ACTION, FENCE_RADIUS, FENCE_ALT_MAX) is flown on the same engine through its tuning.

Sources (PX4/PX4-Autopilot):
- src/modules/navigator/geofence.cpp: fence items → areas (`_updateFence`), areas that do not
  contain home, or (flying, an action set) the vehicle, are discarded; `insidePolygon` is PNPOLY
  on raw lat/lon; `insideCircle` projects both points with MapProjection (azimuthal
  equidistant, sphere of 6 371 000 m, reference = the first point it tests: home, on the first
  load) and breaches when dx² + dy² < r² fails; `isCloserThanMaxDistToHome` (haversine
  distance < max) and `isBelowMaxAltitude` (alt − home alt < max), each disabled at 0.
- src/modules/navigator/navigator_main.cpp `geofence_breach_check`: every 200 ms, with a valid
  position; on a breach with a hold action the hold point is the current position ("we no
  longer predict ahead of the vehicle"), and while holding after a breach the triggers only latch.
- src/modules/commander/failsafe/failsafe.cpp `fromGfActParam` and framework.cpp: the action
  runs only while armed, once per breach (an action stays until the breach is over *and* the
  behaviour changed or the vehicle disarmed; a mode switch by the user takes over); Return and
  Land first hold for tuning.failsafe_hold_s (PX4 COM_FAIL_ACT_T); a Return while already
  returning or landing stays a warning.

The action codes (FENCE_*) are PX4's GF_ACTION numbers; each personality maps its own
parameter onto them (sitl.vehicle.flight.tuning "fence_action"). The words are a
personality's (`FenceWording`: sitl.px4.geofence, sitl.ardupilot.copter).

Terminate: PX4 enters flight termination (actuators to their failsafe values, parachute). The
simulator stops the motors by disarming, so HEARTBEAT shows the vehicle disarmed where a real
PX4 would still report it armed in termination.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from sitl.vehicle.geo import Home
from sitl.vehicle.mission import MissionItem

from .behaviour import Behaviour
from .tuning import Tuning

FENCE_NONE, FENCE_WARN, FENCE_HOLD, FENCE_RTL, FENCE_TERMINATE, FENCE_LAND = 0, 1, 2, 3, 4, 5
CHECK_INTERVAL_S = 0.2               # navigator GEOFENCE_CHECK_INTERVAL_US
FLT_EPSILON = 1.1920929e-07          # GF_MAX_* at or below this: disabled (geofence.cpp)
EARTH_RADIUS_M = 6_371_000.0         # PX4 CONSTANTS_RADIUS_OF_EARTH
SEVERITY_CRITICAL = 2
FENCE_RETURN_POINT, POLYGON_INCLUSION, POLYGON_EXCLUSION = 5000, 5001, 5002
CIRCLE_INCLUSION, CIRCLE_EXCLUSION = 5003, 5004

Geodetic = tuple[float, float, float]   # latitude deg, longitude deg, altitude m AMSL


class Projection:
    """PX4's MapProjection: azimuthal equidistant on a 6 371 km sphere around a reference."""

    def __init__(self, lat_deg: float, lon_deg: float) -> None:
        self.lat_rad, self.lon_rad = math.radians(lat_deg), math.radians(lon_deg)
        self._sin_lat, self._cos_lat = math.sin(self.lat_rad), math.cos(self.lat_rad)

    def project(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """(north m, east m) of a point from the reference."""
        lat, d_lon = math.radians(lat_deg), math.radians(lon_deg) - self.lon_rad
        sin_lat, cos_lat, cos_d_lon = math.sin(lat), math.cos(lat), math.cos(d_lon)
        c = math.acos(max(-1.0, min(1.0, self._sin_lat * sin_lat + self._cos_lat * cos_lat * cos_d_lon)))
        k = c / math.sin(c) if c > 0.0 else 1.0
        return (k * (self._cos_lat * sin_lat - self._sin_lat * cos_lat * cos_d_lon) * EARTH_RADIUS_M,
                k * cos_lat * math.sin(d_lon) * EARTH_RADIUS_M)


def horizontal_distance_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Haversine distance on PX4's sphere (get_distance_to_next_waypoint)."""
    lat1, lat2 = math.radians(lat1_deg), math.radians(lat2_deg)
    d_lat, d_lon = lat2 - lat1, math.radians(lon2_deg) - math.radians(lon1_deg)
    a = math.sin(d_lat / 2) ** 2 + math.sin(d_lon / 2) ** 2 * math.cos(lat1) * math.cos(lat2)
    return EARTH_RADIUS_M * 2.0 * math.atan2(math.sqrt(a), math.sqrt(max(0.0, 1.0 - a)))


@dataclass(frozen=True)
class CircleArea:
    """MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION/EXCLUSION: centre (deg) and radius_m (param1)."""

    center_lat_deg: float
    center_lon_deg: float
    radius_m: float
    inclusion: bool


@dataclass(frozen=True)
class PolygonArea:
    """MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION/EXCLUSION: vertices (lat deg, lon deg)."""

    vertices_deg: tuple[tuple[float, float], ...]
    inclusion: bool

    def contains(self, lat_deg: float, lon_deg: float) -> bool:
        """PNPOLY on lat/lon exactly as geofence.cpp `insidePolygon` (boundary and ties
        included). Scaling the axes is affine, so this equals the test in a local
        equirectangular projection."""
        inside = False
        v = self.vertices_deg
        j = len(v) - 1
        for i in range(len(v)):
            (lat_i, lon_i), (lat_j, lon_j) = v[i], v[j]
            if (lon_i >= lon_deg) != (lon_j >= lon_deg) and \
                    lat_deg <= (lat_j - lat_i) * (lon_deg - lon_i) / (lon_j - lon_i) + lat_i:
                inside = not inside
            j = i
        return inside


Area = CircleArea | PolygonArea


def parse_fence(items: Sequence[MissionItem]) -> list[Area]:
    """Areas of a fence plan as geofence.cpp `_updateFence` reads them: a polygon is its
    first item's param1 (rounded) consecutive vertices, a circle one item; return points and
    unknown commands are skipped, a polygon of 0 vertices too; a polygon cut short by the end
    of the plan ends the parsing (PX4's dataman read fails there)."""
    areas: list[Area] = []
    seq = 0
    while seq < len(items):
        item = items[seq]
        if item.command in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION):
            areas.append(CircleArea(item.lat_deg, item.lon_deg, float(item.param1),
                                    item.command == CIRCLE_INCLUSION))
            seq += 1
        elif item.command in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
            count = int(item.param1 + 0.5) if math.isfinite(item.param1) and item.param1 > 0 else 0
            if count == 0:
                seq += 1
                continue
            if seq + count > len(items):
                break
            vertices = tuple((it.lat_deg, it.lon_deg) for it in items[seq:seq + count])
            areas.append(PolygonArea(vertices, item.command == POLYGON_INCLUSION))
            seq += count
        else:
            seq += 1
    return areas


@dataclass(frozen=True)
class Breach:
    """Which checks a position fails (geofence_result_s *_triggered)."""

    max_distance: bool = False
    max_altitude: bool = False
    fence: bool = False

    def __bool__(self) -> bool:
        return self.max_distance or self.max_altitude or self.fence

    def __or__(self, other: Breach) -> Breach:
        return Breach(self.max_distance or other.max_distance, self.max_altitude or other.max_altitude,
                      self.fence or other.fence)


@dataclass(frozen=True)
class FenceWording:
    """What the vehicle says about its fence. `breach_lines(triggers, landed)`: the (severity,
    text) lines for a new set of triggers; `arming_text(triggers)`: the arming refusal ("" =
    none); `failsafe_text`: said when an action engages; `hold_first_text(seconds)`: said when
    a return or land first holds; `no_home_text`, `no_vehicle_text`: said when an uploaded area
    excludes home or the flying vehicle (None: nothing)."""

    breach_lines: Callable[[Breach, bool], list[tuple[int, str]]]
    arming_text: Callable[[Breach], str]
    failsafe_text: str | None = None
    hold_first_text: Callable[[int], str] | None = None
    no_home_text: str | None = None
    no_vehicle_text: str | None = None


class FenceVehicle(Protocol):
    """What the geofence reads from, and asks of, the vehicle (sitl.vehicle.flight.multicopter)."""

    armed: bool
    behaviour: Behaviour
    home: Home

    @property
    def now_s(self) -> float: ...
    @property
    def gps_fix(self) -> bool: ...
    @property
    def geodetic(self) -> Geodetic: ...
    @property
    def state(self): ...  # noqa: ANN201 (sitl.core VehicleState)
    def statustext(self, severity: int, text: str) -> None: ...
    def hold_at(self, position: tuple[float, float, float], yaw: float,
                speed_m_s: float | None = None) -> None: ...
    def enter(self, behaviour: Behaviour) -> None: ...
    def disarm(self, reason: str = "") -> None: ...


class Geofence:
    """The vehicle's fence areas and breach state; `update(ap)` runs every control tick."""

    def __init__(self, tuning: Tuning, wording: FenceWording) -> None:
        self.tuning = tuning
        self.wording = wording
        self.areas: tuple[Area, ...] = ()
        self.breaches: list[tuple[float, Breach]] = []   # (vehicle s, triggers) at each action
        self._projection: Projection | None = None
        self._next_check_s = 0.0
        self._triggers = Breach()
        self._failsafe_mode: Behaviour | None = None   # what the engaged action put the vehicle in
        self._engaged = False                     # an action runs and has not cleared yet
        self._taken_over = False                  # the mode changed since it engaged
        self._hold_after_breach = False           # FENCE_HOLD: triggers only latch
        self._delayed: tuple[Behaviour, float] | None = None   # (behaviour, vehicle s) after the hold

    # -- parameters and state ------------------------------------------------------------
    @property
    def engaged(self) -> bool:
        """A breach action ran (or a warning was given) and has not cleared yet."""
        return self._engaged

    @property
    def action(self) -> int:
        """The action (FENCE_*); a value PX4 does not know is a warning (fromGfActParam default)."""
        value = self.tuning.fence_action
        return value if FENCE_NONE <= value <= FENCE_LAND else FENCE_WARN

    # -- geometry --------------------------------------------------------------------------
    def _inside_circle(self, area: CircleArea, lat_deg: float, lon_deg: float) -> bool:
        if self._projection is None:   # PX4 initialises its reference at the first test
            self._projection = Projection(lat_deg, lon_deg)
        x1, y1 = self._projection.project(lat_deg, lon_deg)
        x2, y2 = self._projection.project(area.center_lat_deg, area.center_lon_deg)
        return (x1 - x2) ** 2 + (y1 - y2) ** 2 < area.radius_m * area.radius_m

    def passes(self, area: Area, lat_deg: float, lon_deg: float) -> bool:
        """True where `area` allows the point (inside an inclusion, outside an exclusion)."""
        inside = (self._inside_circle(area, lat_deg, lon_deg) if isinstance(area, CircleArea)
                  else area.contains(lat_deg, lon_deg))
        return inside == area.inclusion

    def breach_at(self, position: Geodetic, home: Home) -> Breach:
        """The checks `position` (lat deg, lon deg, alt m AMSL) fails."""
        lat, lon, alt = position
        max_hor, max_ver = self.tuning.fence_max_horizontal_m, self.tuning.fence_max_vertical_m
        return Breach(
            max_distance=max_hor > FLT_EPSILON and not horizontal_distance_m(
                lat, lon, home.lat_deg, home.lon_deg) < max_hor,
            max_altitude=max_ver > FLT_EPSILON and not alt - home.alt_m < max_ver,
            fence=not all(self.passes(a, lat, lon) for a in self.areas))

    # -- fence plan ------------------------------------------------------------------------
    def load(self, items: Sequence[MissionItem], home: Home, flying_at: Geodetic | None,
             statustext: Callable[[int, str], None]) -> None:
        """Take a new fence plan; areas that exclude home, or (flying_at given and an action
        set) the vehicle, are dropped with the personality's message. The upload itself was
        accepted."""
        kept = []
        for area in parse_fence(items):
            if not self.passes(area, home.lat_deg, home.lon_deg):
                self._say(statustext, self.wording.no_home_text)
            elif flying_at is not None and self.action != FENCE_NONE and \
                    not self.passes(area, flying_at[0], flying_at[1]):
                self._say(statustext, self.wording.no_vehicle_text)
            else:
                kept.append(area)
        self.areas = tuple(kept)

    def arming_refusal(self, position: Geodetic, home: Home) -> str:
        """Why the arming check refuses, in the personality's words ("" = no objection)."""
        if self.action == FENCE_NONE:
            return ""
        triggers = self.breach_at(position, home)
        return self.wording.arming_text(triggers) if triggers else ""

    @staticmethod
    def _say(statustext: Callable[[int, str], None], text: str | None) -> None:
        if text is not None:
            statustext(SEVERITY_CRITICAL, text)

    # -- in flight -------------------------------------------------------------------------
    def update(self, ap: FenceVehicle) -> None:
        """Check every CHECK_INTERVAL_S of vehicle time and act on a breach."""
        now = ap.now_s
        if not ap.armed or self._failsafe_mode is not None:   # (else nothing to follow)
            self._follow_modes(ap)
        if self._delayed is not None and now >= self._delayed[1] - 1e-9:
            behaviour, self._delayed = self._delayed[0], None
            self._enter(ap, behaviour)
        if now + 1e-9 < self._next_check_s:
            return
        self._next_check_s = now + CHECK_INTERVAL_S
        if not ap.gps_fix or self.action == FENCE_NONE:
            self._triggers = Breach()
            return
        triggers = self.breach_at(ap.geodetic, ap.home)
        if self._hold_after_breach:
            triggers = triggers | self._triggers
        if triggers and triggers != self._triggers:
            for severity, text in self.wording.breach_lines(triggers, ap.state.landed):
                ap.statustext(severity, text)
        self._triggers = triggers
        if not ap.armed:   # the failsafe acts only while armed (framework.cpp)
            return
        if triggers and not self._engaged:
            self._engage(ap, triggers)
        elif not triggers and self._engaged and self._taken_over:
            self._release()   # breach over and the mode changed: the next breach acts again

    def _follow_modes(self, ap: FenceVehicle) -> None:
        """A behaviour the failsafe did not choose is the user taking over (allowed for Hold, RTL
        and Land); it cancels a pending delayed action."""
        if not ap.armed:
            self._release()
        elif self._failsafe_mode is not None and ap.behaviour is not self._failsafe_mode:
            self._taken_over, self._hold_after_breach, self._delayed = True, False, None
            self._failsafe_mode = None

    def _release(self) -> None:
        self._engaged = self._taken_over = self._hold_after_breach = False
        self._failsafe_mode, self._delayed = None, None

    def _engage(self, ap: FenceVehicle, triggers: Breach) -> None:
        action = self.action
        self._engaged = True
        self._taken_over = action == FENCE_WARN   # a warning clears with the breach
        self.breaches.append((ap.now_s, triggers))
        if action == FENCE_WARN:
            return
        if action == FENCE_HOLD:
            self._say_failsafe(ap)
            ap.hold_at(ap.state.position_ned_m, math.nan)
            self._failsafe_mode, self._hold_after_breach = Behaviour.HOLD, True
            return
        if action == FENCE_TERMINATE:
            self._say_failsafe(ap)
            ap.disarm()
            return
        target = Behaviour.RTL if action == FENCE_RTL else Behaviour.LAND
        if target is Behaviour.RTL and ap.behaviour in (Behaviour.RTL, Behaviour.LAND):
            self._taken_over = True   # already returning or landing: only a warning
            return
        delay_s = self.tuning.failsafe_hold_s
        if delay_s > 0.1:
            if self.wording.hold_first_text is not None:
                ap.statustext(SEVERITY_CRITICAL, self.wording.hold_first_text(int(delay_s + 0.5)))
            ap.enter(Behaviour.HOLD)
            self._failsafe_mode, self._delayed = Behaviour.HOLD, (target, ap.now_s + delay_s)
        else:
            self._enter(ap, target)

    def _say_failsafe(self, ap: FenceVehicle) -> None:
        if self.wording.failsafe_text is not None:
            ap.statustext(SEVERITY_CRITICAL, self.wording.failsafe_text)

    def _enter(self, ap: FenceVehicle, behaviour: Behaviour) -> None:
        self._say_failsafe(ap)
        if ap.behaviour is not behaviour:
            ap.enter(behaviour)
        self._failsafe_mode = behaviour

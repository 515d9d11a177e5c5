"""Geofence of the simulated PX4: the uploaded fence plan, the GF_MAX_* cylinder, the breach
action and its messages, as PX4 (v1.14+, main) does them.

Sources (PX4/PX4-Autopilot):
- src/modules/navigator/geofence.cpp: fence items → areas (`_updateFence`), areas that do not
  contain home, or (flying, GF_ACTION ≠ 0) the vehicle, are discarded with "Geofence invalid,
  doesn't contain Home position" / "... current vehicle position"; `insidePolygon` is PNPOLY
  on raw lat/lon; `insideCircle` projects both points with MapProjection (azimuthal
  equidistant, sphere of 6 371 000 m, reference = the first point it tests: home, on the first
  load) and breaches when dx² + dy² < r² fails; `isCloserThanMaxDistToHome` (haversine
  distance < GF_MAX_HOR_DIST) and `isBelowMaxAltitude` (alt − home alt < GF_MAX_VER_DIST),
  each disabled at 0.
- src/modules/navigator/geofence_params.yaml: GF_ACTION 0 None, 1 Warning, 2 Hold mode,
  3 Return mode, 4 Terminate, 5 Land mode, default 2; GF_MAX_HOR_DIST / GF_MAX_VER_DIST
  metres from home, default 0 = disabled.
- src/modules/navigator/navigator_main.cpp `geofence_breach_check`: every 200 ms, with a valid
  position; on a breach with GF_ACTION 2 the hold point is the current position ("we no longer
  predict ahead of the vehicle"), and while holding after a breach the triggers only latch.
- src/modules/commander/HealthAndArmingChecks/checks/geofenceCheck.cpp: while GF_ACTION ≠ 0 a
  breach is an arming failure and is reported (MAV_SEVERITY_CRITICAL) as "Geofence: exceeding
  maximum distance to Home", "Geofence: exceeding maximum altitude above Home" or "Geofence:
  approaching or outside geofence" whenever the set of triggers changes.
- src/modules/commander/failsafe/failsafe.cpp `fromGfActParam` and framework.cpp: the action
  runs only while armed, once per breach (an action stays until the breach is over *and* the
  mode changed or the vehicle disarmed; a mode switch by the user takes over); Hold, RTL and
  Land send "Failsafe activated\\t" (critical; the tab marks text also sent as an event);
  Return and Land first hold for COM_FAIL_ACT_T s (default 5) with "Failsafe activated:
  entering Hold for N seconds\\t"; a Return while already returning or landing stays a warning;
  Warning sends only the health report above.

The words are a personality's (`FenceWording`): PX4_WORDING above; ArduPilot's Copter says
"Fence Breached" (ArduCopter/fence.cpp, MAV_SEVERITY_NOTICE) and nothing on the action.

Terminate: PX4 enters flight termination (actuators to their failsafe values, parachute). The
simulator stops the motors by disarming, so HEARTBEAT shows the vehicle disarmed where a real
PX4 would still report it armed in termination.

Leaving OFFBOARD for the failsafe mode means the ground station's setpoints no longer move the
vehicle (the autopilot ignores them outside OFFBOARD) until it switches back.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from .geo import Home
from .mission import MissionItem
from .modes import Mode
from .px4_params import ParamTable

GF_NONE, GF_WARN, GF_HOLD, GF_RTL, GF_TERMINATE, GF_LAND = 0, 1, 2, 3, 4, 5
CHECK_INTERVAL_S = 0.2               # navigator GEOFENCE_CHECK_INTERVAL_US
FLT_EPSILON = 1.1920929e-07          # GF_MAX_* at or below this: disabled (geofence.cpp)
EARTH_RADIUS_M = 6_371_000.0         # PX4 CONSTANTS_RADIUS_OF_EARTH
SEVERITY_CRITICAL = 2
FENCE_RETURN_POINT, POLYGON_INCLUSION, POLYGON_EXCLUSION = 5000, 5001, 5002
CIRCLE_INCLUSION, CIRCLE_EXCLUSION = 5003, 5004

MAX_DISTANCE_TEXT = "Geofence: exceeding maximum distance to Home"
MAX_ALTITUDE_TEXT = "Geofence: exceeding maximum altitude above Home"
FENCE_TEXT = "Geofence: approaching or outside geofence"
FAILSAFE_TEXT = "Failsafe activated\t"
NO_HOME_TEXT = "Geofence invalid, doesn't contain Home position\t"
NO_VEHICLE_TEXT = "Geofence invalid, doesn't contain current vehicle position\t"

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

    @property
    def messages(self) -> list[str]:
        """The health report's lines, in geofenceCheck.cpp's order."""
        return [text for flag, text in ((self.max_distance, MAX_DISTANCE_TEXT),
                                        (self.max_altitude, MAX_ALTITUDE_TEXT),
                                        (self.fence, FENCE_TEXT)) if flag]


@dataclass(frozen=True)
class FenceWording:
    """What the vehicle says: `breach_lines(triggers, landed)` gives the (severity, text) lines
    for a new set of triggers; `failsafe_text` is said when an action engages (None: nothing)."""

    breach_lines: Callable[[Breach, bool], list[tuple[int, str]]]
    failsafe_text: str | None


PX4_WORDING = FenceWording(
    breach_lines=lambda triggers, landed: [(SEVERITY_CRITICAL, t) for t in triggers.messages],
    failsafe_text=FAILSAFE_TEXT)


class FenceVehicle(Protocol):
    """What the geofence reads from, and asks of, the autopilot (sitl.autopilot.Autopilot)."""

    armed: bool
    mode: Mode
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
    def set_mode(self, mode: Mode) -> None: ...
    def disarm(self, reason: str = "") -> None: ...


class Geofence:
    """The vehicle's fence areas and breach state; `update(ap)` runs every control tick."""

    def __init__(self, params: ParamTable, wording: FenceWording = PX4_WORDING) -> None:
        self.params = params
        self.wording = wording
        self.areas: tuple[Area, ...] = ()
        self.breaches: list[tuple[float, Breach]] = []   # (vehicle s, triggers) at each action
        self._projection: Projection | None = None
        self._next_check_s = 0.0
        self._triggers = Breach()
        self._failsafe_mode: Mode | None = None   # mode the engaged action put the vehicle in
        self._engaged = False                     # an action runs and has not cleared yet
        self._taken_over = False                  # the mode changed since it engaged
        self._hold_after_breach = False           # GF_ACTION 2 hold: triggers only latch
        self._delayed: tuple[Mode, float] | None = None   # (mode, vehicle s) after the hold

    # -- parameters and state ------------------------------------------------------------
    @property
    def engaged(self) -> bool:
        """A breach action ran (or a warning was given) and has not cleared yet."""
        return self._engaged

    @property
    def action(self) -> int:
        """GF_ACTION; a value PX4 does not know is a warning (fromGfActParam default)."""
        value = int(self.params["GF_ACTION"])
        return value if GF_NONE <= value <= GF_LAND else GF_WARN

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
        max_hor, max_ver = self.params["GF_MAX_HOR_DIST"], self.params["GF_MAX_VER_DIST"]
        return Breach(
            max_distance=max_hor > FLT_EPSILON and not horizontal_distance_m(
                lat, lon, home.lat_deg, home.lon_deg) < max_hor,
            max_altitude=max_ver > FLT_EPSILON and not alt - home.alt_m < max_ver,
            fence=not all(self.passes(a, lat, lon) for a in self.areas))

    # -- fence plan ------------------------------------------------------------------------
    def load(self, items: Sequence[MissionItem], home: Home, flying_at: Geodetic | None,
             statustext: Callable[[int, str], None]) -> None:
        """Take a new fence plan; areas that exclude home, or (flying_at given and GF_ACTION
        ≠ 0) the vehicle, are dropped with PX4's message. The upload itself was accepted."""
        kept = []
        for area in parse_fence(items):
            if not self.passes(area, home.lat_deg, home.lon_deg):
                statustext(SEVERITY_CRITICAL, NO_HOME_TEXT)
            elif flying_at is not None and self.action != GF_NONE and \
                    not self.passes(area, flying_at[0], flying_at[1]):
                statustext(SEVERITY_CRITICAL, NO_VEHICLE_TEXT)
            else:
                kept.append(area)
        self.areas = tuple(kept)

    def arming_refusal(self, position: Geodetic, home: Home) -> str:
        """Why PX4's arming check refuses ("" = no objection)."""
        if self.action == GF_NONE:
            return ""
        messages = self.breach_at(position, home).messages
        return messages[0] if messages else ""

    # -- in flight -------------------------------------------------------------------------
    def update(self, ap: FenceVehicle) -> None:
        """Check every CHECK_INTERVAL_S of vehicle time and act on a breach."""
        now = ap.now_s
        self._follow_modes(ap)
        if self._delayed is not None and now >= self._delayed[1] - 1e-9:
            mode, self._delayed = self._delayed[0], None
            self._enter(ap, mode)
        if now + 1e-9 < self._next_check_s:
            return
        self._next_check_s = now + CHECK_INTERVAL_S
        if not ap.gps_fix or self.action == GF_NONE:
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
        """A mode the failsafe did not choose is the user taking over (allowed for Hold, RTL
        and Land); it cancels a pending delayed action."""
        if not ap.armed:
            self._release()
        elif self._failsafe_mode is not None and ap.mode is not self._failsafe_mode:
            self._taken_over, self._hold_after_breach, self._delayed = True, False, None
            self._failsafe_mode = None

    def _release(self) -> None:
        self._engaged = self._taken_over = self._hold_after_breach = False
        self._failsafe_mode, self._delayed = None, None

    def _engage(self, ap: FenceVehicle, triggers: Breach) -> None:
        action = self.action
        self._engaged = True
        self._taken_over = action == GF_WARN   # a warning clears with the breach
        self.breaches.append((ap.now_s, triggers))
        if action == GF_WARN:
            return
        if action == GF_HOLD:
            self._say_failsafe(ap)
            ap.hold_at(ap.state.position_ned_m, math.nan)
            self._failsafe_mode, self._hold_after_breach = Mode.LOITER, True
            return
        if action == GF_TERMINATE:
            self._say_failsafe(ap)
            ap.disarm()
            return
        target = Mode.RTL if action == GF_RTL else Mode.LAND
        if target is Mode.RTL and ap.mode in (Mode.RTL, Mode.LAND):
            self._taken_over = True   # already returning or landing: only a warning
            return
        delay_s = self.params.get("COM_FAIL_ACT_T", 0.0)
        if delay_s > 0.1:
            ap.statustext(SEVERITY_CRITICAL,
                          f"Failsafe activated: entering Hold for {int(delay_s + 0.5)} seconds\t")
            ap.set_mode(Mode.LOITER)
            self._failsafe_mode, self._delayed = Mode.LOITER, (target, ap.now_s + delay_s)
        else:
            self._enter(ap, target)

    def _say_failsafe(self, ap: FenceVehicle) -> None:
        if self.wording.failsafe_text is not None:
            ap.statustext(SEVERITY_CRITICAL, self.wording.failsafe_text)

    def _enter(self, ap: FenceVehicle, mode: Mode) -> None:
        self._say_failsafe(ap)
        if ap.mode is not mode:
            ap.set_mode(mode)
        self._failsafe_mode = mode

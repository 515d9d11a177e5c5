"""The flight tuning the shared behaviours read, in SI units under neutral names.

Each personality keeps its parameters in its own names and units (PX4 MPC_XY_CRUISE in m/s,
ArduPilot WPNAV_SPEED in cm/s) and declares one `TuningSources` table: for every key of
`KEYS`, how to compute the value from its parameter store. `Tuning` follows the store: a
value is computed once and kept until a parameter changes (ParamStore.version moves), so a
PARAM_SET takes effect at the next control period; a table that misses a key is refused when
the vehicle is built.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

# Neutral key → what it is (unit in the name).
KEYS: dict[str, str] = {
    "cruise_speed_m_s": "horizontal speed of a leg or hold",
    "max_horizontal_speed_m_s": "horizontal speed limit of followed targets",
    "up_speed_m_s": "climb rate limit",
    "down_speed_m_s": "descent rate limit",
    "takeoff_speed_m_s": "take-off climb rate",
    "land_speed_m_s": "final descent rate",
    "horizontal_accel_m_s2": "braking deceleration of a stop",
    "tilt_max_deg": "tilt limit",
    "acceptance_radius_m": "default horizontal waypoint acceptance radius",
    "altitude_acceptance_m": "vertical waypoint acceptance",
    "takeoff_alt_m": "default take-off height above home",
    "rtl_alt_m": "minimum return altitude above home",
    "disarm_landed_s": "auto-disarm delay after a landing (0 = never)",
    "disarm_preflight_s": "auto-disarm delay when armed and never flown (0 = never)",
    "fence_action": "sitl.vehicle.flight.geofence action code (FENCE_*)",
    "fence_max_horizontal_m": "maximum distance from home (0 = off)",
    "fence_max_vertical_m": "maximum height above home (0 = off)",
    "failsafe_hold_s": "hold before a fence return or land (0 = act at once)",
    "battery_capacity_mah": "battery capacity",
}

TuningSources = Mapping[str, Callable[[Any], float]]


class Tuning:
    """SI view of a personality's parameters: `tuning.cruise_speed_m_s` and so on (KEYS)."""

    def __init__(self, params: Any, sources: TuningSources) -> None:
        missing = sorted(set(KEYS) - set(sources))
        unknown = sorted(set(sources) - set(KEYS))
        if missing or unknown:
            raise ValueError(f"tuning table: missing {missing}, unknown {unknown}")
        self._params = params
        self._sources = sources
        # key → value, computed on first use since the store last changed (read several
        # times per control period); a store without a version is read live
        self._values: dict[str, float] = {}
        self._version: int | None = None
        self._cached = hasattr(params, "version")

    @property
    def version(self) -> int | None:
        """Moves whenever a value may have changed (the store's version; None: read live)."""
        return self._params.version if self._cached else None

    def value(self, key: str) -> float:
        """The current value of `key` (one of KEYS)."""
        params = self._params
        if not self._cached:
            return float(self._sources[key](params))
        version = params.version
        if version != self._version:
            self._values, self._version = {}, version
        values = self._values
        if key in values:
            return values[key]
        value = values[key] = float(self._sources[key](params))
        return value

    @property
    def cruise_speed_m_s(self) -> float:
        return self.value("cruise_speed_m_s")

    @property
    def max_horizontal_speed_m_s(self) -> float:
        return self.value("max_horizontal_speed_m_s")

    @property
    def up_speed_m_s(self) -> float:
        return self.value("up_speed_m_s")

    @property
    def down_speed_m_s(self) -> float:
        return self.value("down_speed_m_s")

    @property
    def takeoff_speed_m_s(self) -> float:
        return self.value("takeoff_speed_m_s")

    @property
    def land_speed_m_s(self) -> float:
        return self.value("land_speed_m_s")

    @property
    def horizontal_accel_m_s2(self) -> float:
        return self.value("horizontal_accel_m_s2")

    @property
    def tilt_max_deg(self) -> float:
        return self.value("tilt_max_deg")

    @property
    def acceptance_radius_m(self) -> float:
        return self.value("acceptance_radius_m")

    @property
    def altitude_acceptance_m(self) -> float:
        return self.value("altitude_acceptance_m")

    @property
    def takeoff_alt_m(self) -> float:
        return self.value("takeoff_alt_m")

    @property
    def rtl_alt_m(self) -> float:
        return self.value("rtl_alt_m")

    @property
    def disarm_landed_s(self) -> float:
        return self.value("disarm_landed_s")

    @property
    def disarm_preflight_s(self) -> float:
        return self.value("disarm_preflight_s")

    @property
    def fence_action(self) -> int:
        return int(self.value("fence_action"))

    @property
    def fence_max_horizontal_m(self) -> float:
        return self.value("fence_max_horizontal_m")

    @property
    def fence_max_vertical_m(self) -> float:
        return self.value("fence_max_vertical_m")

    @property
    def failsafe_hold_s(self) -> float:
        return self.value("failsafe_hold_s")

    @property
    def battery_capacity_mah(self) -> float:
        return self.value("battery_capacity_mah")

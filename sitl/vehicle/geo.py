"""Local NED frame at home ↔ WGS-84 geodetic, the one place the autopilot converts.

Plain-float ECEF maths (the telemetry loop calls it tens of times per simulated second;
pymap3d gives the same numbers, see the tests, but costs ~90 µs a call in scalar use).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

_A = 6378137.0                 # WGS-84 semi-major axis [m]
_F = 1.0 / 298.257223563
_E2 = _F * (2.0 - _F)          # first eccentricity squared
_B = _A * (1.0 - _F)
_EP2 = (_A * _A - _B * _B) / (_B * _B)


def geodetic_to_ecef(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    s, c = math.sin(lat), math.cos(lat)
    n = _A / math.sqrt(1.0 - _E2 * s * s)
    return ((n + alt_m) * c * math.cos(lon), (n + alt_m) * c * math.sin(lon), (n * (1.0 - _E2) + alt_m) * s)


def ecef_to_geodetic(x: float, y: float, z: float) -> tuple[float, float, float]:
    """Bowring's method with two refinements (sub-millimetre near the Earth's surface)."""
    lon = math.atan2(y, x)
    p = math.hypot(x, y)
    lat = math.atan2(z, p * (1.0 - _E2))
    for _ in range(3):
        s = math.sin(lat)
        n = _A / math.sqrt(1.0 - _E2 * s * s)
        alt = p / math.cos(lat) - n if abs(lat) < 1.3 else z / s - n * (1.0 - _E2)
        lat = math.atan2(z, p * (1.0 - _E2 * n / (n + alt)))
    s = math.sin(lat)
    n = _A / math.sqrt(1.0 - _E2 * s * s)
    alt = p / math.cos(lat) - n if abs(lat) < 1.3 else z / s - n * (1.0 - _E2)
    return math.degrees(lat), math.degrees(lon), alt


@dataclass(frozen=True)
class Home:
    """Home (origin of local NED): latitude/longitude in degrees, altitude AMSL in metres."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    _basis: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        lat, lon = math.radians(self.lat_deg), math.radians(self.lon_deg)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        north = (-sl * co, -sl * so, cl)
        east = (-so, co, 0.0)
        down = (-cl * co, -cl * so, -sl)
        object.__setattr__(self, "_basis", (geodetic_to_ecef(self.lat_deg, self.lon_deg, self.alt_m),
                                            north, east, down))

    def to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> tuple[float, float, float]:
        origin, n, e, d = self._basis
        x, y, z = geodetic_to_ecef(lat_deg, lon_deg, alt_amsl_m)
        dx, dy, dz = x - origin[0], y - origin[1], z - origin[2]
        return (n[0] * dx + n[1] * dy + n[2] * dz, e[0] * dx + e[1] * dy + e[2] * dz,
                d[0] * dx + d[1] * dy + d[2] * dz)

    def to_geodetic(self, north_m: float, east_m: float, down_m: float) -> tuple[float, float, float]:
        origin, n, e, d = self._basis
        return ecef_to_geodetic(origin[0] + n[0] * north_m + e[0] * east_m + d[0] * down_m,
                                origin[1] + n[1] * north_m + e[1] * east_m + d[1] * down_m,
                                origin[2] + n[2] * north_m + e[2] * east_m + d[2] * down_m)


def parse_home(text: str) -> Home:
    """Parse "LAT,LON,ALT" (degrees, degrees, metres AMSL); raises ValueError with the reason."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise ValueError(f"--home must be LAT,LON,ALT, got {text[:80]!r}")
    try:
        lat, lon, alt = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"--home must be three numbers LAT,LON,ALT, got {text[:80]!r}") from None
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0 and -500.0 < alt < 10000.0):
        raise ValueError(f"--home out of range: {text[:80]!r}")
    return Home(lat, lon, alt)

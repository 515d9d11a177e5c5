"""Local NED frame at home ↔ WGS-84 geodetic (pymap3d), the one place the autopilot converts."""

from __future__ import annotations

from dataclasses import dataclass

import pymap3d


@dataclass(frozen=True)
class Home:
    """Home (origin of local NED): latitude/longitude in degrees, altitude AMSL in metres."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> tuple[float, float, float]:
        n, e, d = pymap3d.geodetic2ned(lat_deg, lon_deg, alt_amsl_m, self.lat_deg, self.lon_deg, self.alt_m)
        return float(n), float(e), float(d)

    def to_geodetic(self, north_m: float, east_m: float, down_m: float) -> tuple[float, float, float]:
        lat, lon, alt = pymap3d.ned2geodetic(north_m, east_m, down_m, self.lat_deg, self.lon_deg, self.alt_m)
        return float(lat), float(lon), float(alt)


def parse_home(text: str) -> Home:
    """Parse "LAT,LON,ALT" (degrees, degrees, metres AMSL); raises ValueError with the reason."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise ValueError(f"--home must be LAT,LON,ALT, got {text!r}")
    lat, lon, alt = (float(p) for p in parts)
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0 and -500.0 < alt < 10000.0):
        raise ValueError(f"--home out of range: {text!r}")
    return Home(lat, lon, alt)

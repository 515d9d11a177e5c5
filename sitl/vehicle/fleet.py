"""Several simulated vehicles on one set of endpoints: their ids, homes and seeds, and the
routing of incoming messages to them.

Vehicle `index` (0-based) has system id `first_sysid + index`, a home `index × spacing_m`
east of the first one (same altitude AMSL), and its own turbulence seed. Every vehicle's
packets go out on every link; an incoming message goes to the vehicle named by its
`target_system`, to all of them when that is 0 or the message has no target (a ground
station's HEARTBEAT), and to none when it names a system that is not in the fleet.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from typing import Any, Protocol

from .geo import Home

MAX_VEHICLES = 64
DEFAULT_SPACING_M = 5.0
MAX_SPACING_M = 1000.0
VEHICLE_COMPONENT = 1        # MAV_COMP_ID_AUTOPILOT1: every simulated vehicle's component


class Routable(Protocol):
    sysid: int


def check_fleet(first_sysid: int, vehicles: int, spacing_m: float) -> None:
    """Raise ValueError with a one-line reason when the fleet's shape is out of range."""
    if not (isinstance(vehicles, int) and 1 <= vehicles <= MAX_VEHICLES):
        raise ValueError(f"--vehicles must be a whole number within 1..{MAX_VEHICLES}, not {vehicles!r}")
    if first_sysid + vehicles - 1 > 254:
        raise ValueError(f"--sysid {first_sysid} with --vehicles {vehicles} needs system ids up to "
                         f"{first_sysid + vehicles - 1}, above 254")
    if not (0.0 < spacing_m <= MAX_SPACING_M):   # NaN fails too; 0 m stacks the fleet: a collision
        raise ValueError(f"--spacing must be a finite number of metres within (0, {MAX_SPACING_M:g}], "
                         f"not {spacing_m!r}")


def vehicle_home(home: Home, index: int, spacing_m: float) -> Home:
    """Home of vehicle `index`: `index × spacing_m` metres east of `home` in home's local NED
    (tangent-plane) frame, at home's altitude AMSL: the ground does not rise with the plane, so
    the point drops along its vertical, which at 10 km brings it 1.2 cm nearer (d³/2R²)."""
    if index == 0:
        return home
    lat_deg, lon_deg, _ = home.to_geodetic(0.0, index * spacing_m, 0.0)
    return Home(lat_deg, lon_deg, home.alt_m)


def vehicle_seed(seed: int, index: int) -> int:
    """Turbulence seed of vehicle `index`: the first keeps `seed` (a one-vehicle run is
    unchanged); the others get 32 bits of SHA-256 of (seed, index): reproducible, and unlike
    seed + index, a neighbouring --seed does not give the same turbulence shifted by one vehicle."""
    if index == 0:
        return seed
    digest = hashlib.sha256(f"sitl-vehicle-seed:{seed}:{index}".encode()).digest()
    return int.from_bytes(digest[:4], "little")


class Router:
    """Which vehicles an incoming message is for."""

    def __init__(self, vehicles: Sequence[Routable]) -> None:
        self.vehicles = list(vehicles)
        self._by_sysid = {v.sysid: v for v in self.vehicles}
        self.unrouted = 0     # messages naming a system that is not in the fleet

    def recipients(self, msg: Any, src: tuple[int, int]) -> list[Any]:
        if len(self.vehicles) == 1:
            return self.vehicles      # one vehicle filters for itself, exactly as before
        if src[1] == VEHICLE_COMPONENT and src[0] in self._by_sysid:
            return []                 # a fleet vehicle's own packet reflected back by a shared port
        target = getattr(msg, "target_system", 0)
        if target == 0:
            return self.vehicles
        vehicle = self._by_sysid.get(target)
        if vehicle is None:
            self.unrouted += 1
            return []
        return [vehicle]

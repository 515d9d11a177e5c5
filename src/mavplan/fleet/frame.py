"""One local frame for a fleet: every vehicle's plan moved from its own home's NED frame into
the frame of the fleet's origin (the first vehicle's home).

Down is exact: both frames measure it from a home altitude (`mission.geodesy`: down = home
altitude − altitude), so d_origin = d_vehicle + (origin altitude − home altitude).
North/east: the tangent planes of two homes differ by the offset between them and by a small
rotation (meridian convergence, ~1.4e-4 rad per km east–west at 47° latitude): translating
alone would misplace a point 2 km from a home 1 km away by ~0.4 m. The map used is affine, the
offset of the home plus the Jacobian of the exact conversion at the home (central
differences), so a quintic stays a quintic, exactly. What the affine map leaves out grows with
the square of the distance from home; `residual_m` is that residual measured at the plan's
waypoints and on a 9 × 9 grid over the bounding box of its track, doubled (below 0.1 mm for
homes 1 km apart and tracks within 2 km of them; 0 when the home is the origin), and the
separation certificate subtracts it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavplan.mission.geodesy import geodetic_to_ned, ned_to_geodetic
from mavplan.mission.model import GeodeticPoint

FloatArray = NDArray[np.float64]
_JACOBIAN_STEP_M = 100.0
_GRID = 9
_RESIDUAL_SAFETY = 2.0


@dataclass(frozen=True)
class VehicleFrame:
    """ne_origin = offset_ne + rotation @ ne_vehicle; d_origin = d_vehicle + offset_d.

    offset_ned_m `(3,)`: the vehicle's home in the origin's frame; rotation `(2, 2)`;
    residual_m: bound of what the affine map leaves out over the plan (module docstring)."""

    offset_ned_m: FloatArray
    rotation: FloatArray
    residual_m: float

    def points(self, ned_m: ArrayLike) -> FloatArray:
        """`(M, 3)` points of the vehicle's frame → the origin's frame."""
        p = np.asarray(ned_m, dtype=float).reshape(-1, 3)
        out = p + self.offset_ned_m
        out[:, :2] = p[:, :2] @ self.rotation.T + self.offset_ned_m[:2]
        return out

    def tau_coefficients(self, tau_c: ArrayLike) -> FloatArray:
        """Ascending τ-coefficients `(6, K, 3)` of the vehicle's frame → the origin's frame
        (the linear part on every power, the offset on the constant term)."""
        c = np.array(tau_c, dtype=float, copy=True)
        c[..., :2] = c[..., :2] @ self.rotation.T
        c[0] += self.offset_ned_m
        return c


IDENTITY_FRAME = VehicleFrame(np.zeros(3), np.eye(2), 0.0)


def _exact_ne(north: FloatArray, east: FloatArray, home: GeodeticPoint,
              origin: GeodeticPoint) -> FloatArray:
    lat, lon, _ = ned_to_geodetic(north, east, np.zeros_like(north), home)
    n, e, _ = geodetic_to_ned(lat, lon, np.full_like(north, home.alt_m), origin)
    return np.stack([np.asarray(n, dtype=float), np.asarray(e, dtype=float)], axis=-1)


def vehicle_frame(home: GeodeticPoint, origin: GeodeticPoint, waypoints_ned_m: ArrayLike,
                  box_lo_ne_m: ArrayLike, box_hi_ne_m: ArrayLike) -> VehicleFrame:
    """The map of the frame of `home` into the frame of `origin`, with its residual over the
    plan's waypoints `(M, 3)` and the box [box_lo, box_hi] `(2,)` (north, east) of its track."""
    if home == origin:
        return IDENTITY_FRAME
    zero = np.zeros(1)
    offset = _exact_ne(zero, zero, home, origin)[0]
    step = np.array([_JACOBIAN_STEP_M, -_JACOBIAN_STEP_M])
    along_n = _exact_ne(step, np.zeros(2), home, origin)
    along_e = _exact_ne(np.zeros(2), step, home, origin)
    rotation = np.stack([(along_n[0] - along_n[1]), (along_e[0] - along_e[1])], axis=1) \
        / (2 * _JACOBIAN_STEP_M)
    lo, hi = np.asarray(box_lo_ne_m, dtype=float), np.asarray(box_hi_ne_m, dtype=float)
    grid_n, grid_e = np.meshgrid(np.linspace(lo[0], hi[0], _GRID),
                                 np.linspace(lo[1], hi[1], _GRID))
    wp = np.asarray(waypoints_ned_m, dtype=float).reshape(-1, 3)
    north = np.r_[grid_n.ravel(), wp[:, 0]]
    east = np.r_[grid_e.ravel(), wp[:, 1]]
    exact = _exact_ne(north, east, home, origin)
    affine = np.stack([north, east], axis=1) @ rotation.T + offset
    residual = float(np.hypot(*(exact - affine).T).max())
    offset_ned = np.array([offset[0], offset[1], origin.alt_m - home.alt_m])
    return VehicleFrame(offset_ned, rotation, _RESIDUAL_SAFETY * residual)

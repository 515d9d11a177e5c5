"""Per-segment local inertial frames (paper Fig. 1) and every frame convention conversion.

Segment frames
--------------
Segment k gets a local inertial frame O^(k) X^(k) Y^(k) Z^(k):

* origin at the segment's start point;
* X horizontal, toward the segment's end point (the horizontal projection of the chord:
  the paper's guidance model lives in the horizontal plane, and X must be orthogonal to Y);
* Y vertical up;
* Z = X × Y, completing a right-handed frame (it points to the right of travel:
  X north, Y up gives Z east).

Vertical fallback: a segment whose horizontal chord is shorter than
``max(min_horizontal_m, min_horizontal_ratio · chord length)`` (exactly vertical, within
about 0.06° of vertical with the defaults, or of zero length such as a hold) has no
direction of travel in the horizontal plane. Its X axis takes the heading of the nearest
preceding segment that has one; segments before the first such segment take the heading of
the first one; if no segment has a horizontal extent, X points north. Y stays up in every
case, so the frame is always proper and orthonormal.

Rotations are `(K, 3, 3)` matrices whose columns are the local X, Y, Z axes expressed in
NED, so ``p_ned = origin + R @ p_local`` and ``p_local = R.T @ (p_ned - origin)``.

Conventions
-----------
The planner works in NED (north, east, down) with FRD bodies and quaternions in
(w, x, y, z) order, as MAVLink does. ROS-style consumers use ENU / FLU and (x, y, z, w).
All conversions between these live here, vectorised over leading dimensions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

UP_NED = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class SegmentFrames:
    """Local frames of K segments.

    origins_ned_m: `(K, 3)` segment start points, NED metres.
    rotations_local_to_ned: `(K, 3, 3)`, columns = local X, Y, Z axes in NED.
    headings_rad: `(K,)` heading of X (0 = north, clockwise positive, NED yaw).
    fallback: `(K,)` True where the segment is (near-)vertical and X was inherited.
    """

    origins_ned_m: NDArray[np.float64]
    rotations_local_to_ned: NDArray[np.float64]
    headings_rad: NDArray[np.float64]
    fallback: NDArray[np.bool_]

    def to_local(self, segment: ArrayLike, points_ned_m: ArrayLike) -> NDArray[np.float64]:
        """Points `(..., 3)` NED metres → local coordinates of `segment` (broadcast `(...)`)."""
        k = np.asarray(segment)
        p = np.asarray(points_ned_m, dtype=float) - self.origins_ned_m[k]
        return np.einsum("...ji,...j->...i", self.rotations_local_to_ned[k], p)

    def vectors_to_local(self, segment: ArrayLike, vectors_ned: ArrayLike) -> NDArray[np.float64]:
        """Free vectors `(..., 3)` (velocity, acceleration) NED → local axes of `segment`."""
        k = np.asarray(segment)
        return np.einsum("...ji,...j->...i", self.rotations_local_to_ned[k],
                         np.asarray(vectors_ned, dtype=float))

    def to_ned(self, segment: ArrayLike, points_local: ArrayLike) -> NDArray[np.float64]:
        """Local coordinates `(..., 3)` of `segment` → NED metres."""
        k = np.asarray(segment)
        p = np.asarray(points_local, dtype=float)
        return self.origins_ned_m[k] + np.einsum("...ij,...j->...i",
                                                 self.rotations_local_to_ned[k], p)


def segment_frames(starts_ned_m: ArrayLike, ends_ned_m: ArrayLike, *,
                   min_horizontal_m: float = 1e-6,
                   min_horizontal_ratio: float = 1e-3) -> SegmentFrames:
    """Frames for segments from `starts_ned_m` `(K, 3)` to `ends_ned_m` `(K, 3)` (metres).

    See the module docstring for the axes and the vertical fallback.
    """
    start = np.asarray(starts_ned_m, dtype=float).reshape(-1, 3)
    end = np.asarray(ends_ned_m, dtype=float).reshape(-1, 3)
    if start.shape != end.shape:
        raise ValueError("starts and ends must both be (K, 3)")
    chord = end - start
    horizontal = np.hypot(chord[:, 0], chord[:, 1])
    length = np.linalg.norm(chord, axis=1)
    valid = horizontal > np.maximum(min_horizontal_m, min_horizontal_ratio * length)
    heading = np.arctan2(chord[:, 1], chord[:, 0])
    count = heading.size
    if count and valid.any():
        # Forward-fill from the last valid segment; leading gaps take the first valid one.
        index = np.where(valid, np.arange(count), -1)
        index = np.maximum.accumulate(index)
        index[index < 0] = int(np.argmax(valid))
        heading = heading[index]
    else:
        heading = np.zeros(count)
    return SegmentFrames(origins_ned_m=start, rotations_local_to_ned=heading_rotations(heading),
                         headings_rad=heading, fallback=~valid)


def heading_rotations(headings_rad: ArrayLike) -> NDArray[np.float64]:
    """`(..., 3, 3)` local→NED rotations for X at `headings_rad`, Y up, Z = X × Y."""
    psi = np.asarray(headings_rad, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    zero, one = np.zeros_like(psi), np.ones_like(psi)
    x_axis = np.stack([c, s, zero], axis=-1)
    y_axis = np.stack([zero, zero, -one], axis=-1)
    z_axis = np.stack([-s, c, zero], axis=-1)  # = x_axis × y_axis
    return np.stack([x_axis, y_axis, z_axis], axis=-1)


# --- conventions -------------------------------------------------------------------------

def ned_to_enu(vectors: ArrayLike) -> NDArray[np.float64]:
    """`(..., 3)` NED → ENU (east, north, up). Its own inverse."""
    v = np.asarray(vectors, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


enu_to_ned = ned_to_enu


def frd_to_flu(vectors: ArrayLike) -> NDArray[np.float64]:
    """`(..., 3)` body forward-right-down → forward-left-up. Its own inverse."""
    v = np.asarray(vectors, dtype=float)
    return np.stack([v[..., 0], -v[..., 1], -v[..., 2]], axis=-1)


flu_to_frd = frd_to_flu


def wxyz_to_xyzw(quaternions: ArrayLike) -> NDArray[np.float64]:
    """`(..., 4)` scalar-first (MAVLink, MAVSDK) → scalar-last (ROS, scipy Rotation)."""
    q = np.asarray(quaternions, dtype=float)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def xyzw_to_wxyz(quaternions: ArrayLike) -> NDArray[np.float64]:
    """`(..., 4)` scalar-last → scalar-first."""
    q = np.asarray(quaternions, dtype=float)
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def quaternion_multiply_wxyz(p: ArrayLike, q: ArrayLike) -> NDArray[np.float64]:
    """Hamilton product p ⊗ q of `(..., 4)` (w, x, y, z) quaternions."""
    a, b = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def quaternion_to_matrix_wxyz(quaternions: ArrayLike) -> NDArray[np.float64]:
    """`(..., 4)` unit (w, x, y, z) → `(..., 3, 3)` rotation matrices (body → world)."""
    q = np.asarray(quaternions, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], axis=-2)


_HALF = math.sqrt(0.5)
_NED_TO_ENU_WXYZ = np.array([0.0, _HALF, _HALF, 0.0])  # π about (1, 1, 0)/√2
_FLU_TO_FRD_WXYZ = np.array([0.0, 1.0, 0.0, 0.0])      # π about body x


def attitude_ned_frd_to_enu_flu(quaternions_wxyz: ArrayLike) -> NDArray[np.float64]:
    """Attitude body-FRD→NED (MAVLink) → body-FLU→ENU (ROS), both (w, x, y, z), `(..., 4)`.

    q_enu_flu = q(NED→ENU) ⊗ q_ned_frd ⊗ q(FLU→FRD); w is made non-negative.
    """
    q = quaternion_multiply_wxyz(quaternion_multiply_wxyz(_NED_TO_ENU_WXYZ, quaternions_wxyz),
                                 _FLU_TO_FRD_WXYZ)
    return np.where(q[..., :1] < 0, -q, q)


def attitude_enu_flu_to_ned_frd(quaternions_wxyz: ArrayLike) -> NDArray[np.float64]:
    """Inverse of `attitude_ned_frd_to_enu_flu` (both rotations are involutions)."""
    return attitude_ned_frd_to_enu_flu(quaternions_wxyz)


def yaw_from_quaternion_wxyz(quaternions_wxyz: ArrayLike) -> NDArray[np.float64]:
    """Yaw (rad, ZYX Euler) of body-FRD→NED attitudes `(..., 4)`: 0 = north, clockwise."""
    w, x, y, z = np.moveaxis(np.asarray(quaternions_wxyz, dtype=float), -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_ned_to_enu(yaw_rad: ArrayLike) -> NDArray[np.float64]:
    """Heading (0 = north, clockwise) → ENU yaw (0 = east, counter-clockwise), wrapped."""
    return wrap_angle_rad(0.5 * np.pi - np.asarray(yaw_rad, dtype=float))


yaw_enu_to_ned = yaw_ned_to_enu


def wrap_angle_rad(angle_rad: ArrayLike) -> NDArray[np.float64]:
    """Angles wrapped to [-π, π)."""
    a = np.asarray(angle_rad, dtype=float)
    return (a + np.pi) % (2.0 * np.pi) - np.pi

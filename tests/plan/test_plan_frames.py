"""Per-segment local frames (paper Fig. 1) and the convention conversions."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from mavplan.trajectory import frames as fr

UP = np.array([0.0, 0.0, -1.0])


@settings(max_examples=60, deadline=None, derandomize=True)
@given(arrays(np.float64, (6, 3), elements=st.floats(-500, 500)))
def test_frames_orthonormal_right_handed_x_toward_next_y_up(points):
    f = fr.segment_frames(points[:-1], points[1:])
    R = f.rotations_local_to_ned
    np.testing.assert_allclose(np.einsum("kji,kjl->kil", R, R), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.cross(R[:, :, 0], R[:, :, 1]), R[:, :, 2], atol=1e-14)
    np.testing.assert_allclose(R[:, :, 1], np.broadcast_to(UP, (5, 3)), atol=0)
    np.testing.assert_array_equal(f.origins_ned_m, points[:-1])
    chord = points[1:] - points[:-1]
    horizontal = np.hypot(chord[:, 0], chord[:, 1])
    for k in np.flatnonzero(~f.fallback):
        # X points at the next waypoint's horizontal projection: its local Z (lateral) is 0
        # and its local X is the horizontal distance.
        local = f.to_local(k, points[k + 1])
        np.testing.assert_allclose(local, [horizontal[k], -chord[k, 2], 0.0], atol=1e-9)
        np.testing.assert_allclose(f.to_ned(k, local), points[k + 1], atol=1e-9)


def test_z_points_right_of_travel():
    f = fr.segment_frames([[0, 0, 0]], [[10, 0, -5]])  # north and climbing
    np.testing.assert_allclose(f.rotations_local_to_ned[0, :, 2], [0, 1, 0], atol=1e-15)  # east


def test_vertical_fallback_inherits_previous_heading():
    pts = np.array([[0, 0, 0], [0, 0, -20],      # vertical take-off: before any heading
                    [10, 10, -20],               # north-east
                    [10, 10, -40],               # vertical climb: inherits north-east
                    [10, 10, -40],               # zero length (hold): inherits
                    [10.0005, 10, -140],         # near-vertical (0.0003°): fallback
                    [10, 0, -140]], float)       # west: heading ≈ -90°
    f = fr.segment_frames(pts[:-1], pts[1:])
    np.testing.assert_array_equal(f.fallback, [True, False, True, True, True, False])
    ne = np.pi / 4
    np.testing.assert_allclose(f.headings_rad[:5], [ne, ne, ne, ne, ne], atol=1e-15)
    assert np.isclose(f.headings_rad[5], np.arctan2(-10, -0.0005))
    np.testing.assert_allclose(np.linalg.det(f.rotations_local_to_ned), 1.0, atol=1e-15)


def test_all_vertical_mission_points_north():
    f = fr.segment_frames([[0, 0, 0], [0, 0, -10]], [[0, 0, -10], [0, 0, 0]])
    np.testing.assert_array_equal(f.headings_rad, [0.0, 0.0])
    np.testing.assert_allclose(f.rotations_local_to_ned[:, :, 0], [[1, 0, 0], [1, 0, 0]])


def test_ned_enu_frd_flu_and_quaternion_orders():
    v = np.array([[1.0, 2.0, 3.0], [-4.0, 5.0, -6.0]])
    np.testing.assert_array_equal(fr.ned_to_enu(v), [[2, 1, -3], [5, -4, 6]])
    np.testing.assert_array_equal(fr.enu_to_ned(fr.ned_to_enu(v)), v)
    np.testing.assert_array_equal(fr.frd_to_flu(v), [[1, -2, -3], [-4, -5, 6]])
    q = np.array([0.5, 0.1, -0.7, 0.3])
    np.testing.assert_array_equal(fr.wxyz_to_xyzw(q), [0.1, -0.7, 0.3, 0.5])
    np.testing.assert_array_equal(fr.xyzw_to_wxyz(fr.wxyz_to_xyzw(q)), q)


def test_attitude_conversion_matches_rotation_matrices():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    M_ned_enu = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])
    M_flu_frd = np.diag([1.0, -1.0, -1.0])
    expected = M_ned_enu @ fr.quaternion_to_matrix_wxyz(q) @ M_flu_frd
    converted = fr.attitude_ned_frd_to_enu_flu(q)
    np.testing.assert_allclose(fr.quaternion_to_matrix_wxyz(converted), expected, atol=1e-14)
    back = fr.attitude_enu_flu_to_ned_frd(converted)
    np.testing.assert_allclose(fr.quaternion_to_matrix_wxyz(back), fr.quaternion_to_matrix_wxyz(q),
                               atol=1e-14)


def test_yaw_conventions():
    yaw = np.array([0.0, np.pi / 2, -np.pi / 2, np.pi - 1e-9])
    np.testing.assert_allclose(fr.yaw_ned_to_enu(yaw), [np.pi / 2, 0.0, -np.pi, -np.pi / 2 + 1e-9],
                               atol=1e-12)
    # Yaw from a pure-yaw quaternion about NED down.
    psi = 2.5
    q = np.array([np.cos(psi / 2), 0, 0, np.sin(psi / 2)])
    assert np.isclose(fr.yaw_from_quaternion_wxyz(q), psi)
    np.testing.assert_allclose(fr.wrap_angle_rad([3 * np.pi, -np.pi, 7.0]), [-np.pi, -np.pi, 7 - 2 * np.pi])

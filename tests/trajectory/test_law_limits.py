"""Limit cases of the law: hard terminal constraints, c1 → 0, infinite weights without NaN."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mavplan.trajectory.optimal_law import gains, gains_scalar, inverse_weights

TAUS = np.array([0.01, 0.3, 1.0, 2.0, 7.5, 40.0])


def test_hard_constraint_limit_exact_with_inf():
    g = gains(TAUS, math.inf, math.inf)
    np.testing.assert_allclose(g.a_z, 6.0 / TAUS ** 2, rtol=1e-13)
    np.testing.assert_allclose(g.a_v, 4.0 / TAUS, rtol=1e-13)
    assert np.all(np.isfinite(g.a_v)) and np.all(np.isfinite(g.a_z))


def test_hard_constraint_approached_by_large_weights():
    g = gains(TAUS, 1e15, 1e15)
    np.testing.assert_allclose(g.a_z, 6.0 / TAUS ** 2, rtol=1e-5)
    np.testing.assert_allclose(g.a_v, 4.0 / TAUS, rtol=1e-5)


def test_c1_to_zero_with_c2_infinite():
    g = gains(TAUS, 0.0, math.inf)
    np.testing.assert_allclose(g.a_z, 3.0 / TAUS ** 2, rtol=1e-13)
    np.testing.assert_allclose(g.a_v, 3.0 / TAUS, rtol=1e-13)
    # a = −3/T²(e_z + T e_v)
    e_z, e_v = 2.0, -0.5
    a = -g.a_z * e_z - g.a_v * e_v
    np.testing.assert_allclose(a, -3.0 / TAUS ** 2 * (e_z + TAUS * e_v), rtol=1e-13)
    g_small = gains(TAUS, 1e-9, 1e12)
    np.testing.assert_allclose(g_small.a_z, 3.0 / TAUS ** 2, rtol=1e-5)
    np.testing.assert_allclose(g_small.a_v, 3.0 / TAUS, rtol=1e-5)


def test_zero_position_weight_is_velocity_only():
    g = gains(TAUS, 5.0, 0.0)
    np.testing.assert_allclose(g.a_v, 1.0 / (0.2 + TAUS), rtol=1e-13)
    np.testing.assert_array_equal(g.a_z, 0.0)
    none = gains(TAUS, 0.0, 0.0)
    np.testing.assert_array_equal(none.a_v, 0.0)
    np.testing.assert_array_equal(none.a_z, 0.0)


@pytest.mark.parametrize("c1,c2", [(math.inf, math.inf), (0.0, math.inf), (math.inf, 0.0),
                                   (0.0, 0.0), (10.0, 100.0), (math.inf, 5.0), (5.0, math.inf)])
def test_no_nan_anywhere_including_zero_time_to_go(c1, c2):
    taus = np.array([0.0, 1e-12, 1e-6, 1.0, 1e3])
    g = gains(taus, c1, c2)
    for arr in (g.a_v, g.a_z, g.b_g):
        assert np.all(np.isfinite(arr))
    w1, w2 = inverse_weights(c1, c2)
    for tau, a_v, a_z in zip(taus, g.a_v, g.a_z):
        s_v, s_z = gains_scalar(float(tau), w1, w2)
        assert s_v == pytest.approx(a_v, rel=1e-14, abs=0)
        assert s_z == pytest.approx(a_z, rel=1e-14, abs=0)


def test_infinite_weights_match_inverse_riccati():
    """P = K⁻¹ obeys P' = AP + PAᵀ − BBᵀ/c3 with P(t_f) = R⁻¹, finite even for c = ∞."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    BBt = np.array([[0.0, 0.0], [0.0, 1.0]])
    for c1, c2 in ((math.inf, math.inf), (math.inf, 4.0), (2.0, math.inf)):
        w1, w2 = inverse_weights(c1, c2)
        horizon = 3.0
        taus = np.array([0.2, 1.0, 3.0])

        def rhs(_t, y):
            P = y.reshape(2, 2)
            return (A @ P + P @ A.T - BBt).ravel()

        sol = solve_ivp(rhs, (horizon, 0.0), np.diag([w2, w1]).ravel(), t_eval=horizon - taus,
                        rtol=1e-12, atol=1e-13, method="DOP853")
        K = np.linalg.inv(sol.y.T.reshape(-1, 2, 2))
        g = gains(taus, c1, c2)
        np.testing.assert_allclose(g.a_z, K[:, 1, 0], rtol=1e-8)
        np.testing.assert_allclose(g.a_v, K[:, 1, 1], rtol=1e-8)

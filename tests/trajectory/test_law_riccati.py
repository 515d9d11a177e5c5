"""The closed-form law (27)–(30) against the Riccati equation (22) integrated with scipy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mavplan.trajectory.optimal_law import gains, inverse_weights, optimal_acceleration

A = np.array([[0.0, 1.0], [0.0, 0.0]])  # state (z, v), double integrator
B = np.array([[0.0], [1.0]])


def riccati_gains(c1: float, c2: float, c3: float, horizon_s: float, taus: np.ndarray,
                  z_given: float = 0.0, v_given: float = 0.0):
    """Integrate K' = −AᵀK − KA + K B S⁻¹ Bᵀ K, K(t_f) = R = diag(c2, c1), backward, and the
    affine term s' = −(A − B S⁻¹ Bᵀ K)ᵀ s, s(t_f) = R·x_g, for non-zero targets.

    Returns A_z = K10/c3, A_v = K11/c3 and the feed-forward s1/c3 at t = t_f − τ.
    """
    R = np.diag([c2, c1])
    x_goal = np.array([z_given, v_given])

    def rhs(_t, y):
        K = y[:4].reshape(2, 2)
        s = y[4:]
        dK = -A.T @ K - K @ A + K @ B @ B.T @ K / c3
        ds = -(A - B @ B.T @ K / c3).T @ s
        return np.concatenate([dK.ravel(), ds])

    y0 = np.concatenate([R.ravel(), R @ x_goal])
    sol = solve_ivp(rhs, (horizon_s, 0.0), y0, t_eval=horizon_s - taus, rtol=1e-11, atol=1e-12,
                    method="DOP853")
    assert sol.success
    K10, K11, s1 = sol.y[2], sol.y[3], sol.y[5]
    return K11 / c3, K10 / c3, s1 / c3


@pytest.mark.parametrize("c1,c2,c3", [(10.0, 100.0, 1.0), (1.0, 1.0, 1.0), (3.0, 50.0, 7.5),
                                      (0.2, 1e3, 0.5), (50.0, 2.0, 2.0)])
def test_gains_match_riccati(c1, c2, c3):
    horizon = 6.0
    taus = np.array([0.0, 0.05, 0.5, 1.0, 2.5, 4.0, 6.0])
    a_v_ref, a_z_ref, _ = riccati_gains(c1, c2, c3, horizon, taus)
    g = gains(taus, c1, c2, c3, min_time_to_go_s=0.0)
    np.testing.assert_allclose(g.a_v, a_v_ref, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(g.a_z, a_z_ref, rtol=1e-8, atol=1e-10)
    # D as eq (30) prints it, with c3 = 1 meaning the inverse weights c3/c1, c3/c2.
    w1, w2 = c3 / c1, c3 / c2
    d30 = (w2 + taus ** 3 / 3) * (w1 + taus) - taus ** 4 / 4
    np.testing.assert_allclose(g.d, d30, rtol=1e-12)


@pytest.mark.parametrize("z_given,v_given", [(0.0, 1.5), (2.0, -0.7), (-3.0, 0.0)])
def test_general_closed_form_matches_affine_riccati(z_given, v_given):
    c1, c2, c3 = 4.0, 30.0, 1.5
    horizon = 5.0
    taus = np.array([0.1, 0.7, 2.0, 3.3, 5.0])
    a_v, a_z, feed = riccati_gains(c1, c2, c3, horizon, taus, z_given, v_given)
    rng = np.random.default_rng(7)
    z, v = rng.normal(size=taus.size) * 3, rng.normal(size=taus.size)
    riccati_a = -(a_z * z + a_v * v) + feed
    closed = optimal_acceleration(z, v, taus, c1, c2, c3, position_given=z_given,
                                  velocity_given=v_given, min_time_to_go_s=0.0)
    np.testing.assert_allclose(closed, riccati_a, rtol=1e-8, atol=1e-9)


def test_only_ratios_matter():
    taus = np.linspace(0.0, 8.0, 17)
    g1 = gains(taus, 10.0, 100.0, 1.0)
    g2 = gains(taus, 30.0, 300.0, 3.0)
    np.testing.assert_allclose(g1.a_v, g2.a_v, rtol=1e-14)
    np.testing.assert_allclose(g1.a_z, g2.a_z, rtol=1e-14)


def test_inverse_weights_validate():
    assert inverse_weights(math.inf, 0.0) == (0.0, math.inf)
    with pytest.raises(ValueError):
        inverse_weights(-1.0, 1.0)
    with pytest.raises(ValueError):
        inverse_weights(1.0, 1.0, 0.0)
    with pytest.raises(ValueError):
        inverse_weights(math.nan, 1.0)

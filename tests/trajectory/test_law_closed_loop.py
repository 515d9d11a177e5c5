"""Closed-loop simulations (solve_ivp): the law reaches the optimum of (26); printed eq (27)
does not when V_given ≠ 0."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mavplan.trajectory.optimal_law import (error_feedback, inverse_weights, optimal_acceleration,
                                            printed_eq27_acceleration)


def open_loop_optimum(z0, v0, horizon, c1, c2, c3, z_given=0.0, v_given=0.0):
    """Costate solution: a(u) = −(l_v + l_z·u), u = time-to-go; returns terminal state, cost."""
    w1, w2 = inverse_weights(c1, c2, c3)
    T = horizon
    p, q = v0 - v_given, z0 + v0 * T - z_given
    M = np.array([[w1 + T, T * T / 2], [T * T / 2, w2 + T ** 3 / 3]])
    l_v, l_z = np.linalg.solve(M, [p, q])
    v_end = v_given + w1 * l_v
    z_end = z_given + w2 * l_z
    energy = l_v ** 2 * T + l_v * l_z * T ** 2 + l_z ** 2 * T ** 3 / 3  # ∫ a² du
    cost = 0.5 * (c1 * (v_end - v_given) ** 2 + c2 * (z_end - z_given) ** 2) + 0.5 * c3 * energy
    return z_end, v_end, cost


def simulate(law, z0, v0, horizon, c1, c2, c3, z_given=0.0, v_given=0.0):
    def rhs(t, y):
        a = float(law(y[0], y[1], horizon - t))
        return [y[1], a, 0.5 * c3 * a * a]

    sol = solve_ivp(rhs, (0.0, horizon), [z0, v0, 0.0], method="LSODA", rtol=1e-10, atol=1e-12)
    assert sol.success
    z_end, v_end, running = sol.y[:, -1]
    terminal = 0.5 * (c1 * (v_end - v_given) ** 2 + c2 * (z_end - z_given) ** 2) if \
        math.isfinite(c1) and math.isfinite(c2) else 0.0
    return z_end, v_end, terminal + running


@pytest.mark.parametrize("c1,c2,c3,z0,v0", [(10.0, 100.0, 1.0, 3.0, -1.0),
                                            (1.0, 5.0, 2.0, -2.0, 2.5),
                                            (0.5, 1e3, 1.0, 1.0, 0.0)])
def test_closed_loop_reaches_open_loop_optimum(c1, c2, c3, z0, v0):
    T = 4.0
    law = lambda z, v, tau: optimal_acceleration(z, v, tau, c1, c2, c3, min_time_to_go_s=0.0)
    z_end, v_end, cost = simulate(law, z0, v0, T, c1, c2, c3)
    z_opt, v_opt, cost_opt = open_loop_optimum(z0, v0, T, c1, c2, c3)
    assert z_end == pytest.approx(z_opt, abs=1e-7)
    assert v_end == pytest.approx(v_opt, abs=1e-7)
    assert cost == pytest.approx(cost_opt, rel=1e-7)


def test_hard_constraint_law_drives_error_to_zero():
    T = 3.0
    law = lambda z, v, tau: optimal_acceleration(z, v, tau, math.inf, math.inf, min_time_to_go_s=1e-4)
    z_end, v_end, _ = simulate(law, 5.0, -2.0, T, math.inf, math.inf, 1.0)
    assert abs(z_end) < 1e-6 and abs(v_end) < 1e-3


def test_error_coordinates_3d_track_reference():
    """Around a moving reference the law in error coordinates drives e → 0 on every axis."""
    T = 5.0
    ref = lambda t: (np.array([t ** 2, np.sin(t), -t]), np.array([2 * t, np.cos(t), -1.0]),
                     np.array([2.0, -np.sin(t), 0.0]))

    def rhs(t, y):
        p_ref, v_ref, a_ref = ref(t)
        a = error_feedback(a_ref, y[:3] - p_ref, y[3:] - v_ref, T - t, 1e6, 1e6,
                           min_time_to_go_s=1e-4)
        return np.concatenate([y[3:], a])

    y0 = np.array([1.0, -2.0, 0.5, 0.3, 0.0, -0.2])
    sol = solve_ivp(rhs, (0.0, T), y0, method="LSODA", rtol=1e-10, atol=1e-12)
    p_ref, v_ref, _ = ref(T)
    np.testing.assert_allclose(sol.y[:3, -1], p_ref, atol=1e-4)
    np.testing.assert_allclose(sol.y[3:, -1], v_ref, atol=1e-3)


@pytest.mark.parametrize("v_given", [1.5, -2.0])
def test_printed_eq27_is_not_optimal_for_nonzero_velocity_target(v_given):
    """Documents the misprint: with V_given ≠ 0 eq (27) costs more than the true optimum."""
    c1, c2, c3, T = 10.0, 100.0, 1.0, 4.0
    z0, v0, z_given = 2.0, 0.0, 0.5
    true_law = lambda z, v, tau: optimal_acceleration(z, v, tau, c1, c2, c3, position_given=z_given,
                                                      velocity_given=v_given, min_time_to_go_s=0.0)
    printed = lambda z, v, tau: printed_eq27_acceleration(z, v, tau, c1, c2, c3,
                                                          position_given=z_given,
                                                          velocity_given=v_given,
                                                          min_time_to_go_s=0.0)
    *_, cost_true = simulate(true_law, z0, v0, T, c1, c2, c3, z_given, v_given)
    *_, cost_printed = simulate(printed, z0, v0, T, c1, c2, c3, z_given, v_given)
    *_, cost_opt = open_loop_optimum(z0, v0, T, c1, c2, c3, z_given, v_given)
    assert cost_true == pytest.approx(cost_opt, rel=1e-7)
    assert cost_printed > cost_opt * 1.05  # measurably worse, not a rounding difference
    # With V_given = 0 both coincide.
    same = printed_eq27_acceleration(z0, v0, 1.0, c1, c2, c3, position_given=z_given)
    assert same == pytest.approx(optimal_acceleration(z0, v0, 1.0, c1, c2, c3,
                                                      position_given=z_given), rel=1e-15)

"""Closed-form quintic segments against scipy's BPoly/PPoly and numerical quadrature."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st
from scipy.integrate import quad
from scipy.interpolate import BPoly, PPoly

from mavplan.trajectory.quintic import (acceleration_energy, jerk_energy, local_to_tau,
                                        quintic_coefficients, segment_cost_matrices, tau_to_local)

SETTINGS = settings(max_examples=25, derandomize=True, deadline=None)


def _random_states(seed: int, k: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    p0, p1 = rng.normal(0, 50, (2, k, 3))
    v0, v1 = rng.normal(0, 5, (2, k, 3))
    a0, a1 = rng.normal(0, 2, (2, k, 3))
    t = rng.uniform(0.05, 60.0, k)
    return p0, v0, a0, p1, v1, a1, t


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(1, 8))
def test_quintic_matches_bpoly_from_derivatives(seed: int, k: int) -> None:
    p0, v0, a0, p1, v1, a1, t = _random_states(seed, k)
    c = quintic_coefficients(p0, v0, a0, p1, v1, a1, t)
    assert c.shape == (6, k, 3)
    for seg in range(k):
        for axis in range(3):
            oracle = BPoly.from_derivatives(
                [0.0, t[seg]], [[p0[seg, axis], v0[seg, axis], a0[seg, axis]],
                                [p1[seg, axis], v1[seg, axis], a1[seg, axis]]])
            mine = PPoly(c[:, seg:seg + 1, axis], [0.0, t[seg]])
            s = np.linspace(0.0, t[seg], 41)
            scale = 1.0 + np.abs(oracle(s)).max()
            for d in range(4):
                assert np.allclose(mine(s, d), oracle(s, d), rtol=1e-9,
                                   atol=1e-9 * scale / t[seg] ** d)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_end_states_are_met(seed: int) -> None:
    p0, v0, a0, p1, v1, a1, t = _random_states(seed, 6)
    c = quintic_coefficients(p0, v0, a0, p1, v1, a1, t)
    for seg in range(6):
        pp = PPoly(c[:, seg:seg + 1], [0.0, t[seg]])
        np.testing.assert_allclose(pp(0.0), p0[seg], atol=1e-12)
        np.testing.assert_allclose(pp(0.0, 1), v0[seg], atol=1e-12)
        np.testing.assert_allclose(pp(0.0, 2), a0[seg], atol=1e-12)
        np.testing.assert_allclose(pp(t[seg]), p1[seg], atol=1e-9)
        np.testing.assert_allclose(pp(t[seg], 1), v1[seg], atol=1e-9)
        np.testing.assert_allclose(pp(t[seg], 2), a1[seg], atol=1e-9)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_energy_from_coefficients_equals_quadrature(seed: int) -> None:
    p0, v0, a0, p1, v1, a1, t = _random_states(seed, 4)
    c = quintic_coefficients(p0, v0, a0, p1, v1, a1, t)
    ea, ej = acceleration_energy(c, t), jerk_energy(c, t)
    for seg in range(4):
        pp = PPoly(c[:, seg:seg + 1], [0.0, t[seg]])
        acc = quad(lambda s: float(np.sum(pp(s, 2) ** 2)), 0.0, t[seg], epsabs=0, epsrel=1e-12)[0]
        jerk = quad(lambda s: float(np.sum(pp(s, 3) ** 2)), 0.0, t[seg], epsabs=0, epsrel=1e-12)[0]
        assert np.isclose(ea[seg], acc, rtol=1e-9)
        assert np.isclose(ej[seg], jerk, rtol=1e-9)


def test_cost_matrix_is_the_quadratic_form_of_the_energy() -> None:
    p0, v0, a0, p1, v1, a1, t = _random_states(7, 5)
    c = quintic_coefficients(p0, v0, a0, p1, v1, a1, t)
    q = segment_cost_matrices(t, 2.0, 0.3)
    y = np.stack([p0, v0, a0, p1, v1, a1], axis=1)  # (K, 6, 3)
    form = np.einsum("kia,kij,kja->k", y, q, y)
    np.testing.assert_allclose(form, 2.0 * acceleration_energy(c, t) + 0.3 * jerk_energy(c, t),
                               rtol=1e-9)


def test_tau_and_local_layouts_round_trip() -> None:
    p0, v0, a0, p1, v1, a1, t = _random_states(3, 5)
    c = quintic_coefficients(p0, v0, a0, p1, v1, a1, t)
    np.testing.assert_allclose(tau_to_local(local_to_tau(c, t), t), c, rtol=1e-13, atol=1e-300)

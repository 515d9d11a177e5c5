"""Uniform time scaling of a PiecewiseQuintic, and exact climb and descent peaks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.interpolate import PPoly

from mavplan.trajectory.extrema import segment_maxima, vertical_speed_peaks
from mavplan.trajectory.piecewise import PiecewiseQuintic
from mavplan.trajectory.quintic import quintic_coefficients

SETTINGS = settings(max_examples=30, derandomize=True, deadline=None)


def random_trajectory(seed: int, k: int) -> PiecewiseQuintic:
    """K random quintic segments (not joined: scaling and peaks are per segment)."""
    rng = np.random.default_rng(seed)
    p0, p1 = rng.normal(0, 30, (2, k, 3))
    v0, v1 = rng.normal(0, 4, (2, k, 3))
    a0, a1 = rng.normal(0, 1.5, (2, k, 3))
    t = rng.uniform(1.0, 15.0, k)
    breaks = np.concatenate([[0.0], np.cumsum(t)])
    return PiecewiseQuintic(breaks, quintic_coefficients(p0, v0, a0, p1, v1, a1, t))


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(1, 12), factor=st.floats(1.0, 8.0))
def test_scaled_trajectory_is_the_same_path_slower(seed: int, k: int, factor: float) -> None:
    trajectory = random_trajectory(seed, k)
    scaled = trajectory.time_scaled(factor)
    np.testing.assert_allclose(scaled.breakpoints_s, trajectory.breakpoints_s * factor)
    t = np.linspace(0.0, trajectory.duration_s, 997)
    for order in range(4):
        # d^n/dt^n x(t/α) = α^−n x^(n)(t/α); PPoly of the original is the oracle.
        oracle = np.stack([PPoly(trajectory.coefficients[:, :, a], trajectory.breakpoints_s)
                           (t, nu=order) for a in range(3)], axis=-1)
        got = scaled.evaluate(t * factor, order)
        np.testing.assert_allclose(got * factor**order, oracle, rtol=1e-9,
                                   atol=1e-9 * (1 + np.abs(oracle).max()))


def test_scaling_refuses_a_factor_that_is_not_a_positive_number() -> None:
    trajectory = random_trajectory(1, 2)
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="time scale factor"):
            trajectory.time_scaled(bad)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(1, 20))
def test_climb_and_descent_peaks_are_exact_against_dense_sampling(seed: int, k: int) -> None:
    trajectory = random_trajectory(seed, k)
    climb, descent = vertical_speed_peaks(trajectory.coefficients, trajectory.durations_s)
    b = trajectory.breakpoints_s
    t = np.concatenate([np.linspace(b[i], b[i + 1], 4001) for i in range(k)])
    down = trajectory.evaluate(t, 1)[:, 2]
    sampled_climb, sampled_descent = max(-down.min(), 0.0), max(down.max(), 0.0)
    # Exact: never below a sample, and sampling misses it by very little.
    for exact, sampled in ((climb, sampled_climb), (descent, sampled_descent)):
        assert exact >= sampled - 1e-10 * (1 + sampled)
        assert exact <= sampled * (1 + 1e-5) + 1e-9
    # |v_d|'s exact peak is the larger of the two.
    both = segment_maxima(trajectory.coefficients, trajectory.durations_s, quantities=(1,))
    assert max(climb, descent) == pytest.approx(both.peak(1)[0], rel=1e-12)


def test_a_trajectory_that_only_climbs_has_no_descent_and_scales_by_one_over_alpha() -> None:
    # Up 20 m in 10 s from rest to rest: peak climb 15/8 · 20/10 m/s at mid-segment.
    coefficients = quintic_coefficients([[0, 0, 0]], [[0, 0, 0]], [[0, 0, 0]], [[0, 0, -20]],
                                        [[0, 0, 0]], [[0, 0, 0]], [10.0])
    trajectory = PiecewiseQuintic(np.array([0.0, 10.0]), coefficients)
    climb, descent = vertical_speed_peaks(trajectory.coefficients, trajectory.durations_s)
    assert climb == pytest.approx(15 / 8 * 2.0, rel=1e-12)
    assert descent == pytest.approx(0.0, abs=1e-12)   # rounding at the end, where v_d = 0
    scaled = trajectory.time_scaled(1.6)
    assert vertical_speed_peaks(scaled.coefficients, scaled.durations_s) == pytest.approx(
        (climb / 1.6, 0.0), rel=1e-12, abs=1e-12)

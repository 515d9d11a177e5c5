"""Exact segment maxima against dense sampling, prefilter consistency, degenerate polynomials."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from mavplan.mission.model import GRAVITY_M_S2
from mavplan.trajectory.extrema import QUANTITIES, segment_maxima
from mavplan.trajectory.quintic import quintic_coefficients

SETTINGS = settings(max_examples=40, derandomize=True, deadline=None)
SAMPLES = 4001


def sampled_quantities(coefficients: np.ndarray, durations: np.ndarray) -> np.ndarray:
    """`(5, K, S)` the five quantities on a dense grid of every segment (the test oracle)."""
    frac = np.linspace(0.0, 1.0, SAMPLES)
    # Evaluate each segment's own polynomial, including its end point.
    s = frac[None, :] * durations[:, None]
    c = coefficients
    vel = sum(c[j][:, None, :] * (5 - j) * s[..., None] ** (4 - j) for j in range(5))
    acc = sum(c[j][:, None, :] * (5 - j) * (4 - j) * s[..., None] ** (3 - j) for j in range(4))
    hacc = np.hypot(acc[..., 0], acc[..., 1])
    return np.stack([np.hypot(vel[..., 0], vel[..., 1]), np.abs(vel[..., 2]), hacc,
                     np.abs(acc[..., 2]),
                     np.degrees(np.arctan2(hacc, GRAVITY_M_S2 - acc[..., 2]))])


def _segments(seed: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    p0, p1 = rng.normal(0, 30, (2, k, 3))
    v0, v1 = rng.normal(0, 4, (2, k, 3))
    a0, a1 = rng.normal(0, 1.5, (2, k, 3))
    t = rng.uniform(2.0, 20.0, k)
    return quintic_coefficients(p0, v0, a0, p1, v1, a1, t), t


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), k=st.integers(1, 30))
def test_exact_maxima_bound_and_match_dense_samples(seed: int, k: int) -> None:
    c, t = _segments(seed, k)
    m = segment_maxima(c, t, prefilter=False)
    sampled = sampled_quantities(c, t).max(axis=2)
    assert m.exact.all()
    # The exact maximum is never below a sample, and sampling misses it by very little.
    assert np.all(m.value >= sampled - 1e-10 * (1 + np.abs(sampled)))
    assert np.all(m.value <= sampled * (1 + 1e-5) + 1e-9)
    # And the reported location really holds the maximum.
    for q in range(5):
        single = np.array([sampled_at(c, t, q, seg, m.time_s[q, seg]) for seg in range(k)])
        np.testing.assert_allclose(single, m.value[q], rtol=1e-9, atol=1e-9)


def sampled_at(c: np.ndarray, t: np.ndarray, q: int, seg: int, time_s: float) -> float:
    s = np.array([time_s])
    vel = sum(c[j, seg] * (5 - j) * s[:, None] ** (4 - j) for j in range(5))[0]
    acc = sum(c[j, seg] * (5 - j) * (4 - j) * s[:, None] ** (3 - j) for j in range(4))[0]
    hacc = np.hypot(acc[0], acc[1])
    return float([np.hypot(vel[0], vel[1]), abs(vel[2]), hacc, abs(acc[2]),
                  np.degrees(np.arctan2(hacc, GRAVITY_M_S2 - acc[2]))][q])


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_prefilter_keeps_violations_and_the_global_peak(seed: int) -> None:
    c, t = _segments(seed, 40)
    full = segment_maxima(c, t, prefilter=False)
    limits = np.array([6.0, 3.0, 2.0, 1.0, 15.0])
    fast = segment_maxima(c, t, limits)
    assert np.all(fast.value >= full.value - 1e-12)  # bounds never under-report
    np.testing.assert_allclose(fast.value[fast.exact], full.value[fast.exact], rtol=1e-12)
    violating = full.value > limits[:, None]
    assert np.all(fast.exact[violating])
    for q in range(5):  # the same peak and segment, up to rounding of the two paths
        (fast_value, fast_segment), (full_value, full_segment) = fast.peak(q)[:2], full.peak(q)[:2]
        assert fast_segment == full_segment
        assert fast_value == pytest.approx(full_value, rel=1e-12)


def test_degenerate_polynomials() -> None:
    """Near-zero leading coefficients, constant and straight-line segments, a triple root."""
    t = np.array([10.0, 10.0, 10.0, 10.0])
    c = np.zeros((6, 4, 3))
    c[0, 0] = [1e-19, -1e-19, 1e-20]  # s⁵ coefficient at rounding level
    c[2, 0] = [0.01, 0.0, -0.002]  # a genuine cubic
    c[4, 0] = [2.0, 1.0, 0.3]
    c[5, 1] = [5.0, 5.0, -10.0]  # at rest
    c[4, 2] = [3.0, 4.0, 0.0]  # straight line at 5 m/s
    # v_n(s) = (s − 5)³/50 + 1: the derivative of v_n² has a triple root at s = 5.
    poly = np.polyint(np.polyadd(np.polymul(np.polymul([1, -5], [1, -5]), [1, -5]) / 50, [1]))
    c[6 - len(poly):, 3, 0] = poly
    m = segment_maxima(c, t, prefilter=False)
    sampled = sampled_quantities(c, t).max(axis=2)
    assert np.all(np.isfinite(m.value))
    assert np.all(m.value >= sampled - 1e-12)
    np.testing.assert_allclose(m.value, sampled, rtol=1e-5, atol=1e-9)
    assert m.value[0, 1] == 0.0 and m.value[3, 1] == 0.0
    np.testing.assert_allclose(m.value[0, 2], 5.0, rtol=1e-14)


def test_quantity_names_follow_the_limits() -> None:
    assert QUANTITIES == ("horizontal_speed_m_s", "vertical_speed_m_s",
                          "horizontal_acceleration_m_s2", "vertical_acceleration_m_s2", "tilt_deg")

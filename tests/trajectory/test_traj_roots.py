"""Root isolation: exact on ordinary polynomials, bounded on sign noise near underflow."""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from mavplan.mission.model import Limits
from mavplan.trajectory.build import build_trajectory
from mavplan.trajectory.roots import DEG, real_roots


@contextmanager
def _within(seconds: int) -> Iterator[None]:
    """Fail (instead of hanging the suite) if the block runs longer than `seconds`."""
    def too_slow(*_: object) -> None:
        raise TimeoutError(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, too_slow)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _ascending_from_roots(roots: list[float]) -> np.ndarray:
    """Ascending coefficients (DEG+1,) of prod(t - r), padded with zeros."""
    descending = np.poly(roots)
    ascending = descending[::-1]
    return np.pad(ascending, (0, DEG + 1 - ascending.size))


def test_roots_of_ordinary_polynomials_are_found_exactly() -> None:
    wanted = [0.1, 0.35, 0.5, 0.9]
    cols, tau = real_roots(_ascending_from_roots(wanted)[:, None])
    assert np.all(cols == 0)
    assert np.allclose(np.sort(tau), wanted, atol=1e-12)


def test_sign_noise_near_underflow_is_bounded_work() -> None:
    # Alternating signs of magnitude ~1e-300: no meaningful root, but every Bernstein
    # sub-interval keeps sign changes; isolation must stop instead of doubling 40 times.
    rng = np.random.default_rng(0)
    noise = rng.choice([-1.0, 1.0], size=(DEG + 1, 3)) * 1e-300 * rng.uniform(1, 2, (DEG + 1, 3))
    with _within(20):
        cols, tau = real_roots(noise)
    assert np.all((tau >= 0) & (tau <= 1))
    assert np.bincount(cols, minlength=3).max() <= 8 * DEG


def test_sub_nanometre_offsets_build_without_hanging() -> None:
    """The trajectory itself (not only the compiler's rounding) copes with ~1e-100 m."""
    waypoints = np.array([[-1.37e-100, -4.2e-101, -32.46], [-9.7e-101, 1.5e-101, -61.38]])
    with _within(20):
        trajectory, _ = build_trajectory(
            waypoints, np.full((2, 3), np.nan), np.array([0.0, 3.0]),
            Limits(vertical_speed_m_s=0.3, vertical_acceleration_m_s2=0.3))
    assert abs(trajectory.evaluate(trajectory.breakpoints_s[-1], 0)[2] + 61.38) < 1e-9


def test_every_degree_up_to_twelve_finds_its_roots() -> None:
    """Degrees 1…12 in one call each: the roots in (0, 1), none outside, to 1e-12."""
    rng = np.random.default_rng(3)
    for degree in range(1, 13):
        inside = np.sort(rng.uniform(0.02, 0.98, max(1, degree // 2)))
        # Keep the roots apart so each is simple; the rest lie outside [0, 1].
        inside = inside[np.r_[True, np.diff(inside) > 0.05]]
        outside = rng.uniform(1.2, 3.0, degree - inside.size) * rng.choice([-1.0, 1.0],
                                                                           degree - inside.size)
        ascending = np.poly(np.r_[inside, outside])[::-1]
        columns = np.stack([ascending, -2.5 * ascending], axis=1)  # same roots, other scale
        cols, tau = real_roots(columns)
        for col in (0, 1):
            found = np.sort(tau[cols == col])
            assert found.size == inside.size, (degree, found, inside)
            assert np.allclose(found, inside, atol=1e-12), (degree, found, inside)


def test_no_columns_and_constant_input() -> None:
    cols, tau = real_roots(np.zeros((10, 0)))
    assert cols.size == 0 and tau.size == 0
    with pytest.raises(ValueError, match="degree"):
        real_roots(np.ones((1, 3)))


def test_precise_roots_reach_rounding_level_and_ignore_noise_beside_a_rest() -> None:
    # Random polynomials of the clearance degrees: |p/p'| at the roots is at rounding level.
    rng = np.random.default_rng(4)
    for degree in (4, 5, 9, 10):
        p = rng.normal(size=(degree + 1, 2000))
        cols, tau = real_roots(p, precise=True)
        plain_cols, _ = real_roots(p)
        assert cols.size == plain_cols.size
        value = np.polynomial.polynomial.polyval(tau, p[:, cols], tensor=False)
        dp = p[1:] * np.arange(1, degree + 1)[:, None]
        slope = np.polynomial.polynomial.polyval(tau, dp[:, cols], tensor=False)
        assert np.max(np.abs(value / slope)) < 1e-13
    # A simple root at 0.3 and a triple root at 1 (a segment coming to rest), the end value
    # rounding noise: the root found is 0.3, not the noise beside τ = 1.
    ascending = np.poly([0.3, 1.0, 1.0, 1.0, -2.0])[::-1].copy()
    ascending[0] += 1e-14 - np.polyval(np.poly([0.3, 1.0, 1.0, 1.0, -2.0]), 1.0)
    cols, tau = real_roots(ascending[:, None], precise=True)
    assert np.any(np.abs(tau - 0.3) < 1e-12)


def test_flat_floor_makes_absolute_noise_one_flat_interval() -> None:
    rng = np.random.default_rng(6)
    noise = rng.normal(0.0, 1e-15, (5, 50))  # the derivative of a motion that does not happen
    cols, tau = real_roots(noise, precise=True, flat_floor=1e-12)
    np.testing.assert_array_equal(np.sort(cols), np.arange(50))
    np.testing.assert_array_equal(tau, 0.5)
    # Above the floor, an ordinary root is still found.
    cols, tau = real_roots(np.array([[-1e-3], [2e-3]]), precise=True, flat_floor=1e-12)
    np.testing.assert_allclose(tau, [0.5], atol=1e-15)

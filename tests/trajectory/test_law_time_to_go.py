"""Time-to-go: the plan's schedule (t_f − t) and eq (32), range over closing speed."""

from __future__ import annotations

import numpy as np

from mavplan.trajectory.optimal_law import time_to_go_range, time_to_go_schedule


def test_schedule_is_never_negative():
    np.testing.assert_array_equal(time_to_go_schedule([0.0, 4.0, 6.0], 5.0), [5.0, 1.0, 0.0])


def test_range_over_closing_speed_exact_for_straight_constant_speed():
    # 30 m from the target, closing at 6 m/s head-on: 5 s.
    tau = time_to_go_range([[0, 0, 0], [10, 0, 0]], [[6, 0, 0], [6, 0, 0]],
                           [40, 0, 0], fallback_s=[99.0, 99.0])
    np.testing.assert_allclose(tau, [40 / 6, 5.0])
    # At an angle the closing speed is the projection: D / (v·r̂).
    tau = time_to_go_range([0, 0, 0], [3, 4, 0], [10, 0, 0], fallback_s=1.0)
    assert np.isclose(tau, 10 / 3)


def test_range_falls_back_when_not_closing():
    tau = time_to_go_range([[0, 0, 0], [0, 0, 0], [10, 0, 0]], [[-1, 0, 0], [0, 5, 0], [3, 0, 0]],
                           [10, 0, 0], fallback_s=[7.0, 8.0, 9.0])
    np.testing.assert_array_equal(tau, [7.0, 8.0, 9.0])  # receding, crossing, at the target

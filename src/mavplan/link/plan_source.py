"""The setpoint source that flies a plan: vehicle time → `SetpointNed` in LOCAL_NED.

Reference mode replays the plan's quintics; guidance mode closes the loop on the measured
state with the plan's closed-form optimal law and re-plans a segment when the vehicle has
strayed.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from mavplan.link.streamer import SetpointNed, Vec3
from mavplan.trajectory.optimal_law import (TIME_TO_GO_MODES, guidance_acceleration,
                                            guidance_time_to_go_s, inverse_weights)
from mavplan.trajectory.quintic import quintic_coefficients, quintic_state

MAX_EXTRAPOLATION_S = 0.25        # how far a position sample is carried forward
REPLAN_COOLDOWN_S = 1.0           # plan seconds between two re-plans


class PlanSource:
    """The setpoint source that flies a plan: vehicle time → SetpointNed in LOCAL_NED.

    Before `start_vehicle_s` it holds the plan's first point (the lead-in before and just
    after the mode switch); from then on it follows the plan (plan time = vehicle time −
    start); after the end it holds the last point. `origin_ned_m` is where the plan's home
    lies in the vehicle's LOCAL_POSITION_NED frame. `stop()` makes it return None (the
    streamer then stops).

    mode "reference": the quintic's position, velocity and acceleration.
    mode "guidance": position and velocity of the reference, and as acceleration the plan's
    closed-form optimal law applied to the measured state (`state()` returns the latest
    (vehicle time s, local position, velocity) or None), the correction limited to the
    plan's acceleration limits. `time_to_go` is "schedule" (t_f − t) or "range" (eq 32, see
    trajectory.optimal_law.guidance_time_to_go_s). When the measured position is more
    than `replan_threshold_m` from the reference, the rest of the current segment is
    re-planned from the measured state: a new quintic reaching the plan's state at the
    segment's end, and `on_replan(text)` is told.
    """

    def __init__(self, plan: Any, origin_ned_m: Vec3, *, mode: str = "reference",
                 state: Callable[[], tuple[float, Vec3, Vec3] | None] | None = None,
                 replan_threshold_m: float = 0.5, replan_min_time_s: float = 0.5,
                 on_replan: Callable[[str], None] | None = None,
                 time_to_go: str = "schedule") -> None:
        if mode not in ("reference", "guidance"):
            raise ValueError(f"mode must be 'reference' or 'guidance', not {mode!r}")
        if time_to_go not in TIME_TO_GO_MODES:
            raise ValueError(f"time_to_go must be 'schedule' or 'range', not {time_to_go!r}")
        self.time_to_go = time_to_go
        if mode == "guidance" and state is None:
            raise ValueError("guidance mode needs the measured state")
        self.plan = plan
        self.origin = origin_ned_m
        self.mode = mode
        self.state = state
        self.replan_threshold_m = replan_threshold_m
        self.replan_min_time_s = replan_min_time_s
        self.on_replan = on_replan
        self.start_vehicle_s = math.inf
        self.duration_s = float(plan.duration_s)
        self.breaks = [float(b) for b in plan.trajectory.breakpoints_s]
        self.commanded: list[tuple[float, float, float, float]] = []  # (plan t, ax, ay, az)
        self.replans: list[str] = []
        self._replan: tuple[int, float, float, list[list[float]]] | None = None  # k, t0, t1, coef
        self._stopped = False
        self._last_replan_s = -math.inf
        self._weights = inverse_weights(plan.weights.c1, plan.weights.c2, plan.weights.c3)

    def stop(self) -> None:
        self._stopped = True

    def plan_time_s(self, vehicle_s: float) -> float:
        return vehicle_s - self.start_vehicle_s

    def segment_at(self, plan_s: float) -> int:
        k = bisect.bisect_right(self.breaks, plan_s) - 1
        return min(max(k, 0), len(self.breaks) - 2)

    def reference(self, plan_s: float) -> tuple[Vec3, Vec3, Vec3, float]:
        """(position, velocity, acceleration, yaw) of the flown reference, plan frame."""
        sp = self.plan.setpoint_at(min(max(plan_s, 0.0), self.duration_s))
        replan = self._replan
        if replan is not None and replan[1] <= plan_s < replan[2]:
            return (*quintic_state(replan[3], plan_s - replan[1]), sp.yaw_rad)
        return sp.position_ned_m, sp.velocity_ned_m_s, sp.acceleration_ned_m_s2, sp.yaw_rad

    def __call__(self, vehicle_s: float) -> SetpointNed | None:
        if self._stopped:
            return None
        plan_s = self.plan_time_s(vehicle_s)
        flying = 0.0 <= plan_s <= self.duration_s
        p, v, a, yaw = self.reference(plan_s)
        if not flying:
            v, a = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        elif self.mode == "guidance":
            a = self._guidance(vehicle_s, plan_s, p, v, a)
            p, v, _, _ = self.reference(plan_s)   # a re-plan may have moved the reference
        if flying:
            self.commanded.append((plan_s, a[0], a[1], a[2]))
        o = self.origin
        return SetpointNed((p[0] + o[0], p[1] + o[1], p[2] + o[2]), v, a, yaw)

    def _guidance(self, vehicle_s: float, plan_s: float, p: Vec3, v: Vec3, a: Vec3) -> Vec3:
        measured = self.state() if self.state else None
        if measured is None:
            return a
        t_m, p_local, v_m = measured
        lag = min(max(vehicle_s - t_m, 0.0), MAX_EXTRAPOLATION_S)  # the sample's age
        o = self.origin
        p_m = tuple(p_local[i] - o[i] + v_m[i] * lag for i in range(3))
        k = self.segment_at(plan_s)
        t_end = self.breaks[k + 1]
        deviation = math.dist(p_m, p)
        if (deviation > self.replan_threshold_m and t_end - plan_s > self.replan_min_time_s
                and plan_s - self._last_replan_s >= REPLAN_COOLDOWN_S):
            self._start_replan(k, plan_s, t_end, p_m, v_m, a, deviation)
            p, v, a, _ = self.reference(plan_s)
        # The plan's closed-form law (eqs 27-30 in error coordinates, its weights).
        end = self.plan.setpoint_at(t_end).position_ned_m if self.time_to_go == "range" else p
        tau = guidance_time_to_go_s(t_end - plan_s, p_m, v_m, end, self.time_to_go)
        law = guidance_acceleration(p, v, a, p_m, v_m, tau, *self._weights)
        correction = [law[i] - a[i] for i in range(3)]
        # Never ask for more than the plan's own acceleration limits on top of the reference.
        horizontal = math.hypot(correction[0], correction[1])
        limit_h = self.plan.limits.effective_horizontal_acceleration_m_s2
        if horizontal > limit_h:
            correction[0] *= limit_h / horizontal
            correction[1] *= limit_h / horizontal
        limit_v = self.plan.limits.vertical_acceleration_m_s2
        correction[2] = min(max(correction[2], -limit_v), limit_v)
        return (a[0] + correction[0], a[1] + correction[1], a[2] + correction[2])

    def _start_replan(self, k: int, t0: float, t1: float, p0: Vec3, v0: Vec3, a0: Vec3,
                      deviation: float) -> None:
        end = self.plan.setpoint_at(t1)
        coef = quintic_coefficients([p0], [v0], [a0], [end.position_ned_m],
                                    [end.velocity_ned_m_s], [end.acceleration_ned_m_s2], [t1 - t0])
        self._replan = (k, t0, t1, np.transpose(coef[:, 0, :]).tolist())
        self._last_replan_s = t0
        text = (f"segment {k + 1}: deviation {deviation:.2f} m > {self.replan_threshold_m:g} m "
                f"at t={t0:.2f} s; re-planned the remaining {t1 - t0:.2f} s to waypoint "
                f"{k + 2} from the measured state")
        self.replans.append(text)
        if self.on_replan:
            self.on_replan(text)


"""The Plan: a compiled mission and its evaluation.

A Plan holds the quintic trajectory (local NED metres from `home`), the waypoint positions
and arrival times, a yaw schedule (`mavplan.plan_yaw`), the per-segment local frames and
optimal-law gain schedules (derived), the source mission's items, and summary metrics.

The versioned JSON file format (`save_plan`, `load_plan`, `plan_to_json`) lives in
`mavplan.plan_file`, the checks a loaded trajectory must pass in `mavplan.plan_check`; both
are re-exported here, so `from mavplan.plan import Plan, load_plan, save_plan` keeps working.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from functools import cached_property
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavplan.certify import Certificate, Corridors
from mavplan.mission.airspace import Airspace
from mavplan.mission.model import EndAction, GeodeticPoint, Limits, MissionItem, NotFlown, Weights
from mavplan.trajectory.frames import SegmentFrames, segment_frames, wrap_angle_rad
from mavplan.trajectory.optimal_law import (GUIDANCE_MIN_TIME_TO_GO_S, gains,
                                            guidance_acceleration, guidance_time_to_go_s,
                                            inverse_weights)
from mavplan.trajectory.quintic import quintic_state
from mavplan.plan_yaw import YawSchedule
from mavplan.trajectory.piecewise import Outside, PiecewiseQuintic

TimeToGo = Literal["schedule", "range"]


@dataclass(frozen=True)
class PlanMetrics:
    """Summary of a plan; peaks are exact (polynomial extrema), not sampled.

    Units: s, m, m²/s³ (energy ∫‖a‖²dt), m/s, m/s², degrees. Vertical quantities are
    absolute values of the down component. The last three are the certificate's (exact too).
    """

    segment_count: int
    waypoint_count: int
    duration_s: float
    path_length_m: float
    energy_m2_s3: float
    peak_horizontal_speed_m_s: float
    peak_vertical_speed_m_s: float
    peak_horizontal_acceleration_m_s2: float
    peak_vertical_acceleration_m_s2: float
    peak_tilt_deg: float
    # The certificate's headline figures (mavplan.certify), None for a plan it does not cover:
    # the smallest certified clearance to any fence (m), the largest corridor deviations (m).
    min_fence_clearance_m: float | None = None
    max_corridor_deviation_m: float | None = None
    max_corridor_vertical_deviation_m: float | None = None

    def margins(self, limits: Limits) -> dict[str, tuple[float, float, float]]:
        """{limit name: (peak, limit, margin = limit − peak)}; a margin is never negative
        for a compiled plan (up to floating-point rounding)."""
        pairs = {
            "horizontal_speed_m_s": (self.peak_horizontal_speed_m_s, limits.horizontal_speed_m_s),
            "vertical_speed_m_s": (self.peak_vertical_speed_m_s, limits.vertical_speed_m_s),
            "horizontal_acceleration_m_s2": (self.peak_horizontal_acceleration_m_s2,
                                             limits.effective_horizontal_acceleration_m_s2),
            "vertical_acceleration_m_s2": (self.peak_vertical_acceleration_m_s2,
                                           limits.vertical_acceleration_m_s2),
            "tilt_deg": (self.peak_tilt_deg, limits.tilt_max_deg),
        }
        return {name: (peak, limit, limit - peak) for name, (peak, limit) in pairs.items()}


class PlanSetpoint(NamedTuple):
    """One setpoint in plain floats: NED metres, m/s, m/s²; yaw in [-π, π), rate rad/s."""

    time_s: float
    position_ned_m: tuple[float, float, float]
    velocity_ned_m_s: tuple[float, float, float]
    acceleration_ned_m_s2: tuple[float, float, float]
    yaw_rad: float
    yaw_rate_rad_s: float


class PlanSamples(NamedTuple):
    """Plan sampled at `time_s` `(M,)`: `(M, 3)` NED arrays and `(M,)` wrapped yaw (rad)."""

    time_s: NDArray[np.float64]
    position_ned_m: NDArray[np.float64]
    velocity_ned_m_s: NDArray[np.float64]
    acceleration_ned_m_s2: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]


class GainSchedule(NamedTuple):
    """Optimal-law gains sampled at `time_s` `(M,)`: segment index, time-to-go to the
    segment's end (s), A_v (1/s) and A_z (1/s²)."""

    time_s: NDArray[np.float64]
    segment: NDArray[np.intp]
    time_to_go_s: NDArray[np.float64]
    a_v: NDArray[np.float64]
    a_z: NDArray[np.float64]


def sample_times(duration_s: float, rate_hz: float) -> NDArray[np.float64]:
    """0, 1/rate, 2/rate, … up to the duration, plus the end time itself."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate must be positive, not {rate_hz!r}")
    n = int(math.floor(duration_s * rate_hz + 1e-9)) + 1
    t = np.minimum(np.arange(n) / rate_hz, duration_s)
    if duration_s - t[-1] > 1e-9:
        t = np.append(t, duration_s)
    else:  # a tick within a nanosecond of the end is the end
        t[-1] = duration_s
    return t


@dataclass(frozen=True, eq=False, repr=False)
class Plan:
    """A compiled mission. `trajectory` is local NED metres from `home`, time from 0.

    waypoints_ned_m `(N, 3)`, waypoint_times_s `(N,)` arrival times, waypoint_hold_s `(N,)`,
    waypoint_yaw_deg `(N,)` (NaN = face the direction of travel), waypoint_source_seq
    (None for knots the compiler inserted). `airspace`: the fences the plan was compiled
    against (local NED); `certificate`: what is proven about it (`mavplan.certify`).
    """

    home: GeodeticPoint
    trajectory: PiecewiseQuintic
    waypoints_ned_m: NDArray[np.float64]
    waypoint_times_s: NDArray[np.float64]
    waypoint_hold_s: NDArray[np.float64]
    waypoint_yaw_deg: NDArray[np.float64]
    waypoint_source_seq: tuple[int | None, ...]
    yaw: YawSchedule
    limits: Limits
    weights: Weights
    metrics: PlanMetrics
    stream_rate_hz: float = 50.0
    end_action: EndAction = EndAction.HOLD
    name: str = "mission"
    source: str | None = None
    autopilot: int | None = None
    items: tuple[MissionItem, ...] = ()
    not_flown: tuple[NotFlown, ...] = ()
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    airspace: Airspace = Airspace()
    certificate: Certificate | None = None  # None: a trajectory from elsewhere, not certified
    corridors: Corridors | None = None      # the mission's legs among the waypoints

    def __repr__(self) -> str:
        return (f"Plan(name={self.name!r}, segments={self.segment_count}, "
                f"waypoints={len(self.waypoints_ned_m)}, duration_s={self.duration_s:.3f})")

    @property
    def duration_s(self) -> float:
        return self.trajectory.duration_s

    @property
    def mission_waypoint_index(self) -> NDArray[np.intp]:
        """`(M,)` indices of the plan waypoints that are the mission's (the others are knots
        the compiler inserted on a leg's line); every waypoint for an uncertified plan."""
        if self.corridors is not None:
            return self.corridors.waypoint_index
        return np.arange(len(self.waypoints_ned_m))

    @property
    def segment_count(self) -> int:
        return self.trajectory.segment_count

    # --- vectorised evaluation ------------------------------------------------------------
    def evaluate(self, t_s: ArrayLike, derivative: int = 0, outside: Outside = "raise") -> NDArray[np.float64]:
        """Position (0), velocity (1), acceleration (2) or jerk (3), shape `t.shape + (3,)`.

        Outside [0, duration] raise ValueError or hold the end state (derivatives zero).
        """
        if not 0 <= derivative <= 3:
            raise ValueError("derivative must be 0..3")
        return self.trajectory.evaluate(t_s, derivative, outside)

    def yaw_at(self, t_s: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Wrapped yaw in [-π, π) and yaw rate (rad/s) at times `t_s`."""
        yaw, rate = self.yaw.evaluate(t_s)
        return wrap_angle_rad(yaw), rate

    def sample(self, rate_hz: float | None = None) -> PlanSamples:
        """The plan at `rate_hz` (default: the stream rate), including the end time."""
        t = sample_times(self.duration_s, rate_hz or self.stream_rate_hz)
        return PlanSamples(t, self.evaluate(t, 0), self.evaluate(t, 1), self.evaluate(t, 2),
                           self.yaw_at(t)[0])

    @cached_property
    def frames(self) -> SegmentFrames:
        """Per-segment local frames (see mavplan.trajectory.frames)."""
        b = self.trajectory.breakpoints_s
        return segment_frames(self.evaluate(b[:-1]), self.evaluate(b[1:]))

    def tracking_error_local(self, t_s: ArrayLike, position_ned_m: ArrayLike) -> NDArray[np.float64]:
        """Position error (actual − reference) `(..., 3)` in the local frame of the segment
        flown at each time: X along track (horizontal), Y up, Z lateral (right of travel), m."""
        t = np.asarray(t_s, dtype=float)
        error = np.asarray(position_ned_m, dtype=float) - self.evaluate(t, 0, outside="hold")
        return self.frames.vectors_to_local(self.trajectory.segment_index(t), error)

    @cached_property
    def acceleration_profile(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The optimal acceleration at the stream rate, `(M,)` times and `(M, 3)` NED m/s²:
        on the reference the error is zero, so the law's output is the reference's."""
        t = sample_times(self.duration_s, self.stream_rate_hz)
        return t, self.evaluate(t, 2)

    @cached_property
    def gain_schedule(self) -> GainSchedule:
        """A_v, A_z at the stream rate, time-to-go measured to each segment's end."""
        t = sample_times(self.duration_s, self.stream_rate_hz)
        k = self.trajectory.segment_index(t)
        tau = self.trajectory.breakpoints_s[k + 1] - t
        w = self.weights
        g = gains(tau, w.c1, w.c2, w.c3, min_time_to_go_s=self.min_time_to_go_s)
        return GainSchedule(t, k, tau, g.a_v, g.a_z)

    @property
    def min_time_to_go_s(self) -> float:
        """Floor on time-to-go for the law: one stream period (hard-constraint gains grow
        as 1/τ²)."""
        return 1.0 / self.stream_rate_hz

    # --- fast scalar path (streamer, 50 Hz) --------------------------------------------------
    @cached_property
    def _scalar(self) -> tuple[list[float], list[list[list[float]]], list[tuple[float, float, float]]]:
        """Breakpoints, per-segment [axis][6] coefficients, segment end points (plain floats)."""
        c = self.trajectory.coefficients
        ends = self.evaluate(self.trajectory.breakpoints_s[1:])
        return (self.trajectory.breakpoints_s.tolist(), np.transpose(c, (1, 2, 0)).tolist(),
                [tuple(p) for p in ends.tolist()])

    def _state(self, t_s: float, outside: Outside) -> tuple[int, float, list[float], list[float],
                                                            list[float], bool]:
        breaks, coef, _ = self._scalar
        start, end = breaks[0], breaks[-1]
        held = False
        if not start <= t_s <= end:  # also catches NaN
            if outside == "raise" or t_s != t_s:
                raise ValueError(f"time {t_s!r} outside the plan [{start:g}, {end:g}] s")
            if outside != "hold":
                raise ValueError(f"outside must be 'raise' or 'hold', not {outside!r}")
            held = True
            t_s = start if t_s < start else end
        k = bisect.bisect_right(breaks, t_s) - 1
        k = 0 if k < 0 else (len(coef) - 1 if k >= len(coef) else k)
        position, velocity, acceleration = quintic_state(coef[k], t_s - breaks[k])
        pos, vel, acc = list(position), list(velocity), list(acceleration)
        if held:
            vel, acc = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        return k, t_s, pos, vel, acc, held

    def setpoint_at(self, t_s: float, outside: Outside = "raise") -> PlanSetpoint:
        """Position, velocity, acceleration (NED) and yaw at one time, in plain floats
        (bisect + Horner, no numpy): the streamer's per-tick call."""
        _, t_eval, pos, vel, acc, held = self._state(t_s, outside)
        yaw, rate = self.yaw.at(t_eval)
        yaw = (yaw + math.pi) % (2.0 * math.pi) - math.pi
        return PlanSetpoint(t_s, (pos[0], pos[1], pos[2]), (vel[0], vel[1], vel[2]),
                            (acc[0], acc[1], acc[2]), yaw, 0.0 if held else rate)

    def guidance_acceleration(self, t_s: float, position_ned_m: tuple[float, float, float],
                              velocity_ned_m_s: tuple[float, float, float], *,
                              time_to_go: TimeToGo = "schedule", outside: Outside = "hold",
                              min_time_to_go_s: float | None = None
                              ) -> tuple[float, float, float]:
        """Reference acceleration plus the optimal-law correction, NED m/s², plain floats:
        a = a_ref − A_v·(v − v_ref) − A_z·(p − p_ref), gains from the plan's weights: the
        law `mavplan fly --mode guidance` flies (trajectory.optimal_law.guidance_acceleration).

        `time_to_go`: "schedule" uses t_f − t of the current segment (exact); "range" uses
        eq (32), range to the segment's end point over the closing speed, falling back to
        the schedule when not closing. Time-to-go is floored at `min_time_to_go_s`
        (default `guidance_min_time_to_go_s`, the flown floor).
        """
        k, t_eval, pos, vel, acc, _ = self._state(t_s, outside)
        breaks, _, ends = self._scalar
        tau = guidance_time_to_go_s(breaks[k + 1] - t_eval, position_ned_m, velocity_ned_m_s,
                                    ends[k], time_to_go)
        w1, w2 = self._inverse_weights
        return guidance_acceleration(tuple(pos), tuple(vel), tuple(acc),  # type: ignore[arg-type]
                                     position_ned_m, velocity_ned_m_s, tau, w1, w2,
                                     min_time_to_go_s=self.guidance_min_time_to_go_s
                                     if min_time_to_go_s is None else min_time_to_go_s)

    @property
    def guidance_min_time_to_go_s(self) -> float:
        """Floor on time-to-go where the law is flown (s)."""
        return GUIDANCE_MIN_TIME_TO_GO_S

    @cached_property
    def _inverse_weights(self) -> tuple[float, float]:
        return inverse_weights(self.weights.c1, self.weights.c2, self.weights.c3)


# Re-exported: the file format and its checks (they import this module only when called).
from mavplan.plan_check import MAX_PLAN_DURATION_S, check_trajectory  # noqa: E402
from mavplan.plan_file import PLAN_FORMAT, PLAN_VERSION, load_plan, plan_to_json, save_plan  # noqa: E402

__all__ = ["GainSchedule", "MAX_PLAN_DURATION_S", "PLAN_FORMAT", "PLAN_VERSION", "Plan",
           "PlanMetrics", "PlanSamples", "PlanSetpoint", "YawSchedule", "check_trajectory",
           "load_plan", "plan_to_json", "sample_times", "save_plan"]

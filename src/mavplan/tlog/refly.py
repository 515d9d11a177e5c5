"""Re-fly a recorded flight: the SET_POSITION_TARGET_LOCAL_NED stream of a tlog as a Plan.

The recorded setpoints are in the recording vehicle's local frame; HOME_POSITION (its local
x, y, z beside latitude/longitude) turns them into NED metres from that home, heights relative
to it, as `fly` flies plans. The stream's leading and trailing holds are trimmed (fly adds its
own lead-in and end settle, so only a few hold samples stay to pin the ends at rest), and a
least-squares quintic spline through the samples becomes the trajectory, so the re-flight goes
through the usual `fly` path with all its checks and safety stops.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import BSpline, PPoly, make_lsq_spline

from mavplan.errors import InputError
from mavplan.mission.model import (EndAction, GeodeticPoint, Limits, Mission, PositionNed,
                                   Waypoint)
from mavplan.tlog.reader import Tlog

MOVING_M = 1e-3      # a step larger than this ends the leading hold
MIN_SAMPLES = 8
KNOT_S = 0.25        # knot spacing of the fitted trajectory
HOLD_SAMPLES = 5     # samples of the leading/trailing holds kept, so the fit starts at rest
LIMIT_MARGIN = 1.1   # limits of the re-fly plan: the recording's own peaks plus 10 %


def _home(tlog: Tlog, sysid: int) -> tuple[GeodeticPoint, np.ndarray]:
    """The recording vehicle's home: geodetic, and its (3,) position in the local frame."""
    home = tlog.select("HOME_POSITION", sysid=sysid)
    ok = (home["latitude"] != 0) | (home["longitude"] != 0)
    if ok.any():
        k = int(np.flatnonzero(ok)[-1])
        return (GeodeticPoint(home["latitude"][k] * 1e-7, home["longitude"][k] * 1e-7,
                              home["altitude"][k] * 1e-3),
                np.array([home["x"][k], home["y"][k], home["z"][k]], dtype=float))
    gpi = tlog.select("GLOBAL_POSITION_INT", sysid=sysid)
    lpn = tlog.select("LOCAL_POSITION_NED", sysid=sysid)
    if not len(gpi) or not len(lpn):
        raise InputError(tlog.source, "no HOME_POSITION, nor GLOBAL_POSITION_INT with "
                         "LOCAL_POSITION_NED, to place the recorded setpoints")
    k = int(np.clip(np.searchsorted(lpn.time_us, gpi.time_us[0]), 0, len(lpn) - 1))
    return (GeodeticPoint(gpi["lat"][0] * 1e-7, gpi["lon"][0] * 1e-7, gpi["alt"][0] * 1e-3),
            np.array([lpn["x"][k], lpn["y"][k], lpn["z"][k]], dtype=float))


def _quintic_pieces(t: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares quintic spline through (t (N,), p (N, 3)) with knots every KNOT_S:
    breakpoints (K+1,), coefficients (6, K, 3).

    Least squares, not interpolation: a recorded stream stamps each setpoint with the vehicle
    time it was sent at, a few ms off the time its position was computed for, and an exact
    spline would turn that jitter into tens of m/s² of acceleration."""
    span = float(t[-1] - t[0])
    pieces = max(1, min(int(span / KNOT_S), (t.size - 6) // 2))
    interior = np.linspace(t[0], t[-1], pieces + 1)[1:-1]
    knots = np.concatenate([[t[0]] * 6, interior, [t[-1]] * 6])
    spline = make_lsq_spline(t, p, knots, k=5)
    columns = [PPoly.from_spline(BSpline(spline.t, spline.c[:, axis], 5)) for axis in range(3)]
    x = columns[0].x
    keep = np.diff(x) > 0
    coefficients = np.stack([pp.c[:, keep] for pp in columns], axis=2)
    breaks = np.concatenate([x[:-1][keep], [x[1:][keep][-1]]])
    return breaks, coefficients


def recorded_plan(tlog: Tlog, sysid: int | None = None):  # type: ignore[no-untyped-def]
    """The Plan flying the position setpoints recorded in `tlog` (to `sysid`, default: the
    vehicle the log is about). InputError if the log holds no such stream."""
    from mavplan.compiler import plan_from_trajectory
    from mavplan.report.flight import extract_flight
    from mavplan.trajectory.piecewise import PiecewiseQuintic

    flight = extract_flight(tlog)
    target = sysid if sysid is not None else flight.sysid
    if target is None:
        raise InputError(tlog.source, "no vehicle heartbeat: cannot tell whose setpoints to use")
    sp = tlog.select("SET_POSITION_TARGET_LOCAL_NED")
    mask = ((sp["type_mask"] & 0b111) == 0) & (sp["coordinate_frame"] == 1)
    mask &= sp["target_system"] == target
    if mask.sum() < MIN_SAMPLES:
        raise InputError(tlog.source, f"no recorded SET_POSITION_TARGET_LOCAL_NED position "
                         f"stream to system {target} ({int(mask.sum())} setpoints)")
    t_all = sp["time_boot_ms"][mask] * 1e-3
    order = np.argsort(t_all, kind="stable")
    t_all = t_all[order]
    p_all = np.stack([sp["x"], sp["y"], sp["z"]], axis=1)[mask][order].astype(np.float64)
    t_all, first = np.unique(t_all, return_index=True)  # repeated ticks: keep the first
    p_all = p_all[first]
    period = float(np.median(np.diff(t_all))) if t_all.size > 1 else 0.02
    home, home_local = _home(tlog, target)
    p_all = p_all - home_local
    moving = np.flatnonzero(np.linalg.norm(np.diff(p_all, axis=0), axis=1) > MOVING_M)
    if moving.size == 0:
        raise InputError(tlog.source, "the recorded setpoints never move")
    lo = max(int(moving[0]) - HOLD_SAMPLES, 0)
    hi = min(int(moving[-1]) + 1 + HOLD_SAMPLES, t_all.size - 1)
    t, p = t_all[lo:hi + 1] - t_all[lo], p_all[lo:hi + 1]
    if t.size < MIN_SAMPLES:
        raise InputError(tlog.source, "too few moving setpoints to re-fly")
    breaks, coefficients = _quintic_pieces(t, p)
    trajectory = PiecewiseQuintic(breaks, coefficients)
    dense = np.linspace(0.0, trajectory.duration_s, max(200, 20 * t.size))
    v = trajectory.evaluate(dense, 1)
    a = trajectory.evaluate(dense, 2)
    base = Limits()
    limits = Limits(
        horizontal_speed_m_s=max(base.horizontal_speed_m_s,
                                 LIMIT_MARGIN * float(np.hypot(v[:, 0], v[:, 1]).max())),
        vertical_speed_m_s=max(base.vertical_speed_m_s,
                               LIMIT_MARGIN * float(np.abs(v[:, 2]).max())),
        horizontal_acceleration_m_s2=max(base.horizontal_acceleration_m_s2, LIMIT_MARGIN
                                         * float(np.hypot(a[:, 0], a[:, 1]).max())),
        vertical_acceleration_m_s2=max(base.vertical_acceleration_m_s2,
                                       LIMIT_MARGIN * float(np.abs(a[:, 2]).max())),
        tilt_max_deg=base.tilt_max_deg)
    rate = 1.0 / period if period > 0 else 50.0
    name = f"re-fly of {getattr(tlog.source, 'name', tlog.source) or 'tlog'}"
    mission = Mission(home=home, waypoints=(Waypoint(PositionNed(*map(float, p[0]))),
                                            Waypoint(PositionNed(*map(float, p[-1])))),
                      limits=limits, stream_rate_hz=round(rate, 3), end_action=EndAction.HOLD,
                      name=name)
    return plan_from_trajectory(mission, trajectory, np.array([0.0, trajectory.duration_s]))

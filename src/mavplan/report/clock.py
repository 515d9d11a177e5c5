"""The report's clock: the vehicle's (`time_boot_ms`) where the log has it, else the log's.

A tlog's record timestamps are the ground station's wall clock; the vehicle stamps its
telemetry with its own clock. For a real flight the two run together, but a simulator run
K× faster than real time (`mavplan sitl --speed K`) lives K vehicle seconds per log second,
and speeds, accelerations and the plan are in vehicle seconds. So every time and duration of
a report is on the vehicle's clock: record times are mapped through a straight-line fit of
the log time against the vehicle's own time stamps, and the report states the fitted rate.

The log's own clock is used instead, and the report says why, when the vehicle's stamps
cannot carry the time axis: too few of them, a vehicle clock that restarted (a reboot) or
stood still, a rate out of any plausible range, or stamps that stray from a straight line
(beyond CLOCK_TOLERANCE_S for most of them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_SAMPLES = 10
CLOCK_TOLERANCE_S = 2.0       # log seconds: 99 % of the stamps lie this close to the fit
RESTART_S = 1.0               # the vehicle clock stepping back this far is a restart
RATE_RANGE = (1e-3, 1e3)      # vehicle seconds per log second


@dataclass(frozen=True)
class ReportClock:
    """Report time (seconds since the log's first record, on `source`'s clock).

    fit: log_s = fit[0] + fit[1]·vehicle_s (log seconds since the log's first record against
    the vehicle's time since boot); rate: report seconds per log second (1/fit[1] on the
    vehicle's clock, 1 on the log's); note: why the log's clock, if it is."""

    source: str                     # "vehicle" or "log"
    rate: float
    fit: tuple[float, float] = (0.0, 1.0)
    note: str = ""

    def from_log_s(self, log_s: np.ndarray | float) -> np.ndarray | float:
        """Report seconds of log seconds since the log's first record."""
        return self.rate * log_s

    def from_vehicle_s(self, vehicle_s: np.ndarray | float) -> np.ndarray | float:
        """Report seconds of vehicle seconds since boot (`time_boot_ms` / 1000)."""
        return self.rate * (self.fit[0] + self.fit[1] * vehicle_s)

    def describe(self) -> str:
        if self.source == "vehicle":
            return f"vehicle clock (time_boot_ms), {self.rate:.4g}× the log's clock"
        return f"log clock ({self.note})" if self.note else "log clock"

    def summary(self) -> dict[str, object]:
        return {"source": self.source, "rate": self.rate, "note": self.note,
                "text": self.describe()}


def log_clock(note: str, fit: tuple[float, float] = (0.0, 1.0)) -> ReportClock:
    return ReportClock("log", 1.0, fit, note)


def fit_report_clock(log_s: np.ndarray, vehicle_s: np.ndarray) -> ReportClock:
    """The report clock from the vehicle's time-stamped telemetry: (k,) log seconds since the
    log's first record and (k,) the vehicle's time since boot in seconds, in log order."""
    log_s = np.asarray(log_s, dtype=float)
    vehicle_s = np.asarray(vehicle_s, dtype=float)
    if log_s.size < MIN_SAMPLES:
        return log_clock("no vehicle time stamps")
    order = np.argsort(log_s, kind="stable")
    log_s, vehicle_s = log_s[order], vehicle_s[order]
    if np.ptp(vehicle_s) <= 0:
        return log_clock("the vehicle clock stood still")
    steps = np.diff(vehicle_s)
    if steps.size and steps.min() < -RESTART_S:
        k = int(np.argmin(steps))
        return log_clock(f"the vehicle clock restarted {log_s[k + 1]:.1f} s into the log",
                         _line(log_s, vehicle_s))
    slope, intercept = _line(log_s, vehicle_s)[::-1]
    if not (math.isfinite(slope) and slope > 0
            and RATE_RANGE[0] <= 1.0 / slope <= RATE_RANGE[1]):
        return log_clock("the vehicle clock does not run with the log's")
    residual = np.abs(log_s - (intercept + slope * vehicle_s))
    stray = float(np.quantile(residual, 0.99))
    if stray > CLOCK_TOLERANCE_S:
        return log_clock(f"the vehicle's time stamps stray {stray:.1f} s from the log's "
                         f"clock", (float(intercept), float(slope)))
    return ReportClock("vehicle", 1.0 / float(slope), (float(intercept), float(slope)))


def _line(log_s: np.ndarray, vehicle_s: np.ndarray) -> tuple[float, float]:
    """(intercept, slope) of log_s ≈ intercept + slope·vehicle_s, least squares."""
    if np.ptp(vehicle_s) <= 0:
        return 0.0, 1.0
    slope, intercept = np.polyfit(vehicle_s - vehicle_s[0], log_s, 1)
    return float(intercept - slope * vehicle_s[0]), float(slope)

"""Flight plots as PNG bytes (matplotlib's Agg canvas; no pyplot, no global backend change)."""

from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mavplan.report.flight import Flight
from mavplan.report.summary import armed_intervals, mode_spans

DPI = 100


def png_bytes(fig: Figure, margins: tuple[float, float, float, float] = (0.1, 0.97, 0.92, 0.1)
              ) -> bytes:
    """Render at fixed margins (left, right, top, bottom; tight_layout costs more than the
    drawing) with fast zlib compression."""
    left, right, top, bottom = margins
    fig.subplots_adjust(left=left, right=right, top=top, bottom=bottom)
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI, pil_kwargs={"compress_level": 1})
    return buffer.getvalue()


def track_plot(flight: Flight, planned_ne_m: np.ndarray | None = None,
               waypoints_ne_m: np.ndarray | None = None) -> bytes:
    """Top view, east (x) against north (y) in metres from the origin, equal axes."""
    fig = Figure(figsize=(7, 6))
    ax = fig.add_subplot()
    pos = flight.track.position_ned_m
    if planned_ne_m is not None:
        ax.plot(planned_ne_m[:, 1], planned_ne_m[:, 0], "--", color="tab:orange", lw=1.5,
                label="planned")
    if waypoints_ne_m is not None:
        ax.plot(waypoints_ne_m[:, 1], waypoints_ne_m[:, 0], "s", color="tab:orange", ms=5,
                mfc="none", label="waypoints")
    if len(pos):
        ax.plot(pos[:, 1], pos[:, 0], color="tab:blue", lw=1.2, label="flown")
        ax.plot(pos[0, 1], pos[0, 0], "o", color="tab:green", label="start")
        ax.plot(pos[-1, 1], pos[-1, 0], "x", color="tab:red", label="end")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title(f"Track ({flight.track.source}, origin "
                 f"{'home/first fix' if flight.track.origin else 'local frame'})")
    return png_bytes(fig, (0.12, 0.97, 0.93, 0.09))


def _shade_armed(ax: object, flight: Flight) -> None:
    for a, b in armed_intervals(flight):
        ax.axvspan(a, b, color="tab:red", alpha=0.07)  # type: ignore[attr-defined]


def altitude_speed_plot(flight: Flight) -> bytes:
    """Relative altitude and horizontal/vertical speed against time (armed periods shaded)."""
    track = flight.track
    fig = Figure(figsize=(9, 6))
    ax_alt, ax_speed = fig.subplots(2, 1, sharex=True)
    ax_alt.plot(track.t_s, track.altitude_rel_m, color="tab:blue")
    ax_alt.set_ylabel("altitude above home [m]")
    speed = np.hypot(track.velocity_ned_m_s[:, 0], track.velocity_ned_m_s[:, 1])
    ax_speed.plot(track.t_s, speed, color="tab:green", label="ground speed")
    ax_speed.plot(track.t_s, -track.velocity_ned_m_s[:, 2], color="tab:purple", lw=0.8,
                  label="climb rate")
    ax_speed.set_ylabel("speed [m/s]")
    ax_speed.set_xlabel(f"time since log start [s, {flight.clock.source} clock]")
    ax_speed.legend(loc="best", fontsize=8)
    for ax in (ax_alt, ax_speed):
        _shade_armed(ax, flight)
        ax.grid(True, alpha=0.3)
        ax.set_xlim(0, max(flight.end_s, 1e-3))
    ax_alt.set_title("Altitude and speed (armed shaded)")
    return png_bytes(fig, (0.08, 0.98, 0.94, 0.08))


def mode_timeline_plot(flight: Flight) -> bytes:
    """One row per flight mode, bars where the vehicle was in it; arming on its own row."""
    spans = mode_spans(flight)
    names: list[str] = []
    for _, _, mode in spans:
        if mode not in names:
            names.append(mode)
    rows = ["ARMED"] + names
    fig = Figure(figsize=(9, 1.2 + 0.4 * len(rows)))
    ax = fig.add_subplot()
    colors = [f"C{i % 10}" for i in range(len(names))]
    for a, b, mode in spans:
        k = names.index(mode)
        ax.broken_barh([(a, max(b - a, 1e-3))], (k + 1 - 0.4, 0.8), color=colors[k])
    for a, b in armed_intervals(flight):
        ax.broken_barh([(a, b - a)], (-0.4, 0.8), color="0.35")
    for t, _ in flight.mission_reached:
        ax.axvline(t, color="k", lw=0.4, alpha=0.4)
    ax.set_yticks(range(len(rows)), rows)
    ax.set_xlim(0, max(flight.end_s, 1e-3))
    ax.set_xlabel(f"time since log start [s, {flight.clock.source} clock] (thin lines: "
                  "mission items reached)")
    ax.grid(True, axis="x", alpha=0.3)
    ax.set_title(f"Flight modes ({flight.autopilot.removeprefix('MAV_AUTOPILOT_')})")
    height = fig.get_figheight()
    return png_bytes(fig, (0.14, 0.98, 1 - 0.45 / height, 0.6 / height))

"""PNG of a Plan: path top view and altitude, speed / acceleration / tilt against limits.

Drawn with matplotlib's object API on an Agg canvas (no pyplot, no global state, no display).
"""

from __future__ import annotations

import io

import numpy as np

from mavplan.mission.model import GRAVITY_M_S2
from mavplan.plan import Plan, sample_times


def plan_figure_png(plan: Plan, *, dpi: int = 100, samples_per_second: float = 20.0) -> bytes:
    """The plan's overview figure as PNG bytes (nothing is written)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    t = sample_times(plan.duration_s, samples_per_second)
    # Always include the breakpoints so short segments and holds are drawn.
    t = np.union1d(t, plan.trajectory.breakpoints_s)
    p, v, a = (plan.evaluate(t, d) for d in (0, 1, 2))
    lim = plan.limits
    fig = Figure(figsize=(12, 8), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 2)
    fig.suptitle(f"{plan.name}: {plan.metrics.segment_count} segments, "
                 f"{plan.duration_s:.1f} s, {plan.metrics.path_length_m:.0f} m, "
                 f"energy {plan.metrics.energy_m2_s3:.3g} m²/s³")

    top = fig.add_subplot(grid[0:2, 0])
    top.plot(p[:, 1], p[:, 0], color="tab:blue", label="trajectory")
    wp = plan.waypoints_ned_m
    top.plot(wp[:, 1], wp[:, 0], "o", color="tab:red", markersize=4, label="waypoints")
    for i, (n, e) in enumerate(wp[:, :2]):
        top.annotate(str(i), (e, n), textcoords="offset points", xytext=(4, 4), fontsize=7)
    top.plot([0], [0], "k^", label="home")
    top.set_xlabel("east (m)")
    top.set_ylabel("north (m)")
    top.set_aspect("equal", adjustable="datalim")
    top.set_title("top view")
    top.legend(loc="best", fontsize=8)

    alt = fig.add_subplot(grid[2, 0])
    alt.plot(t, -p[:, 2], color="tab:blue")
    alt.plot(plan.waypoint_times_s, -wp[:, 2], "o", color="tab:red", markersize=3)
    alt.set_xlabel("time (s)")
    alt.set_ylabel("altitude above home (m)")

    def panel(row: int, curves: list[tuple[np.ndarray, str, str]], limits: list[tuple[float, str]],
              ylabel: str) -> None:
        ax = fig.add_subplot(grid[row, 1])
        for values, label, color in curves:
            ax.plot(t, values, color=color, label=label)
        for value, color in limits:
            ax.axhline(value, color=color, linestyle="--", linewidth=1)
        ax.set_ylabel(ylabel)
        ax.set_xlabel("time (s)")
        ax.legend(loc="upper right", fontsize=8)

    panel(0, [(np.hypot(v[:, 0], v[:, 1]), "horizontal", "tab:blue"),
              (np.abs(v[:, 2]), "vertical", "tab:orange")],
          [(lim.horizontal_speed_m_s, "tab:blue"), (lim.vertical_speed_m_s, "tab:orange")],
          "speed (m/s)")
    panel(1, [(np.hypot(a[:, 0], a[:, 1]), "horizontal", "tab:blue"),
              (np.abs(a[:, 2]), "vertical", "tab:orange")],
          [(lim.effective_horizontal_acceleration_m_s2, "tab:blue"),
           (lim.vertical_acceleration_m_s2, "tab:orange")],
          "acceleration (m/s²)")
    tilt = np.degrees(np.arctan2(np.hypot(a[:, 0], a[:, 1]), GRAVITY_M_S2 - a[:, 2]))
    panel(2, [(tilt, "tilt", "tab:green")], [(lim.tilt_max_deg, "tab:green")], "tilt (deg)")

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()

"""PNG of a Plan: path top view and altitude, speed / acceleration / tilt against limits.

Drawn with matplotlib's object API on an Agg canvas (no pyplot, no global state, no display).
"""

from __future__ import annotations

import io

import numpy as np

from mavplan.mission.model import GRAVITY_M_S2
from mavplan.plan import Plan, sample_times


LABEL_MERGE_FRACTION = 0.01   # of the top view's extent: labels closer than this are one
MIN_LABEL_MERGE_M = 0.5


def waypoint_labels(plan: Plan) -> list[tuple[float, float, str]]:
    """(east m, north m, text) of the top view's waypoint labels: each waypoint is named by
    its mission sequence number (`waypoint_source_seq`, the number QGC, the WPL file or the
    YAML list gives it), the synthesised take-off point "take-off", points the compiler
    inserted are not labelled; waypoints at the same place seen from above (take-off over
    home, a climb, a return) share one label, "take-off, 1, 9", instead of overprinting."""
    wp = np.asarray(plan.waypoints_ned_m, dtype=float)
    if not len(wp):
        return []
    extent = float(np.ptp(wp[:, 0]) + np.ptp(wp[:, 1]))
    tolerance = max(MIN_LABEL_MERGE_M, LABEL_MERGE_FRACTION * extent)
    groups: dict[tuple[int, int], list] = {}
    for index, ((north, east), seq) in enumerate(zip(wp[:, :2], plan.waypoint_source_seq)):
        text = str(seq) if seq is not None else ("take-off" if index == 0 else None)
        if text is None:
            continue
        key = (int(round(east / tolerance)), int(round(north / tolerance)))
        group = groups.setdefault(key, [float(east), float(north), []])
        if text not in group[2]:
            group[2].append(text)
    return [(e, n, ", ".join(texts)) for e, n, texts in groups.values()]


def plan_figure_png(plan: Plan, *, dpi: int = 100, samples_per_second: float = 20.0,
                    corridors: bool = False) -> bytes:
    """The plan's overview figure as PNG bytes (nothing is written); see `plan_figure`."""
    fig = plan_figure(plan, dpi=dpi, samples_per_second=samples_per_second,
                      corridors=corridors)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


def plan_figure(plan: Plan, *, dpi: int = 100, samples_per_second: float = 20.0,
                corridors: bool = False):
    """The plan's overview figure (a matplotlib Figure on an Agg canvas): top view with the
    waypoints labelled by their mission numbers (`waypoint_labels`), fences (inclusion green,
    exclusion red, hatched), rally points and with `corridors` each leg's corridor band;
    altitude; speed, acceleration and tilt against their limits (dashed, in the legends)."""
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
    for e, n, text in waypoint_labels(plan):
        top.annotate(text, (e, n), textcoords="offset points", xytext=(4, 4), fontsize=7)
    top.plot([0], [0], "k^", label="home")
    draw_airspace(top, plan, corridors=corridors)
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
        for (value, color), (_, label, _) in zip(limits, curves):
            ax.axhline(value, color=color, linestyle="--", linewidth=1, label=f"{label} limit")
        ax.set_ylabel(ylabel)
        ax.set_xlabel("time (s)")
        ax.legend(loc="best", fontsize=8)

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
    return fig


def draw_airspace(ax, plan: Plan, *, corridors: bool = False) -> None:
    """Fences, rally points and (optionally) corridors on a top view whose x is east and y
    north (metres from home)."""
    from matplotlib.patches import Circle, Polygon

    from mavplan.mission.geodesy import geodetic_to_ned

    def style(inclusion: bool) -> dict:
        color = "tab:green" if inclusion else "tab:red"
        return {"edgecolor": color, "facecolor": "none" if inclusion else color,
                "alpha": 0.9 if inclusion else 0.25, "linewidth": 1.5,
                "hatch": None if inclusion else "//"}

    labelled: set[bool] = set()
    for shape in (*plan.airspace.circles, *plan.airspace.polygons):
        kwargs = style(shape.inclusion)
        if shape.inclusion not in labelled:
            kwargs["label"] = "inclusion fence" if shape.inclusion else "exclusion fence"
            labelled.add(shape.inclusion)
        if hasattr(shape, "radius_m"):
            n, e = shape.center_ne_m
            ax.add_patch(Circle((e, n), shape.radius_m, **kwargs))
        else:
            ax.add_patch(Polygon([(e, n) for n, e in shape.vertices_ne_m], closed=True, **kwargs))
    if plan.rally:
        lat = np.array([r.x for r in plan.rally], dtype=float)
        lon = np.array([r.y for r in plan.rally], dtype=float)
        ok = np.isfinite(lat) & np.isfinite(lon)
        n, e, _ = geodetic_to_ned(lat[ok], lon[ok], np.full(ok.sum(), plan.home.alt_m), plan.home)
        ax.plot(np.atleast_1d(e), np.atleast_1d(n), "D", color="tab:purple", markersize=5,
                label="rally points")
    if corridors and plan.corridors is not None:
        wp = plan.waypoints_ned_m
        c = plan.corridors
        for j in range(c.leg_count):
            a, b = wp[c.waypoint_index[j], :2], wp[c.waypoint_index[j + 1], :2]
            _corridor_band(ax, a, b, float(c.horizontal_m[j]), label="corridor" if j == 0 else None)
    ax.autoscale_view()


def _corridor_band(ax, a: np.ndarray, b: np.ndarray, half_width_m: float,
                   label: str | None) -> None:
    """The capsule of points within `half_width_m` of the segment a–b (north, east)."""
    from matplotlib.patches import Polygon

    ab = b - a
    heading = np.arctan2(ab[1], ab[0]) if np.hypot(*ab) > 1e-9 else 0.0
    arc = np.linspace(-np.pi / 2, np.pi / 2, 16)
    ends = [b + half_width_m * np.c_[np.cos(heading + arc), np.sin(heading + arc)],
            a + half_width_m * np.c_[np.cos(heading + np.pi + arc), np.sin(heading + np.pi + arc)]]
    outline = np.vstack(ends)
    ax.add_patch(Polygon(outline[:, ::-1], closed=True, facecolor="tab:blue", alpha=0.08,
                         edgecolor="tab:blue", linewidth=0.5, label=label))

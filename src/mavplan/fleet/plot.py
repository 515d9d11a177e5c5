"""PNG of a FleetPlan: the top view of every track in the fleet frame, each close pair's
closest approach marked (the two positions joined, labelled with the certified distance).

Drawn with matplotlib's object API on an Agg canvas (no pyplot, no global state, no display).
"""

from __future__ import annotations

import io

import numpy as np

from mavplan.fleet.compile import CLOSE_FACTOR, FleetPlan
from mavplan.trajectory.separation import track_positions

MARKED_PAIRS = 50  # closest approaches drawn at most (the closest first)


def fleet_figure_png(fleet: FleetPlan, *, dpi: int = 100, samples_per_second: float = 5.0
                     ) -> bytes:
    """The fleet's top view as PNG bytes (nothing is written)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    tracks = fleet.tracks()
    fig = Figure(figsize=(10, 9), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    colors = [f"C{i % 10}" for i in range(len(fleet.vehicles))]
    few = len(fleet.vehicles) <= 12
    for index, vehicle in enumerate(fleet.vehicles):
        lo, hi = tracks.first_segment[index], tracks.first_segment[index + 1]
        times = np.union1d(np.arange(vehicle.start_s, vehicle.end_s, 1.0 / samples_per_second),
                           np.r_[tracks.segment_start_s[lo:hi], vehicle.end_s])
        times = times[(times >= vehicle.start_s) & (times <= vehicle.end_s)]
        p = track_positions(tracks, times)[index]
        ax.plot(p[:, 1], p[:, 0], color=colors[index], linewidth=1.0,
                label=f"system {vehicle.system_id}" if few else None)
        ax.plot(p[:1, 1], p[:1, 0], "^", color=colors[index], markersize=5)
    sep = fleet.separations
    close = fleet.close_pairs()[:MARKED_PAIRS]
    if close.size:
        at = track_positions(tracks, sep.time_s[close])  # (N, C, 3)
        for k, pair_index in enumerate(close):
            a, b = sep.pairs[pair_index]
            pa, pb = at[a, k], at[b, k]
            ax.plot([pa[1], pb[1]], [pa[0], pb[0]], "-", color="black", linewidth=1.5)
            ax.plot([pa[1], pb[1]], [pa[0], pb[0]], "o", color="black", markersize=4,
                    fillstyle="none")
            ids = (fleet.vehicles[a].system_id, fleet.vehicles[b].system_id)
            label = (f"{ids[0]}-{ids[1]}: {max(sep.horizontal_m[pair_index], 0.0):.1f} m "
                     f"({sep.vertical_m[pair_index]:.1f} m vertical) at "
                     f"{sep.time_s[pair_index]:.0f} s")
            ax.annotate(label, ((pa[1] + pb[1]) / 2, (pa[0] + pb[0]) / 2),
                        textcoords="offset points", xytext=(5, 5 + 9 * (k % 3)), fontsize=7)
        ax.plot([], [], "o-", color="black", fillstyle="none",
                label=f"closest approach < {CLOSE_FACTOR:g} × {fleet.rule.horizontal_m:g} m")
    ax.plot([0], [0], "k+", markersize=10, label="origin (first home)")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    shown = min(close.size, MARKED_PAIRS)
    pairs = sep.pairs.shape[0]
    ax.set_title(f"{fleet.name}: {len(fleet.vehicles)} vehicles, {pairs} pair"
                 f"{'s' if pairs != 1 else ''}, "
                 f"{shown} close pair{'s' if shown != 1 else ''} marked")
    ax.legend(loc="best", fontsize=8)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()

"""A campaign's results: the per-run table (CSV), the JSON summary and the plots (PNG).

    runs.csv           one row per run, in run order: its conditions and figures
    summary.json       per figure p50 / p95 / p99 / worst and the seed of the worst run,
                       outcome and failsafe counts, the conditions asked for
    distributions.png  histograms of the tracking error, waypoint miss and fence clearance

Percentiles are numpy's (linear interpolation) over the runs where the figure is finite.
Worst is the largest error or miss, the smallest clearance.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from mavplan.campaign.run import RunResult
from mavplan.fileio import Output

TABLE, SUMMARY, PLOT = "runs.csv", "summary.json", "distributions.png"
# figure -> True when larger is worse
FIGURES = {"rms_tracking_error_m": True, "max_tracking_error_m": True,
           "worst_waypoint_miss_m": True, "min_fence_clearance_m": False,
           "plan_flown_s": False, "flight_s": True}


def outputs(folder: Path) -> list[Output]:
    """The files a campaign writes in `folder` (checked before any run starts)."""
    return [Output(folder / TABLE, "-o"), Output(folder / SUMMARY, "-o"),
            Output(folder / PLOT, "-o")]


def table_csv(results: Sequence[RunResult]) -> str:
    rows = [r.figures() for r in results]
    buffer = io.StringIO()
    if rows:
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    return buffer.getvalue()


def figure_stats(results: Sequence[RunResult], name: str, larger_is_worse: bool
                 ) -> dict[str, Any]:
    """p50 / p95 / p99 / worst of one figure and the seed of the worst run."""
    values = np.array([getattr(r, name) for r in results], dtype=float)
    finite = np.isfinite(values)
    if not finite.any():
        return {"runs": 0, "p50": None, "p95": None, "p99": None, "worst": None,
                "worst_seed": None}
    good = values[finite]
    p50, p95, p99 = np.percentile(good, [50, 95, 99] if larger_is_worse else [50, 5, 1])
    index = int(np.flatnonzero(finite)[np.argmax(good) if larger_is_worse else np.argmin(good)])
    return {"runs": int(finite.sum()), "p50": float(p50), "p95": float(p95),
            "p99": float(p99), "worst": float(values[index]),
            "worst_seed": results[index].seed}


def summary(results: Sequence[RunResult], asked: dict[str, Any]) -> dict[str, Any]:
    """The JSON summary (see the module docstring). For a figure where smaller is worse
    (clearance, plan time flown) p95 and p99 are the 5th and 1st percentiles: the tail."""
    outcomes = Counter(r.outcome for r in results)
    with_failsafe = [r for r in results if r.failsafes]
    return {
        "runs": len(results),
        "campaign": asked,
        "outcomes": dict(sorted(outcomes.items())),
        "completed_fraction": outcomes.get("completed", 0) / len(results) if results else 0.0,
        "failsafe_runs": len(with_failsafe),
        "failsafe_seeds": [r.seed for r in with_failsafe][:100],
        "not_completed_seeds": [r.seed for r in results if r.outcome != "completed"][:100],
        "figures": {name: figure_stats(results, name, worse)
                    for name, worse in FIGURES.items()},
        "simulated_s": float(sum(r.flight_s for r in results)),
    }


def summary_json(results: Sequence[RunResult], asked: dict[str, Any]) -> str:
    def clean(value: Any) -> Any:
        if isinstance(value, float) and not math.isfinite(value):
            return None   # JSON has no inf / NaN: an absent figure
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, list):
            return [clean(v) for v in value]
        return value
    return json.dumps(clean(summary(results, asked)), indent=2) + "\n"


def distributions_png(results: Sequence[RunResult]) -> bytes:
    """Histograms of four figures over the runs (matplotlib Agg, no pyplot)."""
    from matplotlib.figure import Figure

    from mavplan.report.plots import png_bytes

    panels = [("rms_tracking_error_m", "RMS tracking error (m)"),
              ("max_tracking_error_m", "max tracking error (m)"),
              ("worst_waypoint_miss_m", "worst waypoint miss (m)"),
              ("min_fence_clearance_m", "min fence clearance (m)")]
    fig = Figure(figsize=(10, 7))
    for index, (name, label) in enumerate(panels):
        ax = fig.add_subplot(2, 2, index + 1)
        values = np.array([getattr(r, name) for r in results], dtype=float)
        values = values[np.isfinite(values)]
        if values.size:
            ax.hist(values, bins=min(40, max(5, values.size // 4)), color="tab:blue")
        else:
            ax.text(0.5, 0.5, "none (no fence)" if "fence" in name else "no finite value",
                    ha="center", va="center", transform=ax.transAxes)
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
    fig.suptitle(f"{len(results)} runs")
    return png_bytes(fig, margins=(0.08, 0.97, 0.93, 0.08))


def result_files(folder: Path, results: Sequence[RunResult], asked: dict[str, Any]
                 ) -> list[tuple[Output, str | bytes]]:
    table, summary_file, plot = outputs(folder)
    return [(table, table_csv(results)), (summary_file, summary_json(results, asked)),
            (plot, distributions_png(results))]


def asked_conditions(spec: Any, **more: Any) -> dict[str, Any]:
    """What the campaign asked for, for the summary."""
    values = asdict(spec)
    values["wind_random"] = {k: list(v) for k, v in values["wind_random"].items()}
    values["wind_ne_m_s"] = list(values["wind_ne_m_s"])
    return {**values, **more}

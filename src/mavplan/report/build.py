"""`build_report`: read a tlog, summarise it, write PNG plots, summary.md and summary.json."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from mavplan.errors import InputError
from mavplan.fileio import write_atomic
from mavplan.report import plots
from mavplan.report.flight import extract_flight
from mavplan.report.markdown import render_markdown
from mavplan.report.summary import summarise
from mavplan.tlog.reader import Tlog


def _finite(value: Any) -> Any:
    """JSON has no NaN/inf: write them as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def default_output_dir(tlog_path: str | Path) -> Path:
    """`<stem>_report` in the current directory (the tlog's own folder may be read-only)."""
    return Path(f"{Path(tlog_path).stem}_report")


def build_report(tlog_path: str | Path, out_dir: str | Path | None = None,
                 plan_path: str | Path | None = None, dialect: str = "ardupilotmega",
                 plots_wanted: bool = True) -> dict[str, Any]:
    """Analyse a tlog and write the report into `out_dir`; returns the JSON-ready summary.

    Bad input (unreadable tlog or plan) raises InputError before anything is written.
    """
    tlog = Tlog.open(tlog_path, dialect)
    plan = None
    if plan_path is not None:
        from mavplan.plan import load_plan  # the plan layer is optional for plain reports
        plan = load_plan(plan_path)
    flight = extract_flight(tlog)
    report = summarise(flight, str(tlog_path))
    images: dict[str, bytes] = {}
    if plan is not None:
        from mavplan.report.plan_compare import compare_with_plan, plan_plots
        comparison = compare_with_plan(flight, plan)
        report["plan"] = comparison.summary()
        if plots_wanted:
            images.update(plan_plots(flight, plan, comparison))
    else:
        report["plan"] = None
    if plots_wanted:
        images["track"] = plots.track_plot(flight)
        images["altitude_speed"] = plots.altitude_speed_plot(flight)
        images["modes"] = plots.mode_timeline_plot(flight)
    out = Path(out_dir) if out_dir is not None else default_output_dir(tlog_path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(out, f"cannot create report folder: {error.strerror or error}") from None
    report["files"] = {}
    for key, png in images.items():
        write_atomic(out / f"{key}.png", png)
        report["files"][key] = f"{key}.png"
    report["files"]["markdown"] = "summary.md"
    report["files"]["json"] = "summary.json"
    report = _finite(report)
    write_atomic(out / "summary.md", render_markdown(report))
    write_atomic(out / "summary.json", json.dumps(report, indent=2) + "\n")
    return report
